"""How fast the tool may pass from one segment into the next.

What lives here: ``junction_feed``, the highest feed at the point where two segments
meet, from the change of direction and of curvature there. What does not: how the
feed gets there (``lookahead``) or blending corners away.

The tool follows the programmed path exactly, so at a junction its velocity vector turns
(or its normal acceleration changes) within one interpolation period:

* a change of direction by the angle d turns the velocity by |v| * |t2 - t1|,
  |t2 - t1| = 2 sin(d / 2). Seen in the sampled positions this is a jerk of up to
  |dv| / T^2 on the axes for one period T. The junction feed keeps it within
  ``SHARE`` * J, and the acceleration |dv| / T within ``SHARE`` * A.
* a jump of the curvature vector (a line into a tangent arc, an arc into one of another
  radius) changes the normal acceleration by |k2 N2 - k1 N1| v^2 within one period: the
  junction feed keeps that jump within ``SHARE`` * J * T.

Collinear lines and truly tangent junctions get no limit beyond the two segments' own
caps. A corner of more than a few degrees comes out as a practical stop: 0.01 mm/s at
90 degrees with J = 30000 mm/s^3 and T = 1 ms. ``TANGENT_TOL`` is the angle below which a
junction counts as tangent.
"""

from __future__ import annotations

import math

import numpy as np

from gcode.segments import Arc, Line

SHARE = 0.5
# Junctions whose directions differ by less than this (radians) are tangent.
TANGENT_TOL = 1e-9


def end_tangent(seg: Line | Arc, at_end: bool) -> np.ndarray:
    """Unit tangent at the start or end of ``seg``; curves other than lines and arcs say
    it themselves (``end_tangent(at_end)``)."""
    if isinstance(seg, Line):
        return (seg.end - seg.start) / seg.length
    if not isinstance(seg, Arc):
        return seg.end_tangent(at_end)
    return seg.tangent(np.array([seg.length if at_end else 0.0]))[0]


def curvature_vector(seg: Line | Arc, at_end: bool) -> np.ndarray:
    """k * N at the start or end of ``seg`` (1/mm): zero on lines, towards the axis on arcs;
    other curves say it themselves (``curvature_vector(at_end)``)."""
    if isinstance(seg, Line):
        return np.zeros(3)
    if not isinstance(seg, Arc):
        return seg.curvature_vector(at_end)
    point = seg.end if at_end else seg.start
    p, q, _ = seg.axes
    inward = np.zeros(3)
    inward[p] = seg.center[p] - point[p]
    inward[q] = seg.center[q] - point[q]
    norm = math.hypot(inward[p], inward[q])
    return inward * (seg.max_curvature / norm) if norm > 0 else inward


def junction_feed(before: Line | Arc, after: Line | Arc, accel: float, jerk: float,
                  period: float) -> float:
    """Highest feed (mm/s) at the junction from ``before`` into ``after``; ``inf`` if none.

    The caller also bounds it by both segments' own feed caps.
    """
    limit = math.inf
    turn = float(np.linalg.norm(end_tangent(after, False) - end_tangent(before, True)))
    if turn > 2.0 * math.sin(0.5 * TANGENT_TOL):
        limit = min(SHARE * jerk * period * period, SHARE * accel * period) / turn
    bend = float(np.linalg.norm(curvature_vector(after, False) - curvature_vector(before, True)))
    if bend > 0.0:
        limit = min(limit, math.sqrt(SHARE * jerk * period / bend))
    return limit
