"""``jounce view``: the recording it opens and the viewer command it runs (no window opened)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from click.testing import CliRunner

import cli.view
from cli.main import EXIT_USAGE, jounce
from cli.rerun_log import FAMILY_COLOURS

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
PAPER = ["--max-accel", "8", "--max-jerk", "40", "--max-snap", "400"]
FAMILIES = ("smooth", "scurve", "trapezoid")


def run(*args):
    return CliRunner().invoke(jounce, list(map(str, args)), catch_exceptions=False)


@pytest.fixture()
def spawned(monkeypatch):
    """Replace the viewer: record each command and whether its recording existed then."""
    calls = []

    def fake(command):
        calls.append((command, Path(command[-1]).exists()))
        return 0

    monkeypatch.setattr(cli.view, "spawn_viewer", fake)
    return calls


def series(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(time stamps in ns, scalar values) of one time series, in time order."""
    chunks = RrdReader(path).stream().filter(content=entity, is_static=False).to_chunks()
    batches = [c.to_record_batch() for c in chunks]
    batches = [b for b in batches if "Scalars:scalars" in b.schema.names]
    times = np.concatenate([b.column("time").cast(pa.int64()).to_numpy() for b in batches])
    values = np.concatenate([np.array([v[0] for v in b.column("Scalars:scalars").to_pylist()])
                             for b in batches])
    order = np.argsort(times, kind="stable")
    return times[order], values[order]


def test_the_viewer_command_opens_the_file_bound_to_localhost():
    command = cli.view.viewer_command(Path("/x/part.rrd"))
    assert command[-3:] == ["--bind", "127.0.0.1", "/x/part.rrd"]
    assert Path(command[0]).name in ("rerun", Path(cli.view.sys.executable).name)


def test_compare_logs_each_family_under_its_own_entity_paths(tmp_path, spawned):
    out = tmp_path / "cmp.rrd"
    result = run("view", SAMPLES / "paper_move_L2.ngc", "--compare", "smooth,scurve,trapezoid",
                 "--save", out, *PAPER)
    assert result.exit_code == 0, result.output
    assert spawned == [(cli.view.viewer_command(out), True)]
    entities = {line.split()[0] for line in str(RrdReader(out).store().summary()).splitlines()}
    for family in FAMILIES:
        assert f"/path/{family}" in entities and f"/path/{family}/tool" in entities
        for q in ("distance", "feed", "accel", "jerk", "snap"):
            assert f"/motion/{q}/{family}" in entities
    # rest to rest, L = 2 mm with the paper's limits: 1.344 s smooth (paper), the families
    # end at their own cycle times, on the 1 ms grid, at rest, 2 mm along the path
    ends = {}
    for family in FAMILIES:
        t, feed = series(out, f"/motion/feed/{family}")
        _, distance = series(out, f"/motion/distance/{family}")
        assert np.all(np.diff(t) == 1_000_000) and feed[-1] == 0.0
        assert distance[-1] == pytest.approx(2.0, abs=1e-9)
        ends[family] = t[-1] / 1e9
    assert ends["smooth"] == pytest.approx(1.345, abs=1e-9)
    assert ends["trapezoid"] < ends["scurve"] < ends["smooth"]
    _, smooth_feed = series(out, "/motion/feed/smooth")
    assert smooth_feed.max() == pytest.approx(2.976, abs=1e-3)


def test_each_family_is_drawn_in_its_own_colour(tmp_path, spawned):
    out = tmp_path / "cmp.rrd"
    assert run("view", SAMPLES / "paper_move_L1.ngc", "--compare", "scurve,smooth",
               "--save", out, "--no-viewer", *PAPER).exit_code == 0
    assert spawned == []
    for family in ("scurve", "smooth"):
        chunks = RrdReader(out).stream().filter(content=f"/motion/feed/{family}", is_static=True).to_chunks()
        batch = next(c.to_record_batch() for c in chunks)
        [[packed]] = batch.column("SeriesLines:colors").to_pylist()
        r, g, b = FAMILY_COLOURS[family]
        assert packed == (r << 24) | (g << 16) | (b << 8) | 0xFF
    summary = str(RrdReader(out).store().summary())
    assert "/motion/feed/trapezoid" not in summary


def test_a_program_without_compare_is_recorded_like_plan_rrd_and_the_temp_file_removed(spawned):
    result = run("view", SAMPLES / "paper_move_L1.ngc", *PAPER)
    assert result.exit_code == 0
    [(command, existed)] = spawned
    assert existed and command[-1].endswith("paper_move_L1.rrd")
    assert not Path(command[-1]).exists() and not Path(command[-1]).parent.exists()


def test_a_recording_is_opened_as_it_is(tmp_path, spawned):
    rrd = tmp_path / "given.rrd"
    assert run("view", SAMPLES / "paper_move_L1.ngc", "--save", rrd, "--no-viewer").exit_code == 0
    before = rrd.read_bytes()
    assert run("view", rrd).exit_code == 0
    assert spawned == [(cli.view.viewer_command(rrd), True)] and rrd.read_bytes() == before


@pytest.mark.parametrize("args,message", [
    (["--compare", "smooth,cubic"], "--compare takes a comma-separated list"),
    (["--no-viewer"], "--no-viewer needs --save"),
])
def test_bad_view_options_are_usage_errors(args, message, spawned):
    result = run("view", SAMPLES / "paper_move_L1.ngc", *args)
    assert result.exit_code == EXIT_USAGE and message in result.stderr and spawned == []


def test_compare_on_a_recording_is_a_usage_error(tmp_path, spawned):
    rrd = tmp_path / "r.rrd"
    assert run("view", SAMPLES / "paper_move_L1.ngc", "--save", rrd, "--no-viewer").exit_code == 0
    result = run("view", rrd, "--compare", "smooth")
    assert result.exit_code == EXIT_USAGE and spawned == []
