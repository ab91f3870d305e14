"""Rotary axes A, B, C and the extruder axis E in the planner: their caps, their junction
kicks, their positions.

What lives here: ``rotary_caps`` (the per-axis limits of A, B, C projected on a block),
``rotary_budgets`` (what a junction where a rotary axis's rate changes adds to the kick
budgets of ``junction``) and ``run_rotary`` / ``run_rotary_end`` (the rotary positions
along a ``path.Run`` for the sampler). What does not: the geometry of the moves
(``gcode.segments``: a segment that turns the rotary axes carries ``rotary``, their
start and end, linear in its path parameter), or the profiles.

Derivation. On a segment of path length L whose rotary axis i turns by d_i degrees, the
axis is at theta_i(s) = theta_i0 + r_i s with the constant rate r_i = d_i / L (deg per
unit of path parameter), so along a profile s(t)::

    theta_i' = r_i v,  theta_i'' = r_i a,  theta_i''' = r_i j,  theta_i'''' = r_i snap

exactly, on lines and on arcs alike. Keeping the axis within its limits V_i, A_i, J_i,
S_i is therefore the same projection as for a linear axis of a line (``caps``): the path
feed, acceleration, jerk and snap are at most V_i / |r_i|, A_i / |r_i|, J_i / |r_i| and
S_i / |r_i| (G0: the axis's rapid velocity). A pure-rotary move (X, Y, Z still) has the
rotary distance as its path parameter, so |r| = 1 over the three axes together and the
path limits apply to that angular distance, number for number (deg/s, deg/s^2, ...).

Junctions. Where two segments meet, axis i's rate steps from r_i(before) to r_i(after):
at the junction feed v its velocity steps by v |dr_i| within one interpolation period,
exactly like a linear axis at a corner (``junction.kicks`` with turn |dr_i| and no
bend). That kick adds to the axis's jerk from the profiles on either side, r_i j(t),
and j(t) may be at its cap J_i / |r_i| within a period of the junction (a smooth
profile brings its jerk to zero at the snap limit, in J / S, often less than a period):
the sampled jerk of 5-axis CAM (boat-xyzac.ngc, C limited to 5000 deg/s^3) showed
6772 deg/s^3 with half the limit given to the kick. So the kick budget of a limited
rotary axis is zero: where its rate steps the junction stops
(``rotary_budgets(..., kick_room=False)``), which costs little: the half-limit budget
allowed 0.0004 mm/s there, and boat-xyzac.ngc takes 612.9 s instead of 612.2 s. Inside
a run,
``lookahead`` merges segments only where the kicks stay within a few per cent and the
run's caps give that share up, so there the limits keep their room
(``kick_room=True``). Between pure-rotary moves the path itself turns in A, B, C space:
the change of their unit directions counts against the path limits like a change of
direction of X, Y, Z.

The extruder axis E (mm) is an auxiliary axis of the same kind: on a line or an arc it
moves as e(s) = e0 + r_e s, so ``rotary_caps`` projects its limits exactly as for A, B, C,
a move of E alone is measured by |dE| (a pure move, like a pure-rotary one), and the
samples carry it (``run_extrude``). Three things differ:

* A move of E alone (a retract or a prime: X, Y, Z and A, B, C still) runs within E's own
  limits, which take the place of the path limits (``own_limits``): the tool stands
  still, and the path limits are the tool's.
* Blends (``planner.blend``) carry E too: a Bezier of the blend's degree whose control
  values are spaced as the curve's own, so E and its first three derivatives in the path
  parameter match the blocks at both ends and E reaches the blend's end at the block's E
  there (``extruder_blend_caps`` bounds it). A blended corner therefore has no E kick.
* Where E's rate steps at a junction (unblended corners, collinear lines with different
  E per mm), stopping as A, B, C do would stop a print at every corner. The profiles on
  either side move E by r_e times the path's acceleration, jerk and snap, at most
  |r_e| times the path limits; what E's own limits leave above that is free for the kick
  (``_extruder_room``): with the default limits (10000 mm/s^2, 1e6 mm/s^3, 1e9 mm/s^4)
  and r_e = 0.05 mm/mm, almost all of them. Where the profiles may take all of it (next
  to a move of E alone, or with E's limits at or below r_e times the path's) the junction
  stops.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np

from .limits import UNLIMITED_AXIS, Limits

_NEGLIGIBLE = 1e-12
# A step of a rotary rate below this share of the rate is rounding (tangent moves).
_SAME_RATE = 1e-9
_ZERO3 = np.zeros(3)


def _rate(seg) -> np.ndarray:
    rate = getattr(seg, "rotary_rate", None)
    return _ZERO3 if rate is None else rate


def extrude_end_rate(seg, at_end: bool) -> float:
    """dE/ds of ``seg`` at its end or start (0 where E stays; blends say it themselves)."""
    own = getattr(seg, "extrude_end_rate", None)
    if own is not None:
        return own(at_end)
    return seg.extrude_rate if getattr(seg, "extrude", None) is not None else 0.0


def _pairs(segment, limits: Limits):
    """(|rate|, AxisLimits) of every limited auxiliary axis ``segment`` moves."""
    out = []
    if getattr(segment, "rotary", None) is not None and limits.has_rotary_limits:
        out += [(r, axis) for r, axis in zip(np.abs(segment.rotary_rate), limits.rotary)]
    if getattr(segment, "extrude", None) is not None and limits.extruder.limited:
        out.append((abs(segment.extrude_rate), limits.extruder))
    return out


def rotary_caps(caps, segment, limits: Limits):
    """``caps`` lowered so that every rotary axis ``segment`` turns (and E, if it moves
    it) stays within its limits."""
    pairs = _pairs(segment, limits)
    if not pairs:
        return caps
    rapid = getattr(segment, "rapid", False)
    feed, accel, jerk, snap = caps.feed, caps.accel, caps.jerk, caps.snap
    for r, axis in pairs:
        if r <= _NEGLIGIBLE or not axis.limited:
            continue
        feed = min(feed, (axis.rapid_velocity if rapid else axis.velocity) / r)
        accel = min(accel, axis.acceleration / r)
        jerk = min(jerk, axis.jerk / r)
        snap = min(snap, axis.snap / r)
    if (feed, accel, jerk, snap) == (caps.feed, caps.accel, caps.jerk, caps.snap):
        return caps
    return replace(caps, feed=feed, accel=accel, jerk=jerk, snap=snap)


def rotary_budgets(before, after, limits: Limits,
                   kick_room: bool = True) -> list[tuple[float, float, float, float, float]]:
    """Extra ``(turn, bend, A, J, S)`` budgets of the junction ``before`` -> ``after``.

    One for the path where a pure-rotary move is involved (the change of the A, B, C unit
    direction, against the path limits), one per limited rotary axis whose rate changes:
    with its acceleration and jerk limits, or with none (A = J = 0: stop) unless
    ``kick_room`` (see the module docstring).
    """
    extrudes = getattr(before, "extrude", None) is not None or \
        getattr(after, "extrude", None) is not None
    if getattr(before, "rotary", None) is None and getattr(after, "rotary", None) is None \
            and not extrudes:
        return []  # neither turns A, B, C: both rates are zero, neither move is pure-rotary
    r1, r2 = _rate(before), _rate(after)
    out = []
    if extrudes:
        r1 = np.append(r1, extrude_end_rate(before, True))
        r2 = np.append(r2, extrude_end_rate(after, False))
    zero = np.zeros(len(r1))
    d1 = r1 if getattr(before, "pure_rotary", False) else zero
    d2 = r2 if getattr(after, "pure_rotary", False) else zero
    turn = float(np.linalg.norm(d2 - d1))
    if turn > 0.0:
        out.append((turn, 0.0, limits.accel, limits.jerk, limits.snap))
    scale = _SAME_RATE * max(float(np.abs(r1).max()), float(np.abs(r2).max()))
    jumps = np.abs(r2 - r1)
    for jump, axis in zip(jumps, limits.rotary):
        if axis.limited and jump > scale:
            out.append((float(jump), 0.0, axis.acceleration, axis.jerk, axis.snap)
                       if kick_room else (float(jump), 0.0, 0.0, 0.0, axis.snap))
    if extrudes and limits.extruder.limited and jumps[3] > scale:
        room = _extruder_room(limits, max(abs(float(r1[3])), abs(float(r2[3]))))
        out.append((float(jumps[3]), 0.0) + room if min(room) > 0.0 else
                   (float(jumps[3]), 0.0, 0.0, 0.0, limits.extruder.snap))
    return out


def _extruder_room(limits: Limits, rate: float) -> tuple[float, float, float]:
    """E's acceleration, jerk and snap limits less what the profiles next to a junction
    may give it there (``rate`` times the path limits, the most any block's caps allow;
    a move of E alone, ``rate`` 1, may use all of E's own)."""
    e = limits.extruder
    if rate >= 1.0:
        return (0.0, 0.0, 0.0)
    return (e.acceleration - rate * limits.accel, e.jerk - rate * limits.jerk,
            e.snap - rate * limits.snap)


def own_limits(segment, limits: Limits) -> Limits:
    """``limits``, but for a move of E alone (X, Y, Z and A, B, C still): then E's limits
    take the place of the path limits (where E leaves one unlimited, the path's stays)."""
    if getattr(segment, "extrude", None) is None or getattr(segment, "rotary", None) is not None \
            or not getattr(segment, "pure_rotary", False):
        return limits
    return _extruder_path(limits)


@functools.lru_cache(maxsize=8)
def _extruder_path(limits: Limits) -> Limits:
    e = limits.extruder

    def pick(own: float, path: float) -> float:
        return own if math.isfinite(own) else path

    return replace(limits, feed=pick(e.velocity, limits.feed),
                   rapid=pick(e.rapid_velocity, limits.rapid),
                   accel=pick(e.acceleration, limits.accel), jerk=pick(e.jerk, limits.jerk),
                   snap=pick(e.snap, limits.snap), axes=(UNLIMITED_AXIS,) * 3)


def extruder_blend_caps(caps, bounds, limits: Limits):
    """``caps`` of a blend lowered so that E stays within its limits on it.

    ``bounds`` are the largest |dE/ds|, |d2E/ds2|, |d3E/ds3| and |d4E/ds4| over the blend
    (m1 .. m4). By the chain rule (as for the path, ``planner.caps``), with the profile's
    v, a, j, q within the caps, E's velocity, acceleration, jerk and snap are at most::

        m1 v
        m2 v^2 + m1 |a|
        m3 v^3 + 3 m2 v |a| + m1 |j|
        m4 v^4 + 6 m3 v^2 |a| + m2 (4 v |j| + 3 a^2) + m1 |q|

    The tangential caps give the m1 terms at most half of E's acceleration and jerk and a
    quarter of its snap; the feed (and, where 3 m2 a^2 would not fit in S / 8, the
    acceleration) keeps the other terms within the other half (three quarters of S).
    """
    m1, m2, m3, m4 = bounds
    e = limits.extruder
    if not e.limited or (m1 <= _NEGLIGIBLE and m2 <= _NEGLIGIBLE):
        return caps
    A, J, S, V = e.acceleration, e.jerk, e.snap, e.velocity
    feed, accel, jerk, snap = caps.feed, caps.accel, caps.jerk, caps.snap
    if m1 > _NEGLIGIBLE:
        feed = min(feed, V / m1)
        accel = min(accel, 0.5 * A / m1)
        jerk = min(jerk, 0.5 * J / m1)
        snap = min(snap, 0.25 * S / m1)
    if m2 > 0.0:
        feed = min(feed, math.sqrt(0.5 * A / m2))
        accel = min(accel, math.sqrt(S / (24.0 * m2)))  # 3 m2 a^2 <= S / 8
    for _ in range(200):  # the feed's terms of the jerk and the snap
        j_terms = m3 * feed ** 3 + 3.0 * m2 * feed * accel
        s_terms = m4 * feed ** 4 + 6.0 * m3 * feed ** 2 * accel + \
            m2 * (4.0 * feed * jerk + 3.0 * accel ** 2)
        if j_terms <= 0.5 * J and s_terms <= 0.75 * S:
            break
        feed *= 0.9
    else:
        feed = 0.0
    if (feed, accel, jerk, snap) == (caps.feed, caps.accel, caps.jerk, caps.snap):
        return caps
    return replace(caps, feed=feed, accel=accel, jerk=jerk, snap=snap)


def _table(run, hold: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end rotary positions of every segment of ``run`` (m, 3) each; a segment
    that does not turn them holds where the one before it ended (``hold`` at first)."""
    m = len(run.segments)
    starts = np.empty((m, 3))
    ends = np.empty((m, 3))
    here = np.asarray(hold, dtype=float)
    for i, seg in enumerate(run.segments):
        rotary = getattr(seg, "rotary", None)
        if rotary is None:
            starts[i] = ends[i] = here
        else:
            starts[i], ends[i] = rotary[0], rotary[1]
            here = rotary[1]
    return starts, ends


def run_rotary_end(run, hold: np.ndarray) -> np.ndarray:
    """Where the rotary axes are at the end of ``run``, having been at ``hold`` before it."""
    for seg in reversed(run.segments):
        rotary = getattr(seg, "rotary", None)
        if rotary is not None:
            return rotary[1]
    return hold


def run_rotary(run, s: np.ndarray, hold: np.ndarray) -> np.ndarray:
    """A, B, C (degrees), shape (n, 3), at run path parameters ``s`` (n,); ``s = length``
    gives the end exactly. ``hold`` is where they are before the run."""
    s = np.asarray(s, dtype=float)
    segments = run.segments
    if len(segments) == 1:
        seg = segments[0]
        if getattr(seg, "rotary", None) is None:
            return np.broadcast_to(np.asarray(hold, dtype=float), s.shape + (3,)).copy()
        return seg.rotary_point(np.clip(s, 0.0, seg.length))
    starts, ends = _table(run, hold)
    idx = np.minimum(np.searchsorted(run.ends, s, side="right"), len(segments) - 1)
    lengths = np.diff(np.concatenate(([0.0], run.ends)))
    first = np.concatenate(([0.0], run.ends[:-1]))
    u = np.clip((s - first[idx]) / lengths[idx], 0.0, 1.0)[:, None]
    out = starts[idx] * (1.0 - u) + ends[idx] * u
    at_end = s >= run.length
    if np.any(at_end):
        out[at_end] = ends[-1]
    return out


def run_extrude_end(run, hold: float) -> float:
    """Where E is at the end of ``run``, having been at ``hold`` before it."""
    for seg in reversed(run.segments):
        extrude = getattr(seg, "extrude", None)
        if extrude is not None:
            return float(extrude[-1])
    return hold


def run_extrude(run, s: np.ndarray, hold: float) -> np.ndarray:
    """E (mm), shape (n,), at run path parameters ``s`` (n,); ``s = length`` gives the end
    exactly. ``hold`` is where E is before the run. Lines and arcs move it linearly,
    blends along their own curve (their ``extrude_point``)."""
    s = np.asarray(s, dtype=float)
    segments = run.segments
    if len(segments) == 1:
        seg = segments[0]
        if getattr(seg, "extrude", None) is None:
            return np.full(s.shape, float(hold))
        return seg.extrude_point(np.clip(s, 0.0, seg.length))
    m = len(segments)
    starts, ends = np.empty(m), np.empty(m)
    here = float(hold)
    curved = []
    for i, seg in enumerate(segments):
        extrude = getattr(seg, "extrude", None)
        if extrude is None:
            starts[i] = ends[i] = here
        else:
            starts[i], ends[i] = extrude[0], extrude[-1]
            here = float(extrude[-1])
            if len(extrude) > 2:  # a blend's control values
                curved.append(i)
    idx = np.minimum(np.searchsorted(run.ends, s, side="right"), m - 1)
    lengths = np.diff(np.concatenate(([0.0], run.ends)))
    first = np.concatenate(([0.0], run.ends[:-1]))
    local = np.clip(s - first[idx], 0.0, lengths[idx])
    u = np.clip(local / lengths[idx], 0.0, 1.0)
    out = starts[idx] * (1.0 - u) + ends[idx] * u
    for i in curved:
        rows = idx == i
        if rows.any():
            out[rows] = segments[i].extrude_point(local[rows])
    at_end = s >= run.length
    if np.any(at_end):
        out[at_end] = ends[-1]
    return out


# Parameters at which ``extrude_bounds`` measures a blend's E, and the margin it adds for
# what falls between them (smooth ratios of polynomials of degree 7).
_BOUND_POINTS = 513
_BOUND_MARGIN = 1.02


def extrude_bounds(control: np.ndarray, extrude: np.ndarray) -> tuple[float, ...]:
    """Largest |dE/ds|, |d2E/ds2|, |d3E/ds3|, |d4E/ds4| along a blend whose curve has
    Bezier control points ``control`` (8, 3) and E the control values ``extrude`` (8,).

    With sigma = |B'(u)| and its u-derivatives (sigma sigma' = B'.B'', sigma'^2 +
    sigma sigma'' = B''.B'' + B'.B''', 3 sigma' sigma'' + sigma sigma''' = 3 B''.B''' +
    B'.B''''), the inverse u(s) has u_s = 1/sigma, u_ss = -sigma'/sigma^3,
    u_sss = (3 sigma'^2 - sigma sigma'')/sigma^5 and
    u_ssss = (10 sigma sigma' sigma'' - sigma^2 sigma''' - 15 sigma'^3)/sigma^7, and
    Faa di Bruno's formula gives E's derivatives in s from E(u)'s (``_chain``). Sampled
    on ``_BOUND_POINTS`` parameters, then twice on 33 between the neighbours of the
    largest sample (near a reversal they peak sharply), as ``planner.blend._shape`` does;
    ``_BOUND_MARGIN`` covers what falls between the samples.
    """
    from .blend import _derivative_controls  # blend uses this module

    curve = _derivative_controls(control)
    push = _derivative_controls(extrude[:, None])
    u = np.linspace(0.0, 1.0, _BOUND_POINTS)
    values = np.abs(np.array(_derivatives_at(curve, push, _bound_bases())))  # (4, points)
    i = values.argmax(axis=1)
    best = values[np.arange(4), i]
    lo, hi = u[np.maximum(i - 1, 0)], u[np.minimum(i + 1, len(u) - 1)]
    steps = np.linspace(0.0, 1.0, 33)
    for _ in range(2):  # the four peaks refined together: one evaluation of 4 x 33 points
        fine = lo[:, None] + (hi - lo)[:, None] * steps  # (4, 33)
        w = np.abs(np.array(_derivatives_at(curve, push, _bases(fine.ravel()))))
        w = w.reshape(4, 4, 33)[np.arange(4), np.arange(4)]  # quantity q at its own grid
        k = w.argmax(axis=1)
        best = np.maximum(best, w[np.arange(4), k])
        centre = fine[np.arange(4), k]
        step = (hi - lo) / 32.0
        lo, hi = np.maximum(centre - step, 0.0), np.minimum(centre + step, 1.0)
    return tuple(float(_BOUND_MARGIN * b) for b in best)


def _bases(u: np.ndarray) -> tuple[np.ndarray, ...]:
    """Bernstein bases of degrees 6, 5, 4, 3 (a degree-7 curve's derivatives) at ``u``."""
    from .blend import _bernstein

    return tuple(_bernstein(n, u) for n in (6, 5, 4, 3))


@functools.cache
def _bound_bases() -> tuple[np.ndarray, ...]:
    """``_bases`` at the ``_BOUND_POINTS`` parameters, built on first use."""
    return _bases(np.linspace(0.0, 1.0, _BOUND_POINTS))


def _derivatives_at(curve, push, bases):
    """dE/ds .. d4E/ds4 where ``bases`` were evaluated, from the derivative control points
    of the curve (``curve``) and of E (``push``)."""
    b1, b2, b3, b4 = (basis @ c for basis, c in zip(bases, curve))
    e1, e2, e3, e4 = ((basis @ c)[:, 0] for basis, c in zip(bases, push))
    return _chain(b1, b2, b3, b4, e1, e2, e3, e4)


def _chain(b1, b2, b3, b4, e1, e2, e3, e4):
    """dE/ds .. d4E/ds4 from the u-derivatives of the curve (b, (n, 3)) and of E (n,)."""
    def dot(x, y):
        return np.einsum("ij,ij->i", x, y)

    sigma = np.sqrt(dot(b1, b1))
    s1 = dot(b1, b2) / sigma
    s2 = (dot(b2, b2) + dot(b1, b3) - s1 * s1) / sigma
    s3 = (3.0 * dot(b2, b3) + dot(b1, b4) - 3.0 * s1 * s2) / sigma
    u1 = 1.0 / sigma
    u2 = -s1 / sigma ** 3
    u3 = (3.0 * s1 * s1 - sigma * s2) / sigma ** 5
    u4 = (10.0 * sigma * s1 * s2 - sigma * sigma * s3 - 15.0 * s1 ** 3) / sigma ** 7
    return (e1 * u1,
            e2 * u1 * u1 + e1 * u2,
            e3 * u1 ** 3 + 3.0 * e2 * u1 * u2 + e1 * u3,
            e4 * u1 ** 4 + 6.0 * e3 * u1 * u1 * u2 + e2 * (3.0 * u2 * u2 + 4.0 * u1 * u3)
            + e1 * u4)
