"""How fast the tool may pass from one segment into the next.

What lives here: ``junction_feed``, the highest feed at the point where two segments
meet, from the change of direction and of curvature there. What does not: how the
feed gets there (``lookahead``) or blending corners away.

The tool follows the programmed path exactly, so at a junction its velocity vector turns
(or its normal acceleration changes) within one interpolation period:

* a change of direction by the angle d turns the velocity by |v| * |t2 - t1|,
  |t2 - t1| = 2 sin(d / 2). Seen in the sampled positions this is a jerk of up to
  |dv| / T^2 for one period T, and an acceleration of |dv| / T.
* a jump of the curvature vector (a line into a tangent arc, an arc into one of another
  radius) changes the normal acceleration by |k2 N2 - k1 N1| v^2 within one period, a
  jerk of that over T.

The junction feed keeps both together within ``SHARE`` of the path's acceleration and
jerk limits, and their components on each axis within ``SHARE`` of that axis's limits;
the jerk step also within S T, what a snap-limited profile changes its jerk by in one
period, so that the sampled jerk shows no jump beyond the profile's own. Where a limited
rotary axis's rate steps, the junction stops (``planner.rotary``).

Collinear lines and truly tangent junctions get no limit beyond the two segments' own
caps. A corner of more than a few degrees comes out as a practical stop: 0.0007 mm/s at
90 degrees with S = 1e6 mm/s^4 and T = 1 ms. ``TANGENT_TOL`` is the angle below which a
junction counts as tangent.
"""

from __future__ import annotations

import math

import numpy as np

from gcode.segments import Arc, Line

from .limits import Limits
from .rotary import rotary_budgets

SHARE = 0.5
# Junctions whose directions differ by less than this (radians) are tangent.
TANGENT_TOL = 1e-9
_TANGENT_CHORD = 2.0 * math.sin(0.5 * TANGENT_TOL)  # |t2 - t1| at TANGENT_TOL


def end_tangent(seg: Line | Arc, at_end: bool) -> np.ndarray:
    """Unit tangent at the start or end of ``seg``; curves other than lines and arcs say
    it themselves (``end_tangent(at_end)``)."""
    if isinstance(seg, Line):
        if seg.pure_rotary:  # X, Y, Z stand still; planner.rotary has its direction
            return np.zeros(3)
        return (seg.end - seg.start) / seg.length
    if not isinstance(seg, Arc) and hasattr(seg, "end_tangent"):
        return seg.end_tangent(at_end)
    return seg.tangent(np.array([seg.length if at_end else 0.0]))[0]


def curvature_vector(seg: Line | Arc, at_end: bool) -> np.ndarray:
    """k * N at the start or end of ``seg`` (1/mm): zero on lines, towards the axis on arcs;
    other curves say it themselves (``curvature_vector(at_end)``)."""
    if isinstance(seg, Line):
        return np.zeros(3)
    if not isinstance(seg, Arc):
        if hasattr(seg, "curvature_vector"):
            return seg.curvature_vector(at_end)
        # dT/ds = k N, from the tangent a small step inside the end.
        L = seg.length
        h = 1e-6 * L
        s = np.array([L - h, L] if at_end else [0.0, h])
        t1, t2 = seg.tangent(s)
        return (t2 - t1) / h
    point = seg.end if at_end else seg.start
    p, q, _ = seg.axes
    inward = np.zeros(3)
    inward[p] = seg.center[p] - point[p]
    inward[q] = seg.center[q] - point[q]
    norm = math.hypot(inward[p], inward[q])
    return inward * (seg.max_curvature / norm) if norm > 0 else inward


def turn_and_bend(before, after) -> tuple[np.ndarray, np.ndarray]:
    """t2 - t1 (direction change) and k2 N2 - k1 N1 (curvature-vector change, 1/mm) where
    ``before`` meets ``after``, both shape (3,); a tangent junction has a zero turn."""
    turn = end_tangent(after, False) - end_tangent(before, True)
    if _norm(turn) <= _TANGENT_CHORD:
        turn = np.zeros(3)
    if isinstance(before, Line) and isinstance(after, Line):
        return turn, np.zeros(3)  # zeros(3) - zeros(3), the curvature vectors of lines
    bend = curvature_vector(after, False) - curvature_vector(before, True)
    return turn, bend


def _norm(v: np.ndarray) -> float:
    """``float(np.linalg.norm(v))`` of a vector, bit for bit (the same dot and square root)
    without ``norm``'s dispatch."""
    return math.sqrt(float(v.dot(v)))


def _budgets(turn: np.ndarray, bend: np.ndarray, limits: Limits):
    """(|turn|, |bend|, A, J, S) for the path and for every axis that has limits."""
    out = [(_norm(turn), _norm(bend), limits.accel, limits.jerk, limits.snap)]
    if not limits.has_axis_limits:
        return out
    for t_i, b_i, axis in zip(np.abs(turn), np.abs(bend), limits.axes):
        if axis.limited and (t_i > 0.0 or b_i > 0.0):
            out.append((float(t_i), float(b_i), axis.acceleration, axis.jerk, axis.snap))
    return out


def kicks(turn: float, bend: float, feed: float, period: float) -> tuple[float, float]:
    """What a junction passed at ``feed`` adds to the sampled acceleration and jerk.

    ``turn`` and ``bend`` are the magnitudes of the direction and curvature-vector
    changes (of the path, or their components on one axis). The velocity steps by
    feed * turn and the acceleration by bend * feed^2 within one period T, which finite
    differences of the positions show as up to feed * turn / T + bend * feed^2
    (acceleration) and feed * turn / T^2 + bend * feed^2 / T (jerk).
    """
    step_v, step_a = feed * turn, bend * feed * feed
    return step_v / period + step_a, step_v / (period * period) + step_a / period


def _highest_feed(quadratic: float, linear: float, room: float) -> float:
    """Largest v >= 0 with quadratic v^2 + linear v <= room (inf if both are 0)."""
    if not math.isfinite(room):
        return math.inf
    if room <= 0.0:
        return 0.0 if (quadratic > 0.0 or linear > 0.0) else math.inf
    if quadratic <= 0.0:
        return room / linear if linear > 0.0 else math.inf
    return 2.0 * room / (linear + math.sqrt(linear * linear + 4.0 * quadratic * room))


# Share of the acceleration and jerk limits a junction's kicks may take, per profile
# family. A smooth profile leaves the junction with zero acceleration and jerk that grow
# only at the snap limit, so the kicks may take half. An S-curve's jerk steps to its
# limit at once, so there is no jerk to spare (a kinked junction stops); a trapezoid's
# acceleration does the same.
SHARES = {"smooth": (SHARE, SHARE), "scurve": (SHARE, 0.0), "trapezoid": (0.0, math.inf)}


def junction_feed(before, after, limits: Limits, period: float,
                  family: str = "smooth", turned=None) -> float:
    """Highest feed (mm/s) at the junction from ``before`` into ``after``; ``inf`` if none.

    The kicks (``kicks``) stay within the family's share (``SHARES``) of the path's
    acceleration and jerk limits, and their components on each axis within that share of
    the axis's limits. The caller also bounds the feed by both segments' caps.
    ``turned``: ``turn_and_bend(before, after)`` if the caller already has it.
    """
    T = period
    share_a, share_j = SHARES[family]
    feed = math.inf
    if turned is None:
        turned = turn_and_bend(before, after)
    for turn, bend, A, J, S in _budgets(*turned, limits) + \
            rotary_budgets(before, after, limits, kick_room=False):
        if turn == 0.0 and bend == 0.0:
            continue
        feed = min(feed, _highest_feed(bend, turn / T, share_a * A),
                   _highest_feed(bend / T, turn / (T * T), _jerk_room(share_j, J, S, T)))
    return feed


def _jerk_room(share: float, J: float, S: float, period: float) -> float:
    """The step a junction may put into the sampled jerk: ``share`` of J, and no more
    than a snap-limited profile changes its jerk by in one period (S T), so that the
    jerk shows no jump beyond the profile's own (an infinite share: not limited)."""
    if not math.isfinite(share):
        return share
    return min(share * J, S * period)


def run_kicks_fit(before, after, feed: float, limits: Limits, period: float,
                  share: float, turned=None) -> bool:
    """Whether ``before`` and ``after`` may share one profile at up to ``feed``: the kicks
    of their junction within ``share`` of the path's and every limited axis's limits (the
    jerk step also within S T, ``_jerk_room``); ``turned`` as in ``junction_feed``."""
    if turned is None:
        turned = turn_and_bend(before, after)
    for turn, bend, A, J, S in _budgets(*turned, limits) + \
            rotary_budgets(before, after, limits):
        a, j = kicks(turn, bend, feed, period)
        if a > share * A or j > _jerk_room(share, J, S, period):
            return False
    return True
