"""Write sampled setpoints as a rerun recording (.rrd) that opens on a ready-made layout.

What lives here: ``write_recording``, which turns a ``planner.samples.Samples`` record into an
.rrd file with a default blueprint. What does not: planning, sampling, CSV/Parquet output or
command-line options. rerun is imported inside ``write_recording`` only, so importing this
module costs nothing for the commands that never write a recording.

Entity paths (application id ``jounce``; one timeline ``time``: durations since program start,
integer nanoseconds ``round(t * 1e9)``):

=================  =============  ===================================================================
path               archetype      content
=================  =============  ===================================================================
``/path``          ViewCoords     static; right-handed, Z up (the machine's convention)
``/path/toolpath`` LineStrips3D   static; the whole toolpath in mm, always at full resolution. One
                                  strip per run of consecutive samples whose feed falls in the same
                                  colour bin (64 bins of viridis from 0 to the peak feed); adjacent
                                  strips share their end vertex, so the path has no gaps.
``/path/tool``     Points3D       on ``time``; commanded tool position, mm (float32)
``/motion/feed``   Scalars        on ``time``; path-tangential feed, mm/s
``/motion/accel``  Scalars        on ``time``; path-tangential acceleration, mm/s^2
``/motion/jerk``   Scalars        on ``time``; path-tangential jerk, mm/s^3
``/motion/snap``   Scalars        on ``time``; path-tangential snap, mm/s^4
``/axes``          Scalars        on ``time``; three lines named ``x``, ``y``, ``z``: axis positions, mm
``/rotary``        Scalars        on ``time``, only for a program with rotary axes: one line per axis
                                  it uses (``a``, ``b``, ``c``), degrees
``/extruder``      Scalars        on ``time``, only for a program that moves the extruder axis:
                                  one line ``e``, mm
``/limits/<q>``    Scalars        only for the limits given, q in feed/accel/jerk/snap: the limit
                                  (and its negative, except for feed) logged at the first and last
                                  time stamp, so the plot draws it as a horizontal line
=================  =============  ===================================================================

``write_comparison`` writes several profile families of one program into one recording, so
that they overlay like the paper's Figs. 6-14 (same timeline, one colour per family,
``FAMILY_COLOURS``):

==========================  =============  ==========================================================
path                        archetype      content
==========================  =============  ==========================================================
``/path``                   ViewCoords     static; right-handed, Z up
``/path/<family>``          LineStrips3D   static; that family's toolpath, mm, in its colour
``/path/<family>/tool``     Points3D       on ``time``; that family's tool position, mm (float32)
``/motion/<q>/<family>``    Scalars        on ``time``; q in distance (along the path, mm: the sum of
                                           the chords between samples), feed, accel, jerk, snap
``/limits/<q>``             Scalars        as above, for the limits given that are at most twice
                                           the largest value (a higher one is named in the title)
==========================  =============  ==========================================================

Scalars are float64 and come back bit-exact; positions of ``/path/*`` are float32 (rerun's
``Position3D``), about 1e-7 relative.

``max_rate_hz`` bounds file size for long programs: when the sample rate is higher, the
time-stamped entities (``/path/tool``, ``/motion/*``, ``/axes``) keep every k-th sample, the
smallest k with ``rate / k <= max_rate_hz``, and always the last sample. Decimation drops
samples, it does not filter them: a peak between kept samples is not shown. The static toolpath
is never decimated. Full-resolution data belongs in the CSV/Parquet writers.
"""

from __future__ import annotations

import math
import uuid
from pathlib import Path

import numpy as np

from planner.samples import Samples

SLICE_ROWS = 100_000
"""Rows per ``send_columns`` call: bounded memory, and several times faster than one call."""

FEED_COLOUR_BINS = 64

# Viridis at 0, 1/4, 1/2, 3/4 and 1 (the published end and quartile colours); interpolated
# linearly in sRGB, which is close enough for a 64-bin legend-free colouring.
_VIRIDIS_ANCHORS = np.array(
    [
        [0x44, 0x01, 0x54],
        [0x3B, 0x52, 0x8B],
        [0x21, 0x91, 0x8C],
        [0x5E, 0xC9, 0x62],
        [0xFD, 0xE7, 0x25],
    ],
    dtype=float,
)

_QUANTITIES = (
    # key, entity, plot title, series colour
    ("feed", "/motion/feed", "Feed (mm/s)", (255, 200, 60)),
    ("accel", "/motion/accel", "Acceleration (mm/s²)", (90, 200, 255)),
    ("jerk", "/motion/jerk", "Jerk (mm/s³)", (255, 120, 200)),
    ("snap", "/motion/snap", "Snap (mm/s⁴)", (150, 230, 120)),
)
_AXIS_COLOURS = [(230, 70, 70), (70, 200, 70), (80, 130, 255)]  # x red, y green, z blue
_ROTARY_COLOURS = [(240, 160, 40), (200, 90, 220), (60, 210, 210)]
_ROTARY_NAMES = ["orange", "violet", "cyan"]
_EXTRUDER_COLOUR = (230, 200, 60)
#: Series colour of each profile family in comparisons.
FAMILY_COLOURS = {"smooth": (255, 150, 30), "scurve": (70, 160, 255), "trapezoid": (120, 220, 110)}
_LIMIT_COLOUR = (160, 160, 160)


def feed_colours(u: np.ndarray) -> np.ndarray:
    """Viridis colour of ``u`` in [0, 1] (clipped).

    Parameters
    ----------
    u : (m,) float

    Returns
    -------
    (m, 3) uint8 sRGB
    """
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    x = np.linspace(0.0, 1.0, len(_VIRIDIS_ANCHORS))
    rgb = np.column_stack([np.interp(u, x, _VIRIDIS_ANCHORS[:, c]) for c in range(3)])
    return np.round(rgb).astype(np.uint8)


def _check(samples: Samples) -> None:
    n = len(samples.t)
    if n == 0:
        raise ValueError("no samples to record")
    expected = {"t": (n,), "position": (n, 3), "feed": (n,), "accel": (n,), "jerk": (n,), "snap": (n,)}
    for key, shape in expected.items():
        values = getattr(samples, key)
        if np.shape(values) != shape:
            raise ValueError(f"{key} has shape {np.shape(values)}, expected {shape}")
        bad = np.flatnonzero(~np.isfinite(np.reshape(values, (n, -1))).all(axis=1))
        if len(bad):
            raise ValueError(f"{key} is not finite at sample {bad[0]}: {np.asarray(values)[bad[0]]}")


def _check_limits(limits: dict | None) -> dict[str, float]:
    """The finite limits to draw; ``None`` or ``inf`` means unlimited and draws nothing."""
    if not limits:
        return {}
    known = {key for key, *_ in _QUANTITIES}
    unknown = sorted(set(limits) - known)
    if unknown:
        raise ValueError(f"unknown limit {unknown[0]!r}, expected one of feed, accel, jerk, snap")
    drawn = {}
    for key, value in limits.items():
        if value is None or value == math.inf:
            continue
        value = float(value)
        if not value > 0 or not math.isfinite(value):
            raise ValueError(f"limit {key!r} is {value}, expected a positive number")
        drawn[key] = value
    return drawn


def kept_rows(t: np.ndarray, max_rate_hz: float | None) -> np.ndarray | slice:
    """Rows of the time series to log: all of them, or every k-th and the last.

    ``k`` is the smallest integer with ``sample_rate / k <= max_rate_hz``; the sample rate is
    taken from the mean spacing of ``t`` (the grid is uniform).
    """
    n = len(t)
    if max_rate_hz is None or n < 3:
        return slice(None)
    if not (max_rate_hz > 0 and math.isfinite(max_rate_hz)):
        raise ValueError(f"max_rate_hz is {max_rate_hz}, expected a positive number")
    period = (float(t[-1]) - float(t[0])) / (n - 1)
    if period <= 0:
        return slice(None)
    # the tolerance keeps 1 kHz -> 100 Hz at k = 10 although 1 / 0.001 is not exactly 1000
    k = max(1, math.ceil(1.0 / (period * max_rate_hz) - 1e-9))
    if k == 1:
        return slice(None)
    rows = np.arange(0, n, k)
    if rows[-1] != n - 1:
        rows = np.append(rows, n - 1)
    return rows


def _toolpath_strips(position: np.ndarray, feed: np.ndarray, peak_feed: float):
    """The toolpath cut where the feed colour bin changes, as an arrow list array + colours.

    Built directly as arrow (vertices with each cut vertex repeated, plus offsets) because
    rerun's list-of-arrays path loops in Python per strip, and a feed that hovers on a bin
    edge can make one strip per sample.
    """
    import pyarrow as pa

    n = len(feed)
    if peak_feed > 0:
        bins = np.minimum((feed * (FEED_COLOUR_BINS / peak_feed)).astype(np.int64), FEED_COLOUR_BINS - 1)
        bins = np.maximum(bins, 0)
    else:
        bins = np.zeros(n, dtype=np.int64)
    cuts = np.flatnonzero(np.diff(bins)) + 1  # first sample of every strip but the first
    starts = np.concatenate([[0], cuts])
    if n == 1:
        vertex_rows = np.array([0, 0])  # a strip needs two vertices; a point is a zero-length line
        offsets = np.array([0, 2], dtype=np.int32)
    else:
        # strip i runs from starts[i] to starts[i+1] inclusive: each cut vertex appears twice
        vertex_rows = np.sort(np.concatenate([np.arange(n), cuts]), kind="stable")
        offsets = np.concatenate([starts + np.arange(len(starts)), [n + len(cuts)]]).astype(np.int32)
    vertices = np.ascontiguousarray(position[vertex_rows], dtype=np.float32).reshape(-1)
    vec3 = pa.list_(pa.field("item", pa.float32(), nullable=False), 3)
    inner = pa.FixedSizeListArray.from_arrays(pa.array(vertices, type=pa.float32()), type=vec3)
    strip_type = pa.list_(pa.field("item", vec3, nullable=False))
    strips = pa.ListArray.from_arrays(pa.array(offsets, type=pa.int32()), inner, type=strip_type)
    colours = feed_colours((bins[starts] + 0.5) / FEED_COLOUR_BINS)
    return strips, colours


def _value_range(arrays: list[np.ndarray]) -> tuple[float, float]:
    """Y range that shows every value of ``arrays`` with a margin (a flat series gets +/- 1)."""
    lo = min(float(np.min(a)) for a in arrays)
    hi = max(float(np.max(a)) for a in arrays)
    pad = 0.08 * (hi - lo) if hi > lo else max(1.0, 0.1 * abs(hi))
    return lo - pad, hi + pad


def _time_series_views(rrb, rr, t: np.ndarray, plots: list, legend: bool) -> list:
    """One time-series view per (title, entity paths, (y_min, y_max)) in ``plots``, each
    showing the whole program."""
    whole_program = rr.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(nanos=int(round(t[0] * 1e9))),
        end=rrb.TimeRangeBoundary.absolute(nanos=int(round(t[-1] * 1e9))),
    )
    everything = rrb.VisibleTimeRange(
        "time", start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
    )
    return [
        rrb.TimeSeriesView(
            origin="/",
            contents=contents,
            name=title,
            # the whole program; linked (global) axes ignore view_range and show a minute
            axis_x=rrb.TimeAxis(view_range=whole_program, link="Independent"),
            axis_y=rrb.ScalarAxis(range=y_range),
            time_ranges=[everything],
            plot_legend=rrb.PlotLegend(visible=legend),
        )
        for title, contents, y_range in plots
    ]


def _blueprint(rrb, rr, t: np.ndarray, position: np.ndarray, peak_feed: float, plots: list):
    """Toolpath on the left, one plot per row of ``plots`` stacked on the right.

    ``plots`` holds (title, entity paths, (y_min, y_max)); the last one (axis positions) goes
    under the toolpath, so that the four path quantities share the window's height. The y ranges
    are fixed from the data because the viewer fits its axes to what has arrived when it first
    draws, which for a file still loading is a flat line at +/- 1.
    """
    views = _time_series_views(rrb, rr, t, [plot[:3] for plot in plots], legend=False)

    # the operator's view: from the front right and above, Z up
    lo, hi = position.min(axis=0), position.max(axis=0)
    centre = (lo + hi) / 2
    size = float(max(np.max(hi - lo), 1e-3))
    view3d = rrb.Spatial3DView(
        origin="/path",
        name=f"Toolpath (mm), colour = feed: violet 0 → yellow {peak_feed:.4g} mm/s",
        eye_controls=rrb.EyeControls3D(
            kind="Orbital",
            position=centre + size * np.array([0.55, -0.95, 0.62]),
            look_target=centre,
            eye_up=[0.0, 0.0, 1.0],
        ),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(view3d, views[-1], row_shares=[2.6, 1.0]),
            rrb.Vertical(*views[:-1]),
            column_shares=[1.1, 1.0],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="time", play_state="paused"),
    )


def write_recording(
    path: str | Path,
    samples: Samples,
    *,
    name: str = "jounce",
    limits: dict | None = None,
    max_rate_hz: float | None = None,
    rotary: str = "",
) -> None:
    """Write ``samples`` to the .rrd file ``path`` (entity paths in the module docstring).

    Parameters
    ----------
    path : file to create or overwrite
    samples : the sampled program, n >= 1 rows
    name : recording name shown in the viewer (e.g. the part program's file name)
    limits : optional ``{"feed": mm/s, "accel": mm/s^2, "jerk": mm/s^3, "snap": mm/s^4}``,
        any subset; ``None`` or ``inf`` values are unlimited and draw nothing. Drawn as
        horizontal lines in the matching plot.
    max_rate_hz : optional highest rate of the time-stamped entities, Hz; see module docstring.
    rotary : the rotary axes to plot (a string of ``a``, ``b``, ``c``; ``samples.rotary`` holds
        their positions in degrees), and ``e`` for the extruder axis (``samples.extrude``, mm)

    Raises
    ------
    ValueError
        On no samples, mismatched shapes, non-finite values, unknown or non-positive limits, or
        a non-positive ``max_rate_hz``; then no file is written.
    """
    import rerun as rr
    import rerun.blueprint as rrb

    _check(samples)
    drawn_limits = _check_limits(limits)
    t = np.asarray(samples.t, dtype=np.float64)
    rows = kept_rows(t, max_rate_hz)
    position = np.asarray(samples.position, dtype=np.float64)
    feed = np.asarray(samples.feed, dtype=np.float64)
    peak_feed = float(np.max(feed))

    series = []  # (entity, values (m,) or (m, 3)) on the time line
    limit_lines = {}  # quantity -> heights of its horizontal limit lines
    plots = []  # (title, entity paths, y range)
    for key, entity, title, _ in _QUANTITIES:
        values = np.asarray(getattr(samples, key), dtype=np.float64)
        series.append((entity, values[rows]))
        # the viewer labels few y ticks on a short plot, so the title carries the scale
        title = f"{title}: {values.min():.4g} … {values.max():.4g}"
        contents = [entity]
        if key in drawn_limits:
            limit = drawn_limits[key]
            limit_lines[key] = [limit] if key == "feed" else [limit, -limit]
            title += f", limit {limit:.4g}" if key == "feed" else f", limit ±{limit:.4g}"
            contents.append(f"/limits/{key}")
        plots.append((title, contents, _value_range([values, np.array(limit_lines.get(key, [0.0]))])))
    rotary_index = [i for i, c in enumerate("abc") if c in rotary]
    if rotary_index and samples.rotary is not None:
        angles = np.asarray(samples.rotary, dtype=np.float64)[:, rotary_index]
        series.append(("/rotary", angles[rows]))
        names = ", ".join(f"{'abc'[i]} {_ROTARY_NAMES[i]}" for i in rotary_index)
        plots.append((f"Rotary axes (degrees): {names}", ["/rotary"], _value_range([angles])))
    else:
        rotary_index = []
    extruder = "e" in rotary and samples.extrude is not None
    if extruder:
        e = np.asarray(samples.extrude, dtype=np.float64)
        series.append(("/extruder", e[rows]))
        plots.append((f"Extruder axis e (mm): {e.min():.4g} … {e.max():.4g}", ["/extruder"],
                      _value_range([e])))
    series.append(("/axes", position[rows]))
    plots.append(("Axis position (mm): x red, y green, z blue", ["/axes"], _value_range([position])))

    rec = rr.RecordingStream("jounce", recording_id=uuid.uuid4())
    rec.save(str(path), default_blueprint=_blueprint(rrb, rr, t, position, peak_feed, plots))
    try:
        rec.send_recording_name(name)
        rec.log("/path", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        strips, colours = _toolpath_strips(position, feed, peak_feed)
        rec.log(
            "/path/toolpath",
            rr.LineStrips3D(strips, colors=colours, radii=rr.Radius.ui_points(1.5)),
            static=True,
        )
        rec.log(
            "/path/tool",
            rr.Points3D.from_fields(colors=[(255, 80, 40)], radii=rr.Radius.ui_points(6.0), labels=["tool"]),
            static=True,
        )
        for key, entity, _, colour in _QUANTITIES:
            rec.log(entity, rr.SeriesLines(names=key, colors=[colour]), static=True)
        rec.log("/axes", rr.SeriesLines(names=["x", "y", "z"], colors=_AXIS_COLOURS), static=True)
        if rotary_index:
            rec.log("/rotary", rr.SeriesLines(names=["abc"[i] for i in rotary_index],
                                              colors=[_ROTARY_COLOURS[i] for i in rotary_index]),
                    static=True)
        if extruder:
            rec.log("/extruder", rr.SeriesLines(names=["e"], colors=[_EXTRUDER_COLOUR]),
                    static=True)

        # exact integer nanoseconds: float seconds would be truncated, not rounded
        nanos = np.round(t[rows] * 1e9).astype(np.int64).view("timedelta64[ns]")
        tool = np.ascontiguousarray(position[rows], dtype=np.float32)
        for lo in range(0, len(nanos), SLICE_ROWS):
            hi = lo + SLICE_ROWS
            index = [rr.TimeColumn("time", duration=nanos[lo:hi])]
            for entity, values in series:
                rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=values[lo:hi]))
            rec.send_columns("/path/tool", indexes=index, columns=rr.Points3D.columns(positions=tool[lo:hi]))

        ends = [rr.TimeColumn("time", duration=nanos[[0, -1]])]
        for key, lines in limit_lines.items():
            names = [f"{key} limit"] if len(lines) == 1 else [f"+{key} limit", f"-{key} limit"]
            rec.log(
                f"/limits/{key}",
                rr.SeriesLines(names=names, colors=[_LIMIT_COLOUR] * len(lines), widths=[1.0] * len(lines)),
                static=True,
            )
            rec.send_columns(
                f"/limits/{key}", indexes=ends, columns=rr.Scalars.columns(scalars=np.array([lines, lines]))
            )
    finally:
        # the footer (chunk manifest) is written here; without it readers reject the file
        rec.disconnect()


def write_comparison(
    path: str | Path,
    families: dict[str, Samples],
    *,
    name: str = "jounce",
    limits: dict | None = None,
    max_rate_hz: float | None = None,
) -> None:
    """Write one recording with several profile families of the same program overlaid.

    Parameters
    ----------
    path : file to create or overwrite
    families : ``{family: samples}``, in the order to draw them (entity paths in the module
        docstring); each family's samples have their own length (their cycle times differ)
    name, limits, max_rate_hz : as for ``write_recording``

    Raises
    ------
    ValueError
        As ``write_recording``, for any family's samples; or for no families.
    """
    import rerun as rr
    import rerun.blueprint as rrb

    if not families:
        raise ValueError("no profile families to compare")
    for samples in families.values():
        _check(samples)
    drawn_limits = _check_limits(limits)
    colours = {f: FAMILY_COLOURS.get(f, (200, 200, 200)) for f in families}

    distance = {}
    for family, samples in families.items():
        steps = np.linalg.norm(np.diff(np.asarray(samples.position, dtype=np.float64), axis=0), axis=1)
        distance[family] = np.concatenate([[0.0], np.cumsum(steps)])
    quantities = [("distance", "Distance along the path (mm)")] + [(k, t) for k, _, t, _ in _QUANTITIES]

    t_end = max(float(s.t[-1]) for s in families.values())
    t_all = np.array([0.0, t_end])
    every_position = np.vstack([np.asarray(s.position, dtype=np.float64) for s in families.values()])
    plots = []
    for key, title in quantities:
        arrays = [distance[f] if key == "distance" else np.asarray(getattr(s, key), dtype=np.float64)
                  for f, s in families.items()]
        lines = []
        largest = max(float(np.max(np.abs(a))) for a in arrays)
        # a limit far above every family's values would flatten their curves: name it only
        if key in drawn_limits and drawn_limits[key] <= 2.0 * largest:
            lines = [drawn_limits[key]] if key == "feed" else [drawn_limits[key], -drawn_limits[key]]
        legend = ", ".join(f"{f} {np.max(np.abs(a)):.4g}" for f, a in zip(families, arrays))
        title = f"{title}: largest |value| {legend}"
        if key in drawn_limits:
            title += f", limit {drawn_limits[key]:.4g}"
        contents = [f"/motion/{key}/**"] + ([f"/limits/{key}"] if lines else [])
        plots.append((title, contents, _value_range(arrays + [np.array(lines or [0.0])]), key, lines))

    blueprint = _comparison_blueprint(rrb, rr, t_all, every_position, list(families), plots)
    rec = rr.RecordingStream("jounce", recording_id=uuid.uuid4())
    rec.save(str(path), default_blueprint=blueprint)
    try:
        rec.send_recording_name(f"{name}: {', '.join(families)}")
        rec.log("/path", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for family, samples in families.items():
            colour = colours[family]
            position = np.asarray(samples.position, dtype=np.float64)
            strip = position if len(position) > 1 else np.vstack([position, position])
            rec.log(f"/path/{family}", rr.LineStrips3D([strip.astype(np.float32)], colors=[colour],
                                                       radii=rr.Radius.ui_points(1.5)), static=True)
            rec.log(f"/path/{family}/tool", rr.Points3D.from_fields(
                colors=[colour], radii=rr.Radius.ui_points(6.0), labels=[family]), static=True)
            t = np.asarray(samples.t, dtype=np.float64)
            rows = kept_rows(t, max_rate_hz)
            series = []
            for key, _ in quantities:
                values = distance[family] if key == "distance" else np.asarray(getattr(samples, key),
                                                                                 dtype=np.float64)
                entity = f"/motion/{key}/{family}"
                rec.log(entity, rr.SeriesLines(names=family, colors=[colour], widths=[1.5]), static=True)
                series.append((entity, values[rows]))
            nanos = np.round(t[rows] * 1e9).astype(np.int64).view("timedelta64[ns]")
            tool = np.ascontiguousarray(position[rows], dtype=np.float32)
            for lo in range(0, len(nanos), SLICE_ROWS):
                hi = lo + SLICE_ROWS
                index = [rr.TimeColumn("time", duration=nanos[lo:hi])]
                for entity, values in series:
                    rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=values[lo:hi]))
                rec.send_columns(f"/path/{family}/tool", indexes=index,
                                 columns=rr.Points3D.columns(positions=tool[lo:hi]))

        ends = [rr.TimeColumn("time", duration=np.round(t_all * 1e9).astype(np.int64).view("timedelta64[ns]"))]
        for _, _, _, key, lines in plots:
            if not lines:
                continue
            names = [f"{key} limit"] if len(lines) == 1 else [f"+{key} limit", f"-{key} limit"]
            rec.log(f"/limits/{key}", rr.SeriesLines(names=names, colors=[_LIMIT_COLOUR] * len(lines),
                                                      widths=[1.0] * len(lines)), static=True)
            rec.send_columns(f"/limits/{key}", indexes=ends,
                             columns=rr.Scalars.columns(scalars=np.array([lines, lines])))
    finally:
        rec.disconnect()


def _comparison_blueprint(rrb, rr, t, position, families, plots):
    """Toolpaths on the left, the five overlaid plots (with legends) on the right."""
    views = _time_series_views(rrb, rr, t, [plot[:3] for plot in plots], legend=True)
    lo, hi = position.min(axis=0), position.max(axis=0)
    centre = (lo + hi) / 2
    size = float(max(np.max(hi - lo), 1e-3))
    legend = ", ".join(families)
    view3d = rrb.Spatial3DView(
        origin="/path",
        name=f"Toolpath (mm): {legend}",
        eye_controls=rrb.EyeControls3D(
            kind="Orbital",
            position=centre + size * np.array([0.55, -0.95, 0.62]),
            look_target=centre,
            eye_up=[0.0, 0.0, 1.0],
        ),
    )
    return rrb.Blueprint(
        rrb.Horizontal(view3d, rrb.Vertical(*views), column_shares=[1.0, 1.3]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="time", play_state="paused"),
    )
