"""Smooth S-curve profiles (order 3): constant snap per phase, jerk continuous.

What lives here: the closed-form cases of the smooth family (Yu, Ding & Tian 2022, extended to
the limit orders and boundary feeds the paper leaves out) and their names.
What does not: the shared driver and feed-change math (``transition``), the record (``profile``).

Phases (15): +S, 0, -S, 0, -S, 0, +S (rise v0 -> vp: the acceleration rises with an S-curve of
its own, holds, falls), cruise, and the mirror image (fall vp -> v1). The jerk is zero at vp,
as in the paper's 15-phase profile.

Cases, rest to rest (v0 = v1 = 0). "Reached" means the profile touches that limit; the
paper assumes J^2/S <= A (jerk limit before acceleration limit) and F >= A (A/J + J/S)
(acceleration limit before feed limit):

===============================  ====  =====  ====  ==========================================
case                             feed  accel  jerk  peak feed vp
===============================  ====  =====  ====  ==========================================
``complete``                     yes   yes    yes   F; T = L/F + F/A + A/J + J/S
``paper-1``                      no    yes    yes   vp^2/A + vp (A/J + J/S) = L (quadratic)
``paper-2``                      no    no     yes   2 J x^2 (x - J/S) = L, x = rise time (cubic)
``paper-3``                      no    no     no    vp = 2 S (L / 8S)^(3/4) (quartic root)
``feed-reached-accel-not``       yes   no     yes   F (cruise)
``feed-reached-accel-jerk-not``  yes   no     no    F (cruise)
``feed-accel-reached-jerk-not``  yes   yes    no    F (cruise); only when J^2/S > A
``accel-reached-jerk-not``       no    yes    no    vp^2/A + vp 2 sqrt(A/S) = L; J^2/S > A
===============================  ====  =====  ====  ==========================================

Non-zero boundary feed: ``<shape>:<levels>`` (see ``transition.boundary_case``), e.g.
``rise-cruise-fall:accel/snap``; both changes reaching A is a quadratic in vp, the other pieces a
bracketed Newton solve. ``empty`` for a zero-length block at constant feed.
"""

from __future__ import annotations

import math

from planner import transition
from planner.kernel import kernel


def _peak_accel_reached(model, length):
    # paper-1 (and accel-reached-jerk-not): vp (vp/A + Tr(A)) = L
    return transition.accel_reached_excess(model.A, model.rise_accel, length, 0.0, 0.0)


def _peak_jerk_reached(model, length):
    # paper-2. With x = Tr(ap) = ap/J + J/S: vp = ap x, T = 2x, so L = vp T = 2 J x^2 (x - c),
    # c = J/S. x = c/3 + y turns x^3 - c x^2 - m = 0 (m = L/(2J)) into y^3 - (c^2/3) y - q = 0,
    # q = 2c^3/27 + m, whose one real root is y = w + c^2/(9w), w = cbrt(q/2 + sqrt(c^3 m/27 + m^2/4))
    # (both terms positive: no cancellation, unlike the paper's printed form).
    c = model.c
    m = 0.5 * length / model.J
    w = math.cbrt(c**3 / 27.0 + 0.5 * m + math.sqrt(c**3 * m / 27.0 + 0.25 * m * m))
    x = c / 3.0 + w + c * c / (9.0 * w)
    x -= (x * x * (x - c) - m) / (x * (3.0 * x - 2.0 * c))  # one Newton polish
    return model.J * (x - c) * x


def _peak_snap_only(model, length):
    # paper-3: each jerk ramp lasts t = sqrt(ap/S), ap = S t^2, the rise of the acceleration 2t;
    # vp = ap 2t = 2 S t^3 and each feed change lasts 4t, so L = vp 4t = 8 S t^4.
    t = math.sqrt(math.sqrt(length / (8.0 * model.S)))
    return 2.0 * model.S * t**3


def _rest_peak(model, length):
    dv = model.dv_accel
    if length >= dv * model.time(dv):
        return _peak_accel_reached(model, length)
    dv = model.dv_jerk
    if length >= dv * model.time(dv):  # dv_jerk is inf when J^2/S >= A: inf >= L is False
        return _peak_jerk_reached(model, length)
    return _peak_snap_only(model, length)


_REST_NAMES = {
    # (feed, accel, jerk) reached
    (True, True, True): "complete",
    (False, True, True): "paper-1",
    (False, False, True): "paper-2",
    (False, False, False): "paper-3",
    (True, False, True): "feed-reached-accel-not",
    (True, False, False): "feed-reached-accel-jerk-not",
    (True, True, False): "feed-accel-reached-jerk-not",
    (False, True, False): "accel-reached-jerk-not",
}


def _name(model, feed_reached, v0, v1, dv_rise, dv_fall, t_cruise):
    if v0 == 0.0 and v1 == 0.0:
        if dv_rise == 0.0:
            return "empty"
        return _REST_NAMES[feed_reached, dv_rise >= model.dv_accel, model.jerk_reached(dv_rise)]
    return transition.boundary_case(model, v0, v1, dv_rise, dv_fall, t_cruise)


def plan(length, v0, v1, vmax, amax, jmax, smax):
    """Time-optimal smooth profile over ``length`` mm from v0 to v1 (mm/s); see ``planner.plan_profile``."""
    model = transition.feed_change(3, amax, jmax, smax)
    return transition.plan(
        "smooth", model, _rest_peak, _name, length, v0, v1, (vmax, amax, jmax, smax)
    )


def duration(length, v0, v1, vmax, amax, jmax, smax):
    """``plan(...).duration`` without building the profile (``transition.duration``); in
    the compiled kernel where it is there, the very float."""
    if kernel is not None:
        found = kernel.duration3(amax, jmax, smax, length, v0, v1, vmax)
        if found is not None:
            return found
    return transition.duration(transition.feed_change(3, amax, jmax, smax), _rest_peak, length, v0, v1, (vmax, amax, jmax, smax))
