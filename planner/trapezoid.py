"""Trapezoidal profiles (order 1): the acceleration steps between 0 and +-A, jerk unbounded.

What lives here: the closed-form cases of the trapezoid family and their names.
What does not: the shared driver and feed-change math (``transition``), the record (``profile``).

Phases (3): +A for (vp - v0)/A, cruise, -A for (vp - v1)/A. Every case is closed form:
D(vp) = (2 vp^2 - v0^2 - v1^2)/(2A), so vp = sqrt(A L + (v0^2 + v1^2)/2) when below vmax.

Cases, rest to rest (v0 = v1 = 0):

* ``complete``: the feed limit is reached (accelerate, cruise, decelerate).
* ``accel-only``: the feed limit is not reached (triangle: accelerate, decelerate).

Non-zero boundary feed: the shape, ``rise-only``, ``fall-only``, ``cruise-only``, ``rise-cruise``,
``cruise-fall``, ``rise-fall`` or ``rise-cruise-fall`` (see ``transition.boundary_case``);
``empty`` for a zero-length block at constant feed.
"""

from __future__ import annotations

import math

from planner import transition


def _peak_accel_only(model, length):
    # accel-only, rest to rest: D = vp^2 / A.
    return math.sqrt(model.A * length)


def _name(model, feed_reached, v0, v1, dv_rise, dv_fall, t_cruise):
    if v0 == 0.0 and v1 == 0.0:
        if dv_rise == 0.0:
            return "empty"
        return "complete" if feed_reached else "accel-only"
    return transition.boundary_case(model, v0, v1, dv_rise, dv_fall, t_cruise)


def plan(length, v0, v1, vmax, amax):
    """Time-optimal trapezoid over ``length`` mm from feed v0 to v1 (mm/s); see ``planner.plan_profile``."""
    model = transition.feed_change(1, amax)
    return transition.plan("trapezoid", model, _peak_accel_only, _name, length, v0, v1, (vmax, amax))


def duration(length, v0, v1, vmax, amax):
    """``plan(...).duration`` without building the profile (``transition.duration``)."""
    return transition.duration(transition.feed_change(1, amax), _peak_accel_only, length, v0, v1, (vmax, amax))
