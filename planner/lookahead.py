"""Lookahead: the feed at every junction, from a backward and a forward pass.

What lives here: ``lookahead``, which groups segments into runs (``path.Run``), bounds
the feed at each junction (``junction``), and streams ``(unit, v_in, v_out)`` triples
whose boundary feeds the profile of each run can always meet, and ``rest_to_rest``, the
same for a few segments planned from rest to rest at once (the trial runs of corner
blending's decision). What does not: the profiles themselves, or sampling.

Feasibility in this family is not monotone. A profile keeps acceleration and jerk zero at
both ends, so the fastest change between two feeds covers (v_a + v_b) / 2 * T(|v_b - v_a|);
with T growing like the cube root of the change where snap limits it, braking from v to
v / 2 can need more room than braking from v to rest. So ``reach(L, w)`` (the highest
feed from which the run can brake to w) first falls, then rises with w. The passes take
that into account:

* backward: ``back[i]``, the highest feed at the start of run i from which the tool can
  still meet every later junction limit, the queue ending at rest. The entry feeds that
  can brake to some w in [0, back[i + 1]] form the interval [0, back[i]] with
  ``back[i] = min(junction[i], max(reach(run i, 0), reach(run i, back[i + 1])))``, the
  largest ``reach`` over [0, back[i + 1]] sitting at an end of that interval. This is
  non-decreasing in ``back[i + 1]``, so a run whose value is its junction limit
  ("bound") no longer depends on anything after it, however the queue grows.
* on a NURBS curve that choice would stop the tool between two pieces wherever a piece is
  too short to brake to the next one's feed but long enough to brake to rest. A run of
  NURBS pieces takes instead ``back[i] = min(junction[i], min over w >= back[i + 1] of
  reach(run i, w))`` = ``min(junction[i], reach(run i, max(back[i + 1], w*)))``, w* the
  feed where reach is lowest: every entry feed up to it can brake to exactly
  ``back[i + 1]`` (braking distance grows with the entry feed, reach(back[i + 1]) is at
  least that value, and lower entries cruise or accelerate). It is non-decreasing in
  ``back[i + 1]``, as the streaming needs, and never below min(junction[i],
  back[i + 1]) since reach(w) >= w: the feed drops only where a junction or the limit
  curve asks.
* forward: the head run's start feed v_in is known. Its end feed is
  ``min(back[head + 1], reach(head, v_in))`` when that is reachable; when v_in must brake
  and braking to ``back[head + 1]`` does not fit, the highest w below it that braking
  reaches (bisection on the braking distance). Runs are emitted once some later run in
  the queue is bound, because from then on their ``back[head + 1]`` is final.

Runs across blends (``_envelope``): a blend and the lines or arcs it joins meet with
continuous tangent and curvature, but each has caps of its own, so they would be separate
runs whose boundaries have zero acceleration and jerk, and a chain of them (CAM noise) would
make the feed rise and fall at every piece. Such neighbours share one run at the lower caps
where the piece with the higher feed cap is too short to gain from it.

This gives the same feeds as one pass over the whole program, while the queue holds
at most the runs within a stopping distance of the next binding junction (plus one
batch, see ``_Queue``): memory does not grow with the length of the program.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Iterable, Iterator

import numpy as np

from gcode.segments import Arc, Dwell, Line

from . import _ORDER, reach, transition
from .blend import DEFAULT_BLEND_TOL, Blend, blend_corners, corner_candidates, merge_noise
from .limits import DEFAULT_CHORD_TOL
from .caps import Caps, rest_snap, segment_caps, spiral_margin
from .junction import (KINK_SNAP_SHARE, N3_CURVE, N3_PEAK, N3_SLOPE, SAME_CURVATURE, SHARES,
                       _TANGENT_CHORD, _plain_lines, arc_ends, end_tangent, junction_feed,
                       line_direction, run_kicks_fit, turn_and_bend)
from .kernel import kernel
from .limits import Limits
from .nurbs import NurbsPiece
from .path import Run

# Moves shorter than this (mm) carry no motion and are dropped.
MIN_LENGTH = 1e-9
# A junction joins two segments into one run when what it adds to the sampled
# acceleration and jerk at full feed (``junction.kicks``) is at most this share of the
# path's and every axis's limits; the run's caps then give up that share.
MERGE_SHARE = 0.05
# Longest chain of segments merged into one run; a chain longer than this is split at a
# tangent junction, which the feed then crosses at its cap with zero acceleration.
MAX_RUN_SEGMENTS = 200_000
# Envelope (``_envelope``): feed caps within ENVELOPE_FEED (relative) count as equal, and
# segments share a run only when their acceleration and jerk caps are within
# ENVELOPE_RATIO.
ENVELOPE_FEED = 0.01
ENVELOPE_RATIO = 0.5


@dataclass(slots=True, eq=False)
class Unit:
    """One run (or dwell) in the lookahead queue.

    ``junction`` is the feed limit at its start (mm/s), ``back`` its backward-pass
    value, ``bound`` whether ``back == junction`` (final).
    """

    run: Run | None
    dwell: Dwell | None
    caps: Caps | None
    junction: float = 0.0
    back: float = 0.0
    bound: bool = False
    length: float = 0.0
    model: object = None  # the family's feed-change model for these caps
    reach0: float = -1.0  # reach from rest, once computed
    on_curve: bool = False  # a run of NURBS pieces: brakes only to the next run's feed
    lowest: float = -1.0  # on a curve: the end feed w* where reach(w) is lowest, once found
    rest_snap: float | None = None  # a lone line's snap cap from rest to rest (caps.rest_snap)

    def __post_init__(self) -> None:
        if self.run is not None:
            self.length = self.run.length


# Caps that passed ``planner.reach``'s checks, with their feed-change models; and the
# last caps objects met, by id (line caps are kept per feed, a blend keeps its own, and
# the trial runs of corner blending meet them again), each entry holding its caps.
_MODELS: dict[tuple, object] = {}
_CAPS_MODELS: dict[int, tuple] = {}


class _Queue:
    """The runs waiting for their feeds (see the module docstring).

    Pushing is cheap; every ``BATCH`` runs (and at every dwell) one backward pass runs
    from the tail back to the first run that was already bound, and the runs before the
    last bound one are emitted. Each pass costs the length of the queue, so a program
    costs O(blocks) however long its chains of unbound runs are.
    """

    BATCH = 32

    def __init__(self, family: str):
        self.family = family
        self.order = _ORDER[family]
        self.units: deque[Unit] = deque()
        self.unprocessed = 0
        self.head_feed = 0.0

    def _model(self, unit: Unit):
        """The unit's feed-change model; sets ``reach0``, its reach from rest."""
        if unit.model is None:
            c = unit.caps
            kept = _CAPS_MODELS.get(id(c))
            if kept is not None and kept[0] is c and kept[1] == self.order and \
                    0.0 <= unit.length < math.inf:
                unit.model = kept[2]
                unit.reach0 = transition.reach(kept[2], unit.length, 0.0, c.feed)
                return unit.model
            key = (self.order, c.feed, c.accel, c.jerk, c.snap)
            model = _MODELS.get(key)
            if model is None or not 0.0 <= unit.length < math.inf:
                # ``planner.reach`` raises for bad caps or length, once per caps
                reach(self.family, unit.length, 0.0, c.feed, c.accel, c.jerk, c.snap)
                model = transition.feed_change(self.order, c.accel, c.jerk, c.snap)
                if len(_MODELS) >= 4096:
                    _MODELS.clear()
                _MODELS[key] = model
            if len(_CAPS_MODELS) >= _PAIRS_KEPT:
                _CAPS_MODELS.clear()
            _CAPS_MODELS[id(c)] = (c, self.order, model)
            unit.model = model
            unit.reach0 = transition.reach(model, unit.length, 0.0, c.feed)
        return unit.model

    def _reach(self, unit: Unit, v: float) -> float:
        """``planner.reach`` for the unit's caps, without re-validating them per call."""
        model = self._model(unit)
        if v == 0.0:  # from rest (or -0.0, which reach treats alike): known
            return unit.reach0
        return transition.reach(model, unit.length, v, unit.caps.feed)

    def _lowest(self, unit: Unit) -> float:
        """The end feed w* in [0, cap] where ``reach(unit, w)`` is lowest (golden section:
        reach falls, then rises with w)."""
        if unit.lowest < 0.0:
            lo, hi = 0.0, unit.caps.feed
            g = 0.5 * (5 ** 0.5 - 1.0)
            a, b = hi - g * (hi - lo), lo + g * (hi - lo)
            ra, rb = self._reach(unit, a), self._reach(unit, b)
            for _ in range(90):
                if ra <= rb:
                    hi, b, rb = b, a, ra
                    a = hi - g * (hi - lo)
                    ra = self._reach(unit, a)
                else:
                    lo, a, ra = a, b, rb
                    b = lo + g * (hi - lo)
                    rb = self._reach(unit, b)
            unit.lowest = a if ra <= rb else b
        return unit.lowest

    def _back(self, unit: Unit, after: float) -> float:
        if unit.on_curve:
            return min(unit.junction, self._reach(unit, max(after, self._lowest(unit))))
        self._model(unit)  # sets reach0
        if unit.reach0 >= unit.junction:  # the junction bounds it whatever follows
            return unit.junction
        return min(unit.junction, max(unit.reach0, self._reach(unit, after)))

    def _end_feed(self, unit: Unit, v_in: float, limit: float) -> float:
        """Highest feasible end feed <= ``limit`` from ``v_in`` (see the module docstring)."""
        if limit >= v_in or v_in <= self._reach(unit, limit):
            return min(limit, self._reach(unit, v_in))
        # Braking to ``limit`` does not fit but braking to rest does (the backward pass
        # made sure): bisect on the braking distance for the highest w that fits.
        model, length = self._model(unit), unit.length
        lo, hi = 0.0, limit
        while hi - lo > 1e-13 * limit:
            mid = 0.5 * (lo + hi)
            if transition.change_distance(model, mid, v_in - mid) <= length:
                lo = mid
            else:
                hi = mid
        return lo

    def push(self, unit: Unit) -> Iterator[tuple[Unit, float, float]]:
        self.units.append(unit)
        self.unprocessed += 1
        if unit.dwell is not None or self.unprocessed >= self.BATCH:
            yield from self._flush(final=False)

    def finish(self) -> Iterator[tuple[Unit, float, float]]:
        yield from self._flush(final=True)

    def _flush(self, final: bool) -> Iterator[tuple[Unit, float, float]]:
        units = self.units
        self.unprocessed = 0
        # Backward, assuming rest at the end of the queue. A run bound before this pass
        # keeps its value, and so do all runs before it: they were computed from it.
        after = 0.0
        last_bound = -1
        for i in range(len(units) - 1, -1, -1):
            u = units[i]
            if u.bound:
                if last_bound < 0:
                    last_bound = i
                break
            if u.dwell is not None:
                u.back, u.bound = 0.0, True
            else:
                u.back = self._back(u, after)
                u.bound = u.back >= u.junction
            if u.bound and last_bound < 0:
                last_bound = i
            after = u.back
        # Forward: every run before the last bound one has its final limits.
        count = len(units) if final else max(last_bound, 0)
        for _ in range(count):
            head = units.popleft()
            v_in = self.head_feed
            if head.dwell is not None:
                v_out = 0.0
            else:
                v_out = self._end_feed(head, v_in, units[0].back if units else 0.0)
            self.head_feed = v_out
            if head.rest_snap is not None and v_in == 0.0 and v_out == 0.0:
                # no junction passed at speed: the snap the junctions keep is free
                c = head.caps  # ``replace(c, snap=...)``, without its field lookups
                head.caps = Caps(c.feed, c.accel, c.jerk, head.rest_snap)
            yield head, v_in, v_out


# A junction whose feed limit is below this (mm/s) is a stop: passing it at such a feed
# saves a fraction v / peak of the neighbours' time, far less than the snap a run keeps
# free for the junctions it passes at speed (``caps.reserved``; a straight run from rest
# to rest gets it back, ``rest_snap``): in the kinks' fourth-difference bound a corner of
# 90 degrees passes at 3.5e-5 mm/s with the defaults.
PRACTICAL_STOP = 1e-3
# Junctions inside a run whose directions differ by at most this (|t2 - t1|) show at most
# 2 v |t2 - t1| / T^3 < 5e-7 S in the fourth differences (250 mm/s, 1 ms, 1e6 mm/s^4).
_STRAIGHT = 1e-12


def _straight_snap(segments: list, limits: Limits) -> float | None:
    """``caps.rest_snap`` of a run of lines that goes on straight (every junction turns by
    at most ``_STRAIGHT``), the smallest over its lines; None for any other run."""
    if len(segments) == 1:  # no junction: no direction needed
        return _rest_snap(segments[0], limits)
    snap, before = None, None
    for seg in segments:
        full = _rest_snap(seg, limits)
        if full is None:
            return None
        direction = seg.rotary_rate if seg.pure_rotary else end_tangent(seg, True)
        if before is not None and float(np.abs(direction - before).max()) > _STRAIGHT:
            return None
        snap, before = full if snap is None else min(snap, full), direction
    return snap


def _rest_snap(seg, limits: Limits) -> float | None:
    """``caps.rest_snap(seg, limits)``: the path's snap limit itself for a line that moves
    no rotary axis and no E where no axis has limits (``path_caps`` of a straight segment)."""
    if seg.__class__ is Line and seg.rotary is None and seg.extrude is None and \
            not limits.has_axis_limits:
        return limits.snap
    return rest_snap(seg, limits)


def segment_limits(seg, limits: Limits) -> Caps:
    """The caps of one segment: its own ``caps(limits)`` if it has one (blends, NURBS
    pieces), else ``planner.caps.segment_caps`` (lines and arcs).

    Without per-axis limits the caps of a line or arc that moves no rotary axis and no E are
    ``path_caps`` of its feed (or the rapid rate), curvature, torsion and (arcs)
    ``spiral_margin`` alone: those are kept (``_LINE_CAPS``), a line's per feed, an arc's
    with the other three (the trial runs of corner blending meet the pieces of one arc
    again and again)."""
    own = getattr(seg, "caps", None)
    if own is not None:
        return own(limits)
    line = seg.__class__ is Line
    if (line or isinstance(seg, Arc)) and seg.rotary is None and seg.extrude is None and \
            not limits.has_axis_limits:
        memo = _LINE_CAPS.get(id(limits))
        if memo is None or memo[0] is not limits:
            memo = _LINE_CAPS[id(limits)] = (limits, {})
            if len(_LINE_CAPS) > 8:
                _LINE_CAPS.clear()
                _LINE_CAPS[id(limits)] = memo
        key = (seg.rapid, seg.feed) if line else \
            (seg.feed, seg.max_curvature, seg.torsion, spiral_margin(seg))
        caps = memo[1].get(key)
        if caps is None:
            if len(memo[1]) >= _CAPS_KEPT:
                memo[1].clear()
            caps = memo[1][key] = segment_caps(seg, limits)
        return caps
    return segment_caps(seg, limits)


# ``segment_caps`` of plain lines by limits and (rapid, feed), of plain arcs by (feed,
# curvature, torsion, spiral margin), at most ``_CAPS_KEPT`` per limits; each entry holds
# its limits, so an id reused by other limits is seen.
_LINE_CAPS: dict[int, tuple[Limits, dict]] = {}
_CAPS_KEPT = 4096


def _envelope(order: int, run: Caps, run_length: float, excess: float, caps: Caps,
              length: float) -> tuple[Caps, float] | None:
    """Caps for a run extended, across a curvature-continuous junction next to a blend,
    by a segment with other caps; None where the two are better planned apart.

    Every run boundary has zero acceleration and jerk, so a chain of blends and the
    short lines between them, each with caps of its own, would make the feed rise and
    fall at every piece (CAM noise: caps that differ a little from blend to blend). They
    share one run at the lower caps (an envelope of the feed) where the part with the
    higher feed cap is too short to gain from it: shorter than the fastest change from
    the lower feed cap to the higher one and back (with its own caps), and where neither
    loses more than ``ENVELOPE_RATIO`` of its acceleration and jerk caps. ``excess`` is
    the length of the run whose own feed cap exceeds the run's; returns the merged caps
    and the new ``excess``.
    """
    merged = Caps(min(run.feed, caps.feed), min(run.accel, caps.accel),
                  min(run.jerk, caps.jerk), min(run.snap, caps.snap))
    if merged.accel < ENVELOPE_RATIO * max(run.accel, caps.accel) or \
            merged.jerk < ENVELOPE_RATIO * max(run.jerk, caps.jerk):
        return None
    lo, hi = merged.feed, max(run.feed, caps.feed)
    if hi <= lo * (1.0 + ENVELOPE_FEED):
        return merged, excess
    higher = caps if caps.feed > run.feed else run
    model = transition.feed_change(order, higher.accel, higher.jerk, higher.snap)
    room = 2.0 * transition.change_distance(model, lo, hi - lo)
    if higher is caps:
        return (merged, excess + length) if excess + length <= room else None
    return (merged, run_length) if run_length <= room else None


def _kernel_envelope(order: int, tail, seg, run: Caps, run_length: float, excess: float,
                     caps: Caps, length: float, limits: Limits):
    """``None if _moves(*turn_and_bend(tail, seg)) else _envelope(order, run, ...)`` from
    the compiled kernel (``envelope_merge``, over the trial pieces), the very floats; False
    where it cannot take them (no kernel, another family, axis limits, a segment it does
    not take)."""
    if kernel is None or order != 3 or limits.has_axis_limits:
        return False
    a = kept_piece(tail, limits)
    b = kept_piece(seg, limits) if a else None
    if not b:
        return False
    found = kernel.envelope_merge(a, b, (run.feed, run.accel, run.jerk, run.snap), run_length,
                                  excess, (caps.feed, caps.accel, caps.jerk, caps.snap),
                                  length)
    return None if found is None else (Caps(*found[:4]), found[4])


# The junctions of a corner's pieces are met again: running the corner both ways, at
# the next corner, in the program's own lookahead (``planner.blend`` hands on the very
# objects). The last few by the pair's ids; each entry holds its pair (and limits), so a
# reused id is seen.
_PAIRS_KEPT = 256
_TURNED: dict[tuple, tuple] = {}
_JUNCTIONS: dict[tuple, tuple] = {}


def _turned(before, after) -> tuple:
    """``turn_and_bend(before, after)``, kept for repeats."""
    key = (id(before), id(after))
    kept = _TURNED.get(key)
    if kept is not None and kept[0] is before and kept[1] is after:
        return kept[2]
    turned = turn_and_bend(before, after)
    if len(_TURNED) >= _PAIRS_KEPT:
        _TURNED.clear()
    _TURNED[key] = (before, after, turned)
    return turned


def _junction(before, after, limits: Limits, period: float, family: str, turned) -> float:
    """``junction_feed(before, after, ...)``, kept for repeats (``turned``, if given, is
    ``turn_and_bend(before, after)``, which does not change the value)."""
    key = (id(before), id(after), id(limits), period, family)
    kept = _JUNCTIONS.get(key)
    if kept is not None and kept[0] is before and kept[1] is after and kept[2] is limits:
        return kept[3]
    feed = junction_feed(before, after, limits, period, family, turned)
    if len(_JUNCTIONS) >= _PAIRS_KEPT:
        _JUNCTIONS.clear()
    _JUNCTIONS[key] = (before, after, limits, feed)
    return feed


def _moves(turn, bend) -> bool:
    """``turn.any() or bend.any()`` of two 3-vectors, without numpy's reduction."""
    return any(turn.tolist()) or any(bend.tolist())


def _inside_curve(before, after) -> bool:
    """Two pieces of one NURBS block: a stop at every block end is not a stop between them."""
    return (isinstance(before, NurbsPiece) and isinstance(after, NurbsPiece)
            and before.segment is after.segment)


def _split_curves(segments, limits: Limits, period: float, chord_tol: float,
                  family: str = "smooth"):
    """NURBS segments become pieces between the critical points of their feed-limit curve
    (``planner.nurbs.split``, with the snap bounds for the smooth family); everything
    else passes through."""
    from gcode.nurbs import Nurbs

    for seg in segments:
        if isinstance(seg, Nurbs):
            from .nurbs import split

            yield from split(seg, limits, period, chord_tol, snap=family == "smooth")
        else:
            yield seg


def prepare(segments: Iterable[Line | Arc | Dwell], limits: Limits, family: str,
            period: float, exact_stop: bool = False, blend: bool = True,
            blend_tol: float = DEFAULT_BLEND_TOL, chord_tol: float = DEFAULT_CHORD_TOL,
            now=None) -> Iterator:
    """The first stages of ``lookahead`` (same arguments), which depend on the segments
    alone: NURBS curves split into pieces and, where corners are blended, lines fitted
    to arcs, CAM noise merged (``blend.merge_noise``) and each corner's blend as the two
    blocks alone decide it (``blend.corner_candidates``, whose triples it then streams).
    ``lookahead(prepare(...), ..., prepared=True)`` is ``lookahead(...)``; ``jounce plan``
    runs these stages in a second process (``cli.stages``), which finds a corner's
    candidate only where ``now()`` says so (the rest are found by the lookahead's
    ``blend_corners``)."""
    segments = _split_curves(segments, limits, period, chord_tol, family)
    if blend and not exact_stop:
        return corner_candidates(merge_noise(segments, limits, blend_tol), limits, period,
                                 blend_tol, family, now)
    return segments


def lookahead(segments: Iterable[Line | Arc | Dwell], limits: Limits, family: str,
              period: float, exact_stop: bool = False, blend: bool = True,
              blend_tol: float = DEFAULT_BLEND_TOL, chord_tol: float = DEFAULT_CHORD_TOL,
              prepared: bool = False) -> Iterator[tuple[Unit, float, float]]:
    """Stream ``(unit, v_in, v_out)`` for every run and dwell of ``segments``, in order.

    ``exact_stop`` stops at every segment end (as G61 does for the segments it covers); a
    NURBS block's pieces go on into each other.
    ``blend`` replaces G64 corners by transition curves within the program's G64 P
    tolerance, else ``blend_tol`` mm (``planner.blend``). NURBS curves are planned on the
    curve, piece by piece, with ``chord_tol`` mm of chord error allowed per period.
    ``prepared``: ``segments`` are what ``prepare`` made of them, with the same arguments.
    """
    if not prepared:
        segments = prepare(segments, limits, family, period, exact_stop, blend, blend_tol,
                           chord_tol)
    if blend and not exact_stop:
        segments = blend_corners(segments, limits, period, blend_tol, family, merged=True)
    queue = _Queue(family)
    for unit in _units(segments, limits, family, period, exact_stop):
        yield from queue.push(unit)
    yield from queue.finish()


def rest_to_rest(segments: list, limits: Limits, family: str,
                 period: float) -> list[tuple[Unit, float, float]]:
    """``list(lookahead(segments, ..., blend=False))`` for a few lines, arcs and blends
    (no NURBS, no dwells), from rest to rest: the same runs and feeds, without the
    streaming."""
    queue = _Queue(family)
    units = list(_units(segments, limits, family, period, False))
    if len(units) < _Queue.BATCH:
        # pushing them would flush nothing before ``finish`` (no dwells here)
        queue.units.extend(units)
        return list(queue.finish())
    out: list[tuple[Unit, float, float]] = []
    for unit in units:
        out.extend(queue.push(unit))
    out.extend(queue.finish())
    return out


def rest_to_rest_time(segments: list, limits: Limits, period: float) -> float | None:
    """The sum of the smooth profiles' durations over ``rest_to_rest(segments, limits,
    "smooth", period)``, in their order, from the compiled kernel (``planner.kernel``):
    ``_units`` here, the queue's two passes and the durations there, the very float. None
    where the kernel is not there or leaves it to the Python code (as many runs as a
    batch of the queue, caps that ``planner.reach`` refuses, an infeasible profile)."""
    if kernel is None:
        return None
    if not limits.has_axis_limits:
        pieces = _trial_pieces(segments, limits)
        if pieces is not None:  # the runs and junctions in the kernel too
            return kernel.trial_runs(pieces, limits.accel, limits.jerk, limits.snap, period)
    units = list(_units(segments, limits, "smooth", period, False))
    if len(units) >= _Queue.BATCH:
        return None
    return kernel.rest_to_rest3([
        (u.length, u.caps.feed, u.caps.accel, u.caps.jerk, u.caps.snap, u.junction,
         1.0 if u.on_curve else 0.0, -1.0 if u.rest_snap is None else u.rest_snap)
        for u in units])


def line_corner_times(prefix: tuple, held: Line, held_cut: float, seg: Line, blend,
                      d: float, stop: bool, limits: Limits,
                      period: float) -> tuple[float, float] | None:
    """``kernel.line_corner``: corner blending's trial runs at a corner between the lines
    ``held`` (its start already cut by ``held_cut``) and ``seg``, blended by ``blend``
    taking ``d`` of each, after the pieces ``prefix``: (with the blend, without it) as
    ``rest_to_rest_time`` sums them, the very floats, and the trial pieces of what the
    blend leaves of ``held`` and of ``seg`` (None: nothing). None where the kernel is not there
    or leaves it to the Python code (axis limits, a line that moves a rotary axis or E,
    a piece the kernel does not take, a run it refuses)."""
    if kernel is None or not _plain_lines(held, seg, limits) or held.length <= 0.0 or \
            seg.length <= 0.0:
        return None
    pieces, own = _trial_pieces(prefix, limits), _trial_pieces([blend], limits)
    if pieces is None or not own:  # a blend shorter than MIN_LENGTH too: rare
        return None
    held_caps, seg_caps = segment_limits(held, limits), segment_limits(seg, limits)
    corner = (*held.start.tolist(), *held.end.tolist(), held.length, held_cut,
              held_caps.feed, held_caps.accel, held_caps.jerk, held_caps.snap,
              *seg.start.tolist(), *seg.end.tolist(), seg.length,
              seg_caps.feed, seg_caps.accel, seg_caps.jerk, seg_caps.snap,
              float(seg.exact_stop), d)
    return kernel.line_corner(pieces, own[0], corner, stop, limits.accel,
                              limits.jerk, limits.snap, period)


def keep_piece(seg, limits: Limits, piece: tuple | None) -> None:
    """Keep ``piece`` as ``kept_piece(seg, limits)`` (``_trial_piece``'s, or made elsewhere
    with the same floats)."""
    if len(_PIECES) >= _PAIRS_KEPT:
        _PIECES.clear()
    _PIECES[id(seg)] = (seg, limits, piece)



def _trial_pieces(segments: list, limits: Limits) -> list[tuple] | None:
    """What ``kernel.trial_runs`` reads of each segment (its length, caps, kind and the
    geometry ``turn_and_bend``, ``run_kicks_fit`` and ``junction_feed`` take at its ends);
    None where a segment is not a line, arc or blend moving X, Y, Z alone (the Python code
    then groups them). Segments shorter than ``MIN_LENGTH`` are left out, as ``_units``
    leaves them. Kept for repeats: a corner's pieces are run both ways, and again at the
    next corner."""
    out = []
    for seg in segments:
        piece = kept_piece(seg, limits)
        if piece is None:
            return None
        if piece:
            out.append(piece)
    return out


def kept_piece(seg, limits: Limits) -> tuple | None:
    """``_trial_piece(seg, limits)``, kept for repeats (``_PIECES``): the tuple the kernel
    reads, () for a segment shorter than ``MIN_LENGTH``, None for one it does not take."""
    kept = _PIECES.get(id(seg))
    if kept is not None and kept[0] is seg and kept[1] is limits:
        return kept[2]
    piece = _trial_piece(seg, limits)
    keep_piece(seg, limits, piece)
    return piece


def _trial_piece(seg, limits: Limits) -> tuple | None:
    if seg.__class__ is Blend:
        if seg.extrude is not None:
            return None
    elif not isinstance(seg, (Line, Arc)) or seg.rotary is not None or seg.extrude is not None:
        return None
    length = seg.length
    if length < MIN_LENGTH:
        return ()
    caps = segment_limits(seg, limits)
    head = (length, caps.feed, caps.accel, caps.jerk, caps.snap, float(seg.exact_stop))
    if isinstance(seg, Line):  # one direction, no curvature, no third derivative
        direction = line_direction(seg)  # end_tangent's
        return (*head, 0.0, 1.0, *direction, *direction, *_NO_BEND)
    if seg.__class__ is Blend:  # its ends' (no third derivative: ``third_vector``)
        return (*head, 1.0, 0.0, *seg.end_tangent(False).tolist(),
                *seg.end_tangent(True).tolist(), *seg.curvature_vector(False).tolist(),
                *seg.curvature_vector(True).tolist(), *_NO_BEND[:6])
    return (*head, 0.0, 0.0, *arc_ends(seg))


_NO_BEND = (0.0,) * 12  # zero curvature vectors and third derivatives at both ends


# ``_trial_piece`` of the last segments by id; each entry holds its segment and limits.
_PIECES: dict[int, tuple] = {}

if kernel is not None:
    kernel.trial_constants(_TANGENT_CHORD, SAME_CURVATURE, MERGE_SHARE, PRACTICAL_STOP,
                           ENVELOPE_FEED, ENVELOPE_RATIO, _STRAIGHT, *SHARES["smooth"],
                           KINK_SNAP_SHARE, N3_SLOPE, N3_CURVE, N3_PEAK, MIN_LENGTH,
                           _Queue.BATCH)


def _units(segments: Iterable, limits: Limits, family: str, period: float,
           exact_stop: bool) -> Iterator[Unit]:
    """The runs (and dwells) of ``segments`` in order, each with its junction limit: the
    grouping of ``lookahead`` (module docstring)."""
    pending: list[Line | Arc] = []
    pending_caps: Caps | None = None
    previous: Unit | None = None  # the run before the pending one (None after a stop)
    kicked = False  # whether a junction inside the pending run has a kick
    # turn_and_bend(previous run's last segment, pending[0]) where the merge test made it
    entry: tuple | None = None

    def close_run() -> Unit:
        nonlocal pending, previous, kicked
        caps = pending_caps
        if kicked:
            # Junctions inside the run are crossed at speed with the profile's own
            # acceleration and jerk: leave room for what they add (MERGE_SHARE).
            keep = 1.0 - MERGE_SHARE
            caps = Caps(caps.feed, caps.accel * keep, caps.jerk * keep, caps.snap)
        unit = Unit(Run(pending), None, caps, on_curve=isinstance(pending[-1], NurbsPiece),
                    rest_snap=None if kicked else _straight_snap(pending, limits))
        before = previous.run.last if previous is not None else None
        if before is not None and not before.exact_stop and (
                not exact_stop or _inside_curve(before, unit.run.first)):
            unit.junction = min(unit.caps.feed, previous.caps.feed,
                                _junction(before, unit.run.first, limits, period,
                                          family, entry))
            if unit.junction < PRACTICAL_STOP:
                unit.junction = 0.0
        previous, pending, kicked = unit, [], False
        return unit

    order = _ORDER[family]
    pending_length = excess = 0.0  # the pending run's length, and see ``_envelope``
    for seg in segments:
        if isinstance(seg, Dwell):
            if pending:
                yield close_run()
            previous = None
            yield Unit(None, seg, None)
            continue
        length = seg.length
        if length < MIN_LENGTH:
            continue
        caps = segment_limits(seg, limits)
        turned = None
        if pending:
            tail = pending[-1]
            if ((not exact_stop or _inside_curve(tail, seg)) and not tail.exact_stop
                    and len(pending) < MAX_RUN_SEGMENTS):
                if caps is pending_caps or caps == pending_caps:
                    turned = turn, bend = _turned(tail, seg)
                    if run_kicks_fit(tail, seg, caps.feed, limits, period, MERGE_SHARE,
                                     turned, caps.accel, caps.jerk, family):
                        pending.append(seg)
                        pending_length += length
                        kicked = kicked or _moves(turn, bend)
                        continue
                elif isinstance(seg, Blend) or isinstance(tail, Blend):
                    merged = _kernel_envelope(order, tail, seg, pending_caps, pending_length,
                                              excess, caps, length, limits)
                    if merged is False:  # the kernel cannot take them
                        turned = turn, bend = _turned(tail, seg)
                        merged = None if _moves(turn, bend) else _envelope(
                            order, pending_caps, pending_length, excess, caps, length)
                    if merged is not None:
                        pending.append(seg)
                        pending_caps, excess = merged
                        pending_length += length
                        continue
            yield close_run()
        pending, pending_caps, entry = [seg], caps, turned
        pending_length, excess = length, 0.0
    if pending:
        yield close_run()
