"""S-curve profiles (order 2): constant jerk per phase, acceleration continuous, jerk steps.

What lives here: the closed-form cases of the S-curve family and their names.
What does not: the shared driver and feed-change math (``transition``), the record (``profile``).

Phases (7): +J, 0, -J (rise v0 -> vp), cruise, -J, 0, +J (fall vp -> v1). A feed change by dv
reaches A when dv >= A^2/J and lasts dv/A + A/J, else 2 sqrt(dv/J).

Cases, rest to rest (v0 = v1 = 0); the jerk limit is always reached:

* ``complete``: feed and acceleration limits reached. T = L/F + F/A + A/J.
* ``accel-reached-feed-not``: vp^2/A + vp A/J = L, a quadratic.
* ``feed-reached-accel-not``: the feed limit is reached before A (F < A^2/J).
* ``jerk-only``: neither; vp = (L sqrt(J) / 2)^(2/3), T = 4 cbrt(L / (2J)).

Non-zero boundary feed: ``<shape>:<levels>`` (see ``transition.boundary_case``), e.g.
``rise-fall:accel/jerk``; both changes reaching A is a quadratic in vp, the other pieces a
bracketed Newton solve. ``empty`` for a zero-length block at constant feed.
"""

from __future__ import annotations

import math

from planner import transition


def _peak_accel_reached(model, length):
    # vp (vp/A + A/J) = L
    return transition.accel_reached_excess(model.A, model.rise_accel, length, 0.0, 0.0)


def _peak_jerk_only(model, length):
    # vp * 2 sqrt(vp/J) = L
    return (0.5 * length * math.sqrt(model.J)) ** (2.0 / 3.0)


def _rest_peak(model, length):
    dv = model.dv_accel
    if length >= dv * model.time(dv):
        return _peak_accel_reached(model, length)
    return _peak_jerk_only(model, length)


def _name(model, feed_reached, v0, v1, dv_rise, dv_fall, t_cruise):
    if v0 == 0.0 and v1 == 0.0:
        if dv_rise == 0.0:
            return "empty"
        accel = dv_rise >= model.dv_accel
        if feed_reached:
            return "complete" if accel else "feed-reached-accel-not"
        return "accel-reached-feed-not" if accel else "jerk-only"
    return transition.boundary_case(model, v0, v1, dv_rise, dv_fall, t_cruise)


def plan(length, v0, v1, vmax, amax, jmax):
    """Time-optimal S-curve over ``length`` mm from feed v0 to v1 (mm/s); see ``planner.plan_profile``."""
    model = transition.feed_change(2, amax, jmax)
    return transition.plan("scurve", model, _rest_peak, _name, length, v0, v1, (vmax, amax, jmax))


def duration(length, v0, v1, vmax, amax, jmax):
    """``plan(...).duration`` without building the profile (``transition.duration``)."""
    return transition.duration(transition.feed_change(2, amax, jmax), _rest_peak, length, v0, v1, (vmax, amax, jmax))
