"""How fast the tool may pass from one segment into the next.

What lives here: ``junction_feed``, the highest feed at the point where two segments
meet, from the change of direction and of curvature there. What does not: how the
feed gets there (``lookahead``) or blending corners away.

The tool follows the programmed path exactly, so at a junction its velocity vector turns
(or its acceleration or jerk changes) between two samples.

What the sampled positions show. A step at time t0 of the velocity by dv, of the
acceleration by da and of the jerk by dj (vectors) adds to the n-th forward difference
Delta^n p / T^n, besides the average of the smooth n-th derivative that it always is,
dv M_n''(x), da M_n'(x), dj M_n(x) (x = t0 - the first sample's time, M_n the B-spline of
order n on the knots 0, T, .., n T with integral 1: Delta^n f / T^n is the integral of
f^(n) against it, and a step's derivatives are Dirac's delta and its derivatives). With
N_3 the cardinal cubic B-spline (peak N_3 = 2/3, |N_3'| <= 2/3 at 4/3, N_3'' = 1, -2, 1 at its
inner knots) and N_2 the quadratic one (peak 3/4, |N_2'| <= 1), per axis (and for the
resultant)::

    fourth: |dv| 2 / T^3 + |da| (2/3) / T^2 + |dj| (2/3) / T
    third:  |dv| / T^2 + |da| (3/4) / T
    second: |dv| / T

where, p1, p2, p3 being the arc-length derivatives of the path (unit tangent, curvature
vector k N, its derivative) on either side and v, a, j the profile's feed, tangential
acceleration and jerk there (d/dt of p1 v, p1 a + p2 v^2, p1 j + 3 p2 v a + p3 v^3)::

    dv = v dp1,   da = a dp1 + v^2 dp2,   dj = j dp1 + 3 v a dp2 + v^3 dp3

(``kicks``; ``N3_PEAK``, ``N3_SLOPE``, ``N3_CURVE`` name the constants). A corner (dp1 of
length 2 sin(d / 2) for the angle d), a curvature jump (a line into a tangent arc, an arc
into one of another radius: dp2) and a jump of p3 (an arc's -k^2 T + k tau B against a
line's 0, or a NURBS curve's C2 knot) all count.

The junction feed keeps the acceleration and jerk kicks within ``SHARE`` of the path's
acceleration and jerk limits (its components on each axis within ``SHARE`` of that
axis's), and, for the smooth family, the snap kick within ``KINK_SNAP_SHARE`` of the
snap limits: the profiles on either side keep that share of every snap limit free
(``planner.caps`` plans them with (1 - ``KINK_SNAP_SHARE``) S), since a smooth profile
leaves a junction with zero acceleration and jerk but its snap at the cap at once. So
every fourth difference of the positions stays within S (the third within J, the second
within A). Where a limited rotary axis's rate steps, the junction stops
(``planner.rotary``).

Collinear lines and truly tangent junctions get no limit beyond the two segments' own
caps (``TANGENT_TOL`` is the angle below which a junction counts as tangent: what it
leaves, 2 v TANGENT_TOL / T^3 = 5e-4 S at 250 mm/s, the reserve covers). A corner of
more than a fraction of a degree comes out as a practical stop: 3.5e-5 mm/s at 90 degrees
with S = 1e6 mm/s^4 and T = 1 ms.
"""

from __future__ import annotations

import math

import numpy as np

from gcode.segments import Arc, Line

from .caps import KINK_SNAP
from .kernel import kernel
from .limits import Limits
from .rotary import rotary_budgets

SHARE = 0.5
# Junctions whose directions differ by less than this (radians) are tangent.
TANGENT_TOL = 1e-9
_TANGENT_CHORD = 2.0 * math.sin(0.5 * TANGENT_TOL)  # |t2 - t1| at TANGENT_TOL
# Curvature vectors that differ by at most this share of the larger are the same: a blend
# ends on the curvature of the arc it joins, and the two are worked out apart, so their
# difference is rounding (1e-17 /mm on a 5 mm arc), which the lookahead must not read as
# a curvature jump (``lookahead._moves``: a blend and its arc then share a run or not by
# the last bit).
SAME_CURVATURE = 1e-9


def end_tangent(seg: Line | Arc, at_end: bool) -> np.ndarray:
    """Unit tangent at the start or end of ``seg``; curves other than lines and arcs say
    it themselves (``end_tangent(at_end)``). A line's is kept (read-only) for repeats."""
    if isinstance(seg, Line):
        kept = _DIRECTIONS.get(id(seg))
        if kept is not None and kept[0] is seg:
            return kept[1]
        if seg.pure_rotary:  # X, Y, Z stand still; planner.rotary has its direction
            direction = np.zeros(3)
        else:
            direction = np.array(line_direction(seg))
        direction.flags.writeable = False
        if len(_DIRECTIONS) >= _DIRECTIONS_KEPT:
            _DIRECTIONS.clear()
        _DIRECTIONS[id(seg)] = (seg, direction)
        return direction
    if isinstance(seg, Arc):
        return _arc_tangent(seg, at_end)
    own = getattr(seg, "end_tangent", None)
    if own is not None:
        return own(at_end)
    return seg.tangent(np.array([seg.length if at_end else 0.0]))[0]


def line_direction(line: Line) -> tuple[float, float, float]:
    """(end - start) / length of a line that moves X, Y or Z, per coordinate: the floats of
    numpy's arithmetic on the arrays."""
    (x0, y0, z0), (x1, y1, z1) = line.start.tolist(), line.end.tolist()
    length = line.length
    return (x1 - x0) / length, (y1 - y0) / length, (z1 - z0) / length


def _arc_tangent(arc: Arc, at_end: bool) -> np.ndarray:
    """``arc.tangent`` at its start or end (``_arc_tangent_floats``)."""
    if kernel is not None:
        return np.array(_kept_ends(arc)[3:6] if at_end else _kept_ends(arc)[:3])
    return np.array(_arc_tangent_floats(arc, at_end))


def _arc_tangent_floats(arc: Arc, at_end: bool) -> list[float]:
    """``arc.tangent`` at its start or end, in scalars: the same operations in the same
    order (numpy's sin and cos of float64 are the C library's, which ``math`` calls)."""
    p, q, n = arc.axes
    start, center = arc.start, arc.center
    L = arc.length
    u = ((L if at_end else 0.0) / L) if L > 0 else 0.0
    theta = math.atan2(start[q] - center[q], start[p] - center[p]) + arc.sweep * u
    rw = arc.radius * arc.sweep
    out = [0.0] * 3
    out[p] = -rw * math.sin(theta)
    out[q] = rw * math.cos(theta)
    out[n] = arc.rise
    return [x / L for x in out] if L > 0 else [x * 0.0 for x in out]


# The directions of the last lines asked for, by id; each entry holds its line, so a
# reused id is seen. A line's direction is asked for at both of its junctions, by the
# lookahead's merge test and junction limit, and by corner blending and its trial runs.
_DIRECTIONS_KEPT = 512
_DIRECTIONS: dict[int, tuple] = {}


def curvature_vector(seg: Line | Arc, at_end: bool) -> np.ndarray:
    """k * N at the start or end of ``seg`` (1/mm): zero on lines (the shared, read-only
    ``_ZERO``), towards the axis on arcs; other curves say it themselves
    (``curvature_vector(at_end)``)."""
    if isinstance(seg, Line):
        return _ZERO
    if not isinstance(seg, Arc):
        if hasattr(seg, "curvature_vector"):
            return seg.curvature_vector(at_end)
        # dT/ds = k N, from the tangent a small step inside the end.
        L = seg.length
        h = 1e-6 * L
        s = np.array([L - h, L] if at_end else [0.0, h])
        t1, t2 = seg.tangent(s)
        return (t2 - t1) / h
    if kernel is not None:
        return np.array(_kept_ends(seg)[9:12] if at_end else _kept_ends(seg)[6:9])
    return np.array(_arc_curvature_floats(seg, at_end))


def _arc_curvature_floats(arc: Arc, at_end: bool) -> list[float]:
    """``curvature_vector`` of an arc, in scalars: towards the axis, its curvature long
    (the vector to the axis itself where the end lies on the axis)."""
    point = arc.end if at_end else arc.start
    p, q, _ = arc.axes
    out = [0.0] * 3
    out[p] = float(arc.center[p] - point[p])
    out[q] = float(arc.center[q] - point[q])
    norm = math.hypot(out[p], out[q])
    if norm > 0:
        scale = arc.max_curvature / norm
        out = [x * scale for x in out]
    return out


def arc_ends(arc: Arc) -> tuple[float, ...]:
    """``end_tangent``, ``curvature_vector`` and ``third_vector`` of ``arc`` at its start
    and at its end, as floats (their scalar cores), 18: t0, t1, k0, k1, p3 at 0, p3 at the
    end, each x, y, z. Asked for every piece of an arc that corner blending's trial runs
    take: the compiled kernel's ``arc_ends`` where it is there (the very floats, from the
    arc's own radii and curvature; about 4 us against 20 for the scalars here)."""
    if kernel is not None:
        return _kept_ends(arc)
    return _arc_ends_floats(arc)


def _kept_ends(arc: Arc) -> tuple[float, ...]:
    """``arc_ends`` from the compiled kernel (else the scalars), kept by the arc: its ends
    are asked for by corner blending, its trial runs and the lookahead, and an arc is not
    changed after it is made (a pickled one brings them along)."""
    kept = arc.__dict__.get("_ends")
    if kept is None:
        kept = kernel.arc_ends(arc)
        if kept is None:
            kept = _arc_ends_floats(arc)
        arc.__dict__["_ends"] = kept
    return kept


def _arc_ends_floats(arc: Arc) -> tuple[float, ...]:
    """``arc_ends`` from the scalar end functions."""
    return (*_arc_tangent_floats(arc, False), *_arc_tangent_floats(arc, True),
            *_arc_curvature_floats(arc, False), *_arc_curvature_floats(arc, True),
            *_arc_third_floats(arc, False), *_arc_third_floats(arc, True))


def turn_and_bend(before, after) -> tuple[np.ndarray, np.ndarray]:
    """t2 - t1 (direction change) and k2 N2 - k1 N1 (curvature-vector change, 1/mm) where
    ``before`` meets ``after``, both shape (3,); a tangent junction has a zero turn, and
    curvature vectors equal to ``SAME_CURVATURE`` of the larger a zero bend."""
    turn = end_tangent(after, False) - end_tangent(before, True)
    if _norm(turn) <= _TANGENT_CHORD:
        turn = _ZERO  # zeros (shared, read-only)
    if isinstance(before, Line) and isinstance(after, Line):
        return turn, _ZERO  # zeros(3) - zeros(3), the curvature vectors of lines
    k_after, k_before = curvature_vector(after, False), curvature_vector(before, True)
    if k_after is _ZERO and k_before is _ZERO:  # a line and a line blend: no bend
        return turn, _ZERO
    bend = k_after - k_before
    if _norm(bend) <= SAME_CURVATURE * max(_norm(k_after), _norm(k_before)):
        bend = _ZERO
    return turn, bend


def _norm(v: np.ndarray) -> float:
    """``float(np.linalg.norm(v))`` of a vector, bit for bit (the same dot and square root)
    without ``norm``'s dispatch."""
    return math.sqrt(float(v.dot(v)))


def third_vector(seg, at_end: bool) -> np.ndarray:
    """p3 = d^3 p / ds^3 (1/mm^2) at the start or end of ``seg``: zero on lines; on arcs
    and helices r w^3 (sin theta, -cos theta) in the plane (w = sweep / length, theta the
    angle of the point about the centre; the normal axis moves linearly, a spiral's radius
    change is neglected as in ``gcode.segments.Arc.tangent``); other curves say it
    themselves (``third_vector(at_end)``), or have none (zero)."""
    if isinstance(seg, Line):
        return _ZERO
    if isinstance(seg, Arc):
        if kernel is not None:
            return np.array(_kept_ends(seg)[15:] if at_end else _kept_ends(seg)[12:15])
        return np.array(_arc_third_floats(seg, at_end))
    if hasattr(seg, "third_vector"):
        return seg.third_vector(at_end)
    return _ZERO


def _arc_third_floats(arc: Arc, at_end: bool) -> list[float]:
    """``third_vector`` of an arc, in scalars."""
    point = arc.end if at_end else arc.start
    p, q, _ = arc.axes
    dx, dy = float(point[p] - arc.center[p]), float(point[q] - arc.center[q])
    out = [0.0] * 3
    if math.hypot(dx, dy) > 0.0 and arc.length > 0.0:
        w = arc.sweep / arc.length
        # r w^3 (sin, -cos) = w^3 (dy, -dx)
        out[p], out[q] = w ** 3 * dy, -(w ** 3) * dx
    return out


def jump_of_third(before, after) -> np.ndarray:
    """p3(after) - p3(before) where ``before`` meets ``after`` (1/mm^2, shape (3,))."""
    if isinstance(before, Line) and isinstance(after, Line):
        return _ZERO
    p3_after, p3_before = third_vector(after, False), third_vector(before, True)
    if p3_after is _ZERO and p3_before is _ZERO:  # neither has one (blends): zeros
        return _ZERO
    return p3_after - p3_before


_ZERO = np.zeros(3)
_ZERO.flags.writeable = False
# The same zeros for ``planner.blend``: a line blend's end curvature vectors, which
# ``turn_and_bend`` then knows without arithmetic.
ZERO = _ZERO


def _budgets(turn: np.ndarray, bend: np.ndarray, jump: np.ndarray, limits: Limits):
    """(|turn|, |bend|, |jump|, A, J, S) for the path and for every axis that has limits."""
    out = [(_norm(turn), _norm(bend), _norm(jump), limits.accel, limits.jerk, limits.snap)]
    if not limits.has_axis_limits:
        return out
    for t_i, b_i, d_i, axis in zip(np.abs(turn), np.abs(bend), np.abs(jump), limits.axes):
        if axis.limited and (t_i > 0.0 or b_i > 0.0 or d_i > 0.0):
            out.append((float(t_i), float(b_i), float(d_i), axis.acceleration, axis.jerk,
                        axis.snap))
    return out


def _rotary(before, after, limits: Limits, kick_room: bool):
    """``rotary_budgets`` with a zero p3 jump (rotary axes move linearly in the path)."""
    return [(turn, bend, 0.0, A, J, S)
            for turn, bend, A, J, S in rotary_budgets(before, after, limits, kick_room)]


# The B-spline constants of the module docstring: the cardinal cubic B-spline's peak, the
# largest |slope| and |second derivative|; the quadratic one's peak and largest |slope|.
N3_PEAK, N3_SLOPE, N3_CURVE = 2.0 / 3.0, 2.0 / 3.0, 2.0
N2_PEAK, N2_SLOPE = 0.75, 1.0


def kicks(turn: float, bend: float, feed: float, period: float, jump: float = 0.0,
          accel: float = 0.0, jerk: float = 0.0) -> tuple[float, float, float]:
    """What a junction passed at ``feed`` adds to the sampled acceleration, jerk and snap.

    ``turn``, ``bend`` and ``jump`` are the magnitudes of the changes of p1, p2 and p3
    (of the path, or their components on one axis); ``accel`` and ``jerk`` bound the
    profile's tangential acceleration and jerk there (zero at a run boundary). With
    dv = v turn, da = a turn + v^2 bend and dj = j turn + 3 v a bend + v^3 jump (triangle
    bounds of the module docstring's vectors) the kicks are dv / T + da (acceleration:
    the step da itself is within the limits on either side, counted anyway),
    dv / T^2 + da / T (jerk; 3/4 da / T is what shows) and
    2 dv / T^3 + (2/3) da / T^2 + (2/3) dj / T (snap).
    """
    T = period
    step_v = feed * turn
    step_a = accel * turn + bend * feed * feed
    step_j = jerk * turn + 3.0 * feed * accel * bend + jump * feed ** 3
    return (step_v / T + step_a, step_v / (T * T) + step_a / T,
            N3_CURVE * step_v / T ** 3 + N3_SLOPE * step_a / (T * T) + N3_PEAK * step_j / T)


def _highest_feed(quadratic: float, linear: float, room: float, cubic: float = 0.0) -> float:
    """Largest v >= 0 with cubic v^3 + quadratic v^2 + linear v <= room (inf if all are 0),
    all coefficients >= 0."""
    if not math.isfinite(room):
        return math.inf
    if room <= 0.0:
        return 0.0 if (cubic > 0.0 or quadratic > 0.0 or linear > 0.0) else math.inf
    if cubic <= 0.0:
        if quadratic <= 0.0:
            return room / linear if linear > 0.0 else math.inf
        return 2.0 * room / (linear + math.sqrt(linear * linear + 4.0 * quadratic * room))
    # Newton's method from above on the convex, increasing f(v) = c v^3 + q v^2 + l v - room
    # stays above the root; start where the cubic term alone reaches the room.
    v = (room / cubic) ** (1.0 / 3.0)
    for _ in range(60):
        f = ((cubic * v + quadratic) * v + linear) * v - room
        if f <= 0.0:
            return v
        step = f / ((3.0 * cubic * v + 2.0 * quadratic) * v + linear)
        v -= step
        if step <= 1e-15 * v:
            break
    return v * (1.0 - 1e-12)


# Share of the acceleration and jerk limits a junction's kicks may take, per profile
# family. A smooth profile leaves the junction with zero acceleration and jerk that grow
# only at the snap limit, so the kicks may take half. An S-curve's jerk steps to its
# limit at once, so there is no jerk to spare (a kinked junction stops); a trapezoid's
# acceleration does the same. Only the smooth family limits the snap.
SHARES = {"smooth": (SHARE, SHARE), "scurve": (SHARE, 0.0), "trapezoid": (0.0, math.inf)}
# Share of every snap limit a junction's snap kick may take (smooth family): the profiles
# keep it free (``planner.caps.KINK_SNAP_SHARE``, the same number).
KINK_SNAP_SHARE = KINK_SNAP


def _snap_share(family: str, before, after) -> float:
    """The snap kick's share of the snap limits: what both segments keep free (their
    ``snap_reserve``, else ``KINK_SNAP_SHARE``); smooth family only."""
    if family != "smooth":
        return math.inf
    return min(getattr(before, "snap_reserve", KINK_SNAP_SHARE),
               getattr(after, "snap_reserve", KINK_SNAP_SHARE))


def junction_feed(before, after, limits: Limits, period: float,
                  family: str = "smooth", turned=None) -> float:
    """Highest feed (mm/s) at the junction from ``before`` into ``after``; ``inf`` if none.

    The kicks (``kicks``, with the zero acceleration and jerk of a run boundary) stay
    within the family's share (``SHARES``, ``KINK_SNAP_SHARE``) of the path's
    acceleration, jerk and snap limits, and their components on each axis within that
    share of the axis's limits. The caller also bounds the feed by both segments' caps.
    ``turned``: ``turn_and_bend(before, after)`` if the caller already has it.
    """
    T = period
    share_a, share_j = SHARES[family]
    if family == "smooth" and kernel is not None and not limits.has_axis_limits and \
            not (before.__class__ is Line and after.__class__ is Line):  # those: below
        found = _kernel_junction(before, after, limits, period)
        if found is not None:
            return found
    if turned is None:
        turned = turn_and_bend(before, after)
    if _plain_lines(before, after, limits):
        # the loop below with its one budget, the path's (|turn|, 0, 0), the same floats
        turn = _norm(turned[0])
        if turn == 0.0:
            return math.inf
        share_s = KINK_SNAP_SHARE if family == "smooth" else math.inf
        return min(math.inf, _highest_feed(0.0, turn / T, share_a * limits.accel),
                   _highest_feed(0.0, turn / (T * T), share_j * limits.jerk),
                   _highest_feed(0.0, N3_CURVE * turn / T ** 3, share_s * limits.snap, 0.0))
    share_s = _snap_share(family, before, after)
    feed = math.inf
    jump = jump_of_third(before, after)
    budgets = _rotary(before, after, limits, False)
    if jump is not _ZERO or any(turned[0].tolist()) or any(turned[1].tolist()):
        budgets = _budgets(*turned, jump, limits) + budgets
    # else every path and axis budget is (0, 0, 0), which the loop skips
    for turn, bend, third, A, J, S in budgets:
        if turn == 0.0 and bend == 0.0 and third == 0.0:
            continue
        feed = min(feed, _highest_feed(bend, turn / T, share_a * A),
                   _highest_feed(bend / T, turn / (T * T), share_j * J),
                   _highest_feed(N3_SLOPE * bend / (T * T), N3_CURVE * turn / T ** 3,
                                 share_s * S, N3_PEAK * third / T))
    return feed


# planner.lookahead, which imports this module: bound at the first call that needs it (an
# import statement inside a function called per junction cost a microsecond a call).
_lookahead = None


def _import_lookahead():
    global _lookahead
    from . import lookahead as _lookahead

    return _lookahead


def _kernel_junction(before, after, limits: Limits, period: float) -> float | None:
    """``junction_feed`` of the smooth family from the compiled kernel (``junction``) where
    it takes both segments (lines, arcs and blends moving X, Y, Z alone, of some length:
    ``lookahead.kept_piece``), the very float; else None."""
    kept_piece = (_lookahead or _import_lookahead()).kept_piece
    a = kept_piece(before, limits)
    if not a:
        return None
    b = kept_piece(after, limits)
    if not b:
        return None
    return kernel.junction(a, b, limits.accel, limits.jerk, limits.snap, period)


def _plain_lines(before, after, limits: Limits) -> bool:
    """Whether ``before`` and ``after`` are lines that move X, Y, Z alone under limits without
    per-axis ones: their junction has one budget, the path's turn (``junction_feed``)."""
    return (before.__class__ is Line and after.__class__ is Line and before.rotary is None
            and after.rotary is None and before.extrude is None and after.extrude is None
            and not limits.has_axis_limits)


def run_kicks_fit(before, after, feed: float, limits: Limits, period: float,
                  share: float, turned=None, accel: float = 0.0, jerk: float = 0.0,
                  family: str = "smooth") -> bool:
    """Whether ``before`` and ``after`` may share one profile at up to ``feed`` with
    tangential acceleration and jerk up to ``accel`` and ``jerk``: the kicks of their
    junction within ``share`` of the path's and every limited axis's acceleration and jerk
    limits and, for the smooth family, the snap kick within ``KINK_SNAP_SHARE`` of the
    snap limits; ``turned`` as in ``junction_feed``."""
    if turned is None:
        turned = turn_and_bend(before, after)
    share_s = _snap_share(family, before, after)
    jump = jump_of_third(before, after)
    for turn, bend, third, A, J, S in _budgets(*turned, jump, limits) + \
            _rotary(before, after, limits, True):
        a, j, s = kicks(turn, bend, feed, period, third, accel, jerk)
        if a > share * A or j > share * J or s > share_s * S:
            return False
    return True
