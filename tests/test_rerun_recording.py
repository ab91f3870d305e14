"""cli.rerun_log: what lands in the .rrd file, read back with rerun's own reader.

The synthetic program is a helix run with the analytic feed profile
    v(t) = F sin^2(w t),  w = pi / T,
so that the path starts and ends at rest; its derivatives are
    a = F w sin(2 w t),  j = 2 F w^2 cos(2 w t),  s = -4 F w^3 sin(2 w t),
and the arc length is  s(t) = F (t/2 - sin(2 w t) / (4 w)).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from cli.rerun_log import FEED_COLOUR_BINS, kept_rows, write_recording
from planner.samples import Samples

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

RERUN = Path(sys.executable).with_name("rerun")

TIME_SERIES = ["/motion/feed", "/motion/accel", "/motion/jerk", "/motion/snap", "/axes"]


def helix_samples(n: int = 3001, rate_hz: float = 1000.0, peak_feed: float = 80.0) -> Samples:
    t = np.arange(n) / rate_hz
    w = np.pi / t[-1]
    feed = peak_feed * np.sin(w * t) ** 2
    accel = peak_feed * w * np.sin(2 * w * t)
    jerk = 2 * peak_feed * w**2 * np.cos(2 * w * t)
    snap = -4 * peak_feed * w**3 * np.sin(2 * w * t)
    s = peak_feed * (t / 2 - np.sin(2 * w * t) / (4 * w))
    radius, pitch = 20.0, 2.0
    turn = np.hypot(2 * np.pi * radius, pitch)
    angle = 2 * np.pi * s / turn
    position = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), pitch * s / turn])
    line = 10 + (s // 25).astype(np.int64)
    return Samples(t, position, feed, accel, jerk, snap, line)


def column(path: Path, entity: str, component: str, *, static: bool = False) -> tuple[np.ndarray, list]:
    """(time stamps in ns, component values as Python lists) of one entity, in time order."""
    chunks = RrdReader(path).stream().filter(content=entity, is_static=static).to_chunks()
    batches = [chunk.to_record_batch() for chunk in chunks]
    batches = [b for b in batches if component in b.schema.names]
    if static:
        return np.array([], dtype=np.int64), [v for b in batches for v in b.column(component).to_pylist()]
    times = np.concatenate([b.column("time").cast(pa.int64()).to_numpy() for b in batches])
    values = [v for b in batches for v in b.column(component).to_pylist()]
    order = np.argsort(times, kind="stable")
    return times[order], [values[i] for i in order]


@pytest.fixture(scope="module")
def samples() -> Samples:
    return helix_samples()


@pytest.fixture(scope="module")
def recording(tmp_path_factory, samples) -> Path:
    path = tmp_path_factory.mktemp("rrd") / "helix.rrd"
    write_recording(path, samples, name="helix.nc", limits={"feed": 85.0, "accel": 40.0, "snap": None})
    return path


def test_recording_holds_the_documented_entities_and_nothing_else(recording):
    text = RrdReader(recording).store().summary()
    entities = {line.split()[0] for line in text.splitlines() if line.strip()}
    assert entities - {"/__properties"} == {
        "/path",
        "/path/toolpath",
        "/path/tool",
        *TIME_SERIES,
        "/limits/feed",
        "/limits/accel",
    }


def test_every_time_series_has_one_row_per_sample_on_the_time_timeline(recording, samples):
    for entity in TIME_SERIES:
        times, values = column(recording, entity, "Scalars:scalars")
        assert len(times) == len(samples), entity
        assert len(values) == len(samples), entity
    times, _ = column(recording, "/path/tool", "Points3D:positions")
    assert len(times) == len(samples)


def test_time_stamps_are_the_sample_times_rounded_to_the_nanosecond(recording, samples):
    expected = np.round(samples.t * 1e9).astype(np.int64)
    # 1 kHz: every stamp is a whole millisecond, which float seconds would miss by 1 ns now and then
    assert np.all(expected % 1_000_000 == 0)
    for entity in TIME_SERIES:
        times, _ = column(recording, entity, "Scalars:scalars")
        assert np.array_equal(times, expected), entity


def test_path_quantities_come_back_bit_exact_as_float64(recording, samples):
    for key in ("feed", "accel", "jerk", "snap"):
        _, values = column(recording, f"/motion/{key}", "Scalars:scalars")
        got = np.array([v[0] for v in values], dtype=np.float64)
        assert np.array_equal(got, getattr(samples, key)), key


def test_axes_entity_holds_x_y_z_bit_exact_under_those_names(recording, samples):
    _, values = column(recording, "/axes", "Scalars:scalars")
    assert np.array_equal(np.array(values, dtype=np.float64), samples.position)
    _, names = column(recording, "/axes", "SeriesLines:names", static=True)
    assert names == [["x", "y", "z"]]


def test_tool_point_follows_the_samples_at_float32_precision(recording, samples):
    times, values = column(recording, "/path/tool", "Points3D:positions")
    assert np.array_equal(times, np.round(samples.t * 1e9).astype(np.int64))
    got = np.array([v[0] for v in values], dtype=np.float32)
    assert np.array_equal(got, samples.position.astype(np.float32))


def test_toolpath_is_cut_where_the_feed_colour_bin_changes_and_has_no_gaps(recording, samples):
    _, strips = column(recording, "/path/toolpath", "LineStrips3D:strips", static=True)
    _, colours = column(recording, "/path/toolpath", "LineStrips3D:colors", static=True)
    strips = [np.array(s, dtype=np.float32) for s in strips[0]]
    bins = np.minimum(np.floor(samples.feed / samples.feed.max() * FEED_COLOUR_BINS), FEED_COLOUR_BINS - 1)
    assert len(strips) == np.count_nonzero(np.diff(bins)) + 1
    assert len(colours[0]) == len(strips)
    for before, after in zip(strips, strips[1:]):
        assert np.array_equal(before[-1], after[0])  # shared end vertex: no gap
    # dropping each strip's repeated first vertex gives back every sample, in order
    joined = np.concatenate([strips[0]] + [s[1:] for s in strips[1:]])
    assert np.array_equal(joined, samples.position.astype(np.float32))


def test_slowest_and_fastest_strips_have_the_two_ends_of_the_colormap(recording):
    _, strips = column(recording, "/path/toolpath", "LineStrips3D:strips", static=True)
    _, colours = column(recording, "/path/toolpath", "LineStrips3D:colors", static=True)
    rgba = np.array(colours[0], dtype=np.uint32)
    rgb = np.column_stack([(rgba >> 24) & 255, (rgba >> 16) & 255, (rgba >> 8) & 255])
    # the helix starts at rest (violet end of viridis) and peaks mid-program (yellow end)
    assert rgb[0, 2] > rgb[0, 1] and rgb[0, 0] > rgb[0, 1]  # violet: red and blue over green
    fastest = rgb[len(rgb) // 2]
    assert fastest[0] > 200 and fastest[1] > 200 and fastest[2] < 100  # yellow


def test_limits_are_horizontal_lines_from_first_to_last_sample(recording, samples):
    ends = [0, round(samples.t[-1] * 1e9)]
    times, values = column(recording, "/limits/feed", "Scalars:scalars")
    assert times.tolist() == ends and values == [[85.0], [85.0]]
    times, values = column(recording, "/limits/accel", "Scalars:scalars")
    assert times.tolist() == ends and values == [[40.0, -40.0], [40.0, -40.0]]


def test_recording_carries_its_name(recording):
    _, names = column(recording, "/__properties", "RecordingInfo:name", static=True)
    assert names == [["helix.nc"]]


def test_blueprint_shows_the_whole_program_on_every_time_axis(recording, samples):
    reader = RrdReader(recording)
    (blueprint,) = reader.blueprints()
    names, ranges, links = [], [], []
    for chunk in reader.stream(store=blueprint).filter(content="/view/**").to_chunks():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in batch.schema.names:
            names += [v[0] for v in batch.column("ViewBlueprint:display_name").to_pylist()]
        if "TimeAxis:view_range" in batch.schema.names:
            ranges += [v[0] for v in batch.column("TimeAxis:view_range").to_pylist()]
            links += [v[0] for v in batch.column("TimeAxis:link").to_pylist()]
    assert len(names) == 6
    assert sorted(n.split(" ")[0] for n in names) == [
        "Acceleration", "Axis", "Feed", "Jerk", "Snap", "Toolpath",
    ]
    assert "Feed (mm/s): 0 … 80, limit 85" in names
    assert ranges == [{"start": 0, "end": round(samples.t[-1] * 1e9)}] * 5
    # a linked axis follows the global range, about a minute, whatever view_range says
    assert links == [1] * 5  # LinkAxis.Independent


def test_file_passes_rerun_rrd_verify(recording):
    done = subprocess.run([str(RERUN), "rrd", "verify", str(recording)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr


def test_max_rate_keeps_every_kth_sample_and_always_the_last(tmp_path):
    samples = helix_samples(n=1003)  # 1 kHz
    path = tmp_path / "decimated.rrd"
    write_recording(path, samples, max_rate_hz=300.0)  # 1000 / 300 -> k = 4
    times, values = column(path, "/motion/feed", "Scalars:scalars")
    rows = np.append(np.arange(0, 1003, 4), 1002)
    assert np.array_equal(times, np.round(samples.t[rows] * 1e9).astype(np.int64))
    assert np.array_equal(np.array(values)[:, 0], samples.feed[rows])
    times, _ = column(path, "/path/tool", "Points3D:positions")
    assert len(times) == len(rows)
    # the static toolpath keeps full resolution
    _, strips = column(path, "/path/toolpath", "LineStrips3D:strips", static=True)
    assert sum(len(s) for s in strips[0]) - (len(strips[0]) - 1) == 1003


def test_max_rate_that_divides_the_sample_rate_exactly_keeps_every_tenth_sample():
    t = np.arange(1001) * 0.001  # 1 / 0.001 is not exactly 1000 in floating point
    assert np.array_equal(kept_rows(t, 100.0), np.arange(0, 1001, 10))
    assert kept_rows(t, 1000.0) == slice(None)
    assert kept_rows(t, 5000.0) == slice(None)
    assert kept_rows(t, None) == slice(None)


def test_single_sample_program_still_makes_a_valid_file(tmp_path):
    zero = np.zeros(1)
    one = Samples(zero, np.array([[1.0, 2.0, 3.0]]), zero, zero, zero, zero, np.ones(1, dtype=np.int64))
    path = tmp_path / "one.rrd"
    write_recording(path, one, limits={"feed": 10.0})
    times, values = column(path, "/axes", "Scalars:scalars")
    assert times.tolist() == [0] and values == [[1.0, 2.0, 3.0]]
    done = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, timeout=60)
    assert done.returncode == 0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"limits": {"acceleration": 5.0}}, "unknown limit 'acceleration'"),
        ({"limits": {"jerk": 0.0}}, "limit 'jerk' is 0.0"),
        ({"limits": {"feed": float("nan")}}, "limit 'feed' is nan"),
        ({"max_rate_hz": 0.0}, "max_rate_hz is 0.0"),
    ],
)
def test_bad_options_are_rejected_before_any_file_is_written(tmp_path, kwargs, message):
    path = tmp_path / "bad.rrd"
    with pytest.raises(ValueError, match=message):
        write_recording(path, helix_samples(n=10), **kwargs)
    assert not path.exists()


def test_empty_program_is_rejected(tmp_path):
    none = np.zeros(0)
    empty = Samples(none, np.zeros((0, 3)), none, none, none, none, np.zeros(0, dtype=np.int64))
    with pytest.raises(ValueError, match="no samples"):
        write_recording(tmp_path / "empty.rrd", empty)


def test_importing_the_module_does_not_import_rerun():
    code = "import sys, cli.rerun_log; print('rerun' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == "False", done.stderr


def test_non_finite_sample_is_rejected_with_its_row(tmp_path):
    samples = helix_samples(n=10)
    samples.jerk = samples.jerk.copy()
    samples.jerk[7] = np.inf
    with pytest.raises(ValueError, match="jerk is not finite at sample 7: inf"):
        write_recording(tmp_path / "inf.rrd", samples)
    assert not (tmp_path / "inf.rrd").exists()
