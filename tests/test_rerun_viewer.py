"""cli.rerun_log: the recording opened in the real rerun viewer, headless, and photographed.

Needs a Vulkan driver; on a machine without a GPU that is Mesa's software one, which
`.ci/install-viewer-deps` installs. Without any Vulkan driver the test is skipped.
The viewer is started here (not with ViewerClient.spawn) so that it binds to 127.0.0.1 only
and gets a fixed window size.
"""

from __future__ import annotations

import glob
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cli.rerun_log import write_recording
from planner.samples import Samples

rr = pytest.importorskip("rerun")
Image = pytest.importorskip("PIL.Image")  # pillow comes with rerun-sdk
from rerun.experimental import ViewerClient  # noqa: E402

RERUN = Path(sys.executable).with_name("rerun")
WIDTH, HEIGHT = 1400, 900
# set to a file name to keep the screenshot for a look, e.g. /tmp/jounce-viewer.png
KEEP_SCREENSHOT = os.environ.get("JOUNCE_VIEWER_SCREENSHOT")

# series colours set in cli/rerun_log.py, which the plots must show
FEED, ACCEL, JERK, SNAP = (255, 200, 60), (90, 200, 255), (255, 120, 200), (150, 230, 120)
AXIS_X, AXIS_Y, AXIS_Z = (230, 70, 70), (70, 200, 70), (80, 130, 255)

VULKAN_ICDS = ["/usr/share/vulkan/icd.d/*.json", "/etc/vulkan/icd.d/*.json", "/usr/local/share/vulkan/icd.d/*.json"]


def pocket_samples(rate_hz: float = 500.0) -> Samples:
    """Two turns of a helical ramp, 30 mm across and 4 mm deep, at v = F sin^2(pi t / T).

    a, j, s are the analytic derivatives of v (see tests/test_rerun_recording.py).
    """
    duration, peak_feed = 6.0, 60.0
    t = np.arange(int(duration * rate_hz) + 1) / rate_hz
    w = np.pi / duration
    feed = peak_feed * np.sin(w * t) ** 2
    accel = peak_feed * w * np.sin(2 * w * t)
    jerk = 2 * peak_feed * w**2 * np.cos(2 * w * t)
    snap = -4 * peak_feed * w**3 * np.sin(2 * w * t)
    s = peak_feed * (t / 2 - np.sin(2 * w * t) / (4 * w))
    radius, depth = 15.0, 4.0
    turns = s[-1] / np.hypot(2 * np.pi * radius, depth / 2)
    angle = 2 * np.pi * turns * s / s[-1]
    position = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), -depth * s / s[-1]])
    return Samples(t, position, feed, accel, jerk, snap, np.full(len(t), 10))


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def pixels_near(image: np.ndarray, colour: tuple[int, int, int], tolerance: float = 30.0) -> int:
    return int(np.count_nonzero(np.linalg.norm(image - np.array(colour, dtype=float), axis=-1) < tolerance))


@pytest.fixture
def viewer(tmp_path):
    if not any(glob.glob(pattern) for pattern in VULKAN_ICDS):
        pytest.skip("no Vulkan driver for the headless rerun viewer: run .ci/install-viewer-deps")
    port = free_port()
    log = tmp_path / "viewer.log"
    # CI=1: the viewer sends no usage analytics; RUST_LOG=error: fewer notification toasts
    env = dict(os.environ, CI="1", RUST_LOG="error")
    command = [str(RERUN), "--headless", "--bind", "127.0.0.1", "--port", str(port), "--hide-welcome-screen",
               "--window-size", f"{WIDTH}x{HEIGHT}"]  # fmt: skip
    with open(log, "w") as out:
        # its own process group: bin/rerun is a Python wrapper around the viewer binary, and
        # ending only the wrapper would leave the viewer running
        process = subprocess.Popen(command, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    started = time.monotonic()
    try:
        client = None
        while client is None:
            if process.poll() is not None:
                text = log.read_text()
                if "No graphics adapter" in text:
                    pytest.skip(f"the rerun viewer found no graphics adapter:\n{text[-2000:]}")
                pytest.fail(f"the rerun viewer exited with {process.returncode}:\n{text[-2000:]}")
            if time.monotonic() - started > 15:
                pytest.fail(f"the rerun viewer did not answer within 15 s:\n{log.read_text()[-2000:]}")
            try:
                client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                client.get_state()
            except Exception:
                client = None
                time.sleep(0.1)
        yield client, started
    finally:
        stop_group(process)


def stop_group(process: subprocess.Popen) -> None:
    """SIGTERM the viewer's process group (wrapper and viewer); SIGKILL what is left after 10 s."""
    try:
        os.killpg(process.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        process.poll()  # reap the wrapper, or the group never empties
        try:
            os.killpg(process.pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()


def settled_screenshot(client, started: float) -> bytes:
    """A PNG once the viewer stopped changing and its start-up toasts went away (~2 s)."""
    previous = None
    while True:
        png = client.take_screenshot()
        if previous == png and time.monotonic() - started > 3.0:
            break
        if time.monotonic() - started > 15.0:
            break
        previous = png
        time.sleep(0.3)
    return png


def test_viewer_opens_the_recording_on_the_toolpath_and_the_five_plots_without_errors(viewer, tmp_path):
    client, started = viewer
    path = tmp_path / "pocket.rrd"
    write_recording(path, pocket_samples(), name="pocket.nc", limits={"feed": 70.0, "accel": 30.0})

    client.open(str(path))
    while client.get_state().loading:
        assert time.monotonic() - started < 15, "the viewer is still loading a 3000-sample recording"
        time.sleep(0.1)
    shot = tmp_path / "viewer.png"
    shot.write_bytes(settled_screenshot(client, started))
    if KEEP_SCREENSHOT:
        Path(KEEP_SCREENSHOT).write_bytes(shot.read_bytes())

    state = client.get_state()
    views = {view.name.split(" ")[0]: view for view in state.views}
    assert sorted(views) == ["Acceleration", "Axis", "Feed", "Jerk", "Snap", "Toolpath"]
    assert all(view.visible for view in views.values())
    assert views["Toolpath"].view_class == "3D"
    assert [(view.name, view.reports) for view in state.views if view.reports] == []
    (recording,) = state.recordings
    assert recording.current_timeline == "time"

    assert shot.stat().st_size > 0
    image = np.asarray(Image.open(shot).convert("RGB")).astype(float)
    assert image.shape == (HEIGHT, WIDTH, 3)
    assert image.std() > 10

    # the 3-D view (upper left): the toolpath in several viridis colours and the tool point
    scene = image[60:600, 20:700]
    distinct = {tuple(c) for c in (scene[::2, ::2].reshape(-1, 3) // 16).astype(int)}
    assert len(distinct) > 30
    assert pixels_near(scene, (0xFD, 0xE7, 0x25), 60) > 200, "no yellow (fastest) toolpath"
    assert pixels_near(scene, (0x21, 0x91, 0x8C), 60) > 50, "no teal (medium feed) toolpath"
    assert pixels_near(scene, (255, 80, 40), 60) > 10, "no tool point"

    # the plots: every series drawn in its own colour
    plots = image[60:860, 730:1390]
    for name, colour in {"feed": FEED, "accel": ACCEL, "jerk": JERK, "snap": SNAP}.items():
        assert pixels_near(plots, colour) > 200, f"{name} not plotted"
    axes = image[650:860, 20:700]
    for name, colour in {"x": AXIS_X, "y": AXIS_Y, "z": AXIS_Z}.items():
        assert pixels_near(axes, colour) > 100, f"axis {name} not plotted"


def test_viewer_overlays_the_three_families_of_a_comparison_without_errors(viewer, tmp_path):
    from cli.rerun_log import FAMILY_COLOURS, write_comparison
    from planner import api

    client, started = viewer
    program = api.read_text("G21 G90\nG1 X2 F192\nM2\n", "paper_move_L2.ngc")
    machine = api.machine(accel=8.0, jerk=40.0, snap=400.0)
    runs = {f: api.setpoints(api.plan(program, machine, f), 0.002) for f in ("smooth", "scurve", "trapezoid")}
    path = tmp_path / "compare.rrd"
    write_comparison(path, runs, name="paper_move_L2.ngc", limits={"feed": 3.2, "accel": 8.0})

    client.open(str(path))
    while client.get_state().loading:
        assert time.monotonic() - started < 15, "the viewer is still loading the comparison"
        time.sleep(0.1)
    shot = tmp_path / "compare.png"
    shot.write_bytes(settled_screenshot(client, started))
    if KEEP_SCREENSHOT:
        Path(KEEP_SCREENSHOT).with_suffix(".compare.png").write_bytes(shot.read_bytes())

    state = client.get_state()
    names = sorted(view.name.split(" ")[0] for view in state.views)
    assert names == ["Acceleration", "Distance", "Feed", "Jerk", "Snap", "Toolpath"]
    assert [(view.name, view.reports) for view in state.views if view.reports] == []
    image = np.asarray(Image.open(shot).convert("RGB")).astype(float)
    plots = image[60:860, 620:1390]
    for family, colour in FAMILY_COLOURS.items():
        assert pixels_near(plots, colour) > 300, f"{family} not plotted"
