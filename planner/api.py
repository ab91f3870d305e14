"""A small Python API for scripts and notebooks: read a program, plan it, get numpy arrays.

What lives here: thin functions over ``gcode`` and ``planner`` with the machine-file
precedence of the command line, and the figures ``jounce info`` and ``jounce segments``
print (``summary``, ``segment_records``, ``bounding_box``) as plain data. What does not:
formatting for people, files other than the inputs, click or rerun.

Example::

    from planner import api

    program = api.read("samples/part.ngc")         # gcode.Program; raises gcode.GCodeError
    machine = api.machine("samples/mill.toml")      # or api.machine() for the defaults
    planned = api.plan(program, machine)            # Plan: .duration, .peak_feed, .blocks ...
    s = api.setpoints(planned, machine.period)      # Samples of numpy arrays:
    s.t, s.position[:, 0], s.feed                   # (n,) s, (n,) mm, (n,) mm/s

Units are mm and s throughout (feeds in mm/s, not per minute).
"""

from __future__ import annotations

import math
import os
from typing import Iterable

import numpy as np

import gcode
from gcode.program import Program

from .limits import DEFAULT_MACHINE, DEFAULT_PERIOD, FAMILIES, Machine, load_machine
from .samples import Samples
from .trajectory import Plan
from .trajectory import plan as _plan
from .trajectory import sample as _sample

__all__ = ["read", "read_text", "machine", "plan", "setpoints", "summary", "segment_records",
           "bounding_box", "segment_type"]


def read(path: str | os.PathLike, machine: Machine | None = None) -> Program:
    """The part program at ``path`` as segments in mm, read against ``machine``'s
    settings (its ``[setup]``: offsets, tool table ...); raises ``gcode.GCodeError``."""
    return gcode.parse_file(path, machine.settings if machine is not None else None)


def read_text(text: str, filename: str = "<string>") -> Program:
    """A part program from a string; raises ``gcode.GCodeError``."""
    return gcode.parse_text(text, filename)


def machine(path: str | os.PathLike | None = None, *, profile: str | None = None,
            period: float | None = None, **limits: float) -> Machine:
    """The machine file at ``path`` (embedded defaults if None) with overrides on top.

    ``limits`` are ``feed``, ``accel``, ``jerk``, ``snap``, ``rapid`` in mm/s ... mm/s^4
    (per second, unlike the command line's ``--max-feed``). Raises
    ``planner.limits.MachineFileError`` for a bad file.
    """
    base = DEFAULT_MACHINE if path is None else load_machine(path)
    return base.with_overrides(profile=profile, period=period, **limits)


def _segments(program_or_segments) -> list:
    if isinstance(program_or_segments, Program):
        return program_or_segments.segments
    return list(program_or_segments)


def plan(program: Program | Iterable, machine: Machine | None = None,
         family: str | None = None) -> Plan:
    """Plan a program (or a list of segments) with ``machine``'s limits and profile."""
    m = machine or DEFAULT_MACHINE
    return _plan(_segments(program), m.limits, family or m.profile, **m.planning())


def setpoints(planned: Plan, period: float = DEFAULT_PERIOD) -> Samples:
    """All setpoints of ``planned`` on the grid ``t = k * period`` in one ``Samples``.

    For long programs iterate ``planner.trajectory.sample(planned, period)`` instead: it
    yields chunks in bounded memory. If the program turns a rotary axis, ``rotary`` holds
    A, B, C (degrees, (n, 3)); if it moves the extruder axis, ``extrude`` holds E (mm, (n,)).
    """
    turns = any(getattr(s, "rotary", None) is not None for b in planned.blocks
                for s in b.segments)
    pushes = any(getattr(s, "extrude", None) is not None for b in planned.blocks
                 for s in b.segments)
    return Samples.concat(list(_sample(planned, period, rotary=np.zeros(3) if turns else None,
                                       extrude=0.0 if pushes else None)))


def segment_type(segment) -> str:
    """``rapid``, ``line``, ``arc``, ``dwell`` or ``nurbs`` (the segment's ``kind``)."""
    kind = getattr(segment, "kind", type(segment).__name__.lower())
    if kind == "line" and getattr(segment, "rapid", False):
        return "rapid"
    return kind


def _arc_extremes(arc) -> np.ndarray:
    """End points and the points where an arc crosses the in-plane axis directions."""
    p, q, _ = arc.axes
    theta0 = math.atan2(arc.start[q] - arc.center[q], arc.start[p] - arc.center[p])
    lo, hi = sorted((theta0, theta0 + arc.sweep))
    first = math.ceil(lo / (math.pi / 2))
    angles = [k * math.pi / 2 for k in range(first, int(math.floor(hi / (math.pi / 2))) + 1)]
    s = np.array([(a - theta0) / arc.sweep * arc.length for a in angles]) if arc.sweep else np.zeros(0)
    return np.vstack([arc.start, arc.end, arc.point(s)]) if len(s) else np.vstack([arc.start, arc.end])


def bounding_box(segments: Iterable) -> tuple[np.ndarray, np.ndarray] | None:
    """Smallest and largest x, y, z (mm) the programmed path reaches; None if it is empty.

    Exact for lines and circular arcs (their extremes lie at the ends or where the tangent
    is parallel to an axis); curves of other kinds are sampled at 256 points.
    """
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for seg in segments:
        kind = segment_type(seg)
        if kind == "dwell":
            points = np.asarray(seg.position, dtype=float)[None, :]
        elif kind in ("line", "rapid"):
            points = np.vstack([seg.start, seg.end])
        elif kind == "arc":
            points = _arc_extremes(seg)
        elif hasattr(seg, "point") and getattr(seg, "length", 0.0) > 0:
            points = seg.point(np.linspace(0.0, seg.length, 256))
        else:
            continue
        lo = np.minimum(lo, points.min(axis=0))
        hi = np.maximum(hi, points.max(axis=0))
    return None if not np.all(np.isfinite(lo)) else (lo, hi)


def _xyz(values) -> list[float] | None:
    return None if values is None else [float(v) for v in values]


def segment_records(segments: Iterable) -> list[dict]:
    """The segments as plain data: ``line``, ``type``, ``start``, ``end`` ([x, y, z] mm),
    ``center`` (arcs: [x, y, z], the normal coordinate that of the start), ``length`` (mm),
    ``feed`` (mm/s; None for rapids, which run at the machine's rapid rate, and dwells);
    arcs add ``plane`` (17, 18, 19), ``sweep`` (rad, signed, + counter-clockwise) and
    ``radius`` (mm); dwells ``seconds``; NURBS curves ``degree``, ``control_points``
    ([[x, y, z], ...] mm), ``weights`` and ``knots``; a move that turns rotary axes
    ``rotary`` ([[a, b, c] at the start, [a, b, c] at the end], degrees; its ``length`` and
    ``feed`` are in degrees and deg/s when X, Y, Z stand still); a move of the extruder
    axis ``extrude`` ([E at the start, E at the end], mm; a move of E alone has its
    ``length`` and ``feed`` in mm and mm/s of E)."""
    records = []
    for seg in segments:
        kind = segment_type(seg)
        record = {"line": int(seg.line), "type": kind}
        if kind == "dwell":
            position = _xyz(seg.position)
            record.update(start=position, end=position, length=0.0, feed=None,
                          seconds=float(seg.seconds))
        else:
            record.update(start=_xyz(getattr(seg, "start", None)), end=_xyz(getattr(seg, "end", None)))
            if kind == "arc":
                center = np.array(seg.center, dtype=float)
                center[seg.axes[2]] = seg.start[seg.axes[2]]
                record["center"] = _xyz(center)
            record["length"] = float(seg.length)
            feed = getattr(seg, "feed", None)
            record["feed"] = None if kind == "rapid" or feed is None else float(feed)
            if kind == "arc":
                record.update(plane=int(seg.plane), sweep=float(seg.sweep), radius=float(seg.radius))
            if getattr(seg, "rotary", None) is not None:
                record["rotary"] = [_xyz(seg.rotary[0]), _xyz(seg.rotary[1])]
            if getattr(seg, "extrude", None) is not None:
                record["extrude"] = [float(seg.extrude[0]), float(seg.extrude[1])]
            curve = getattr(seg, "curve", None) if kind == "nurbs" else None
            if curve is not None:
                record.update(degree=int(curve.degree),
                              control_points=[_xyz(p) for p in curve.control_points],
                              weights=[float(w) for w in curve.weights],
                              knots=[float(k) for k in curve.knots])
        records.append(record)
    return records


#: How ``summary`` groups profile cases: the paper's names, everything else under "other".
CASE_GROUPS = ("complete", "paper-1", "paper-2", "paper-3", "other")


def summary(program: Program, machine: Machine | None = None) -> dict:
    """What ``jounce info`` reports about ``program``, as plain data (mm, s, mm/s).

    Keys: ``program``, ``lines``, ``segments`` (counts by type), ``family``,
    ``cycle_time`` (s, ``family``), ``cycle_times`` (s, each family), ``blocks``,
    ``cases`` (profile cases of ``family`` as the planner names them), ``case_groups``
    (complete, paper-1..3, other), ``peak_feed`` (mm/s), ``dwell_time`` (s),
    ``path_length`` ({"feed", "rapid", "total"}, mm), ``bounding_box``
    ({"min", "max"}: [x, y, z] mm, or None), ``warnings`` (count).
    """
    m = machine or DEFAULT_MACHINE
    segments = program.segments
    counts = {kind: 0 for kind in ("rapid", "line", "arc", "dwell", "nurbs")}
    lengths = {"feed": 0.0, "rapid": 0.0}
    dwell = 0.0
    for seg in segments:
        kind = segment_type(seg)
        counts[kind] = counts.get(kind, 0) + 1
        if kind == "dwell":
            dwell += seg.seconds
        elif not getattr(seg, "pure_rotary", False):  # that length is in degrees
            lengths["rapid" if kind == "rapid" else "feed"] += float(seg.length)
    plans = {family: plan(segments, m, family) for family in FAMILIES}
    chosen = plans[m.profile]
    groups = {g: 0 for g in CASE_GROUPS}
    for case, n in chosen.cases.items():
        groups[case if case in groups else "other"] += n
    box = bounding_box(segments)
    return {
        "program": program.filename,
        "lines": program.lines,
        "segments": counts,
        "family": m.profile,
        "cycle_time": chosen.duration,
        "cycle_times": {family: p.duration for family, p in plans.items()},
        "blocks": len(chosen.blocks),
        "cases": dict(sorted(chosen.cases.items())),
        "case_groups": groups,
        "peak_feed": chosen.peak_feed,
        "dwell_time": dwell,
        "path_length": {**lengths, "total": lengths["feed"] + lengths["rapid"]},
        "bounding_box": None if box is None else {"min": _xyz(box[0]), "max": _xyz(box[1])},
        "warnings": len(program.warnings),
    }
