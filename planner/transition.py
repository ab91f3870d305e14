"""Feed changes: the time-optimal building block shared by all three profile families.

A *feed change* takes the feed from one value to another by ``dv`` with the acceleration (and,
for orders 2 and 3, the jerk) zero at both ends, as fast as the limits allow. Every profile here
is a rise v0 -> vp, an optional cruise at vp and a fall vp -> v1, with vp >= max(v0, v1).

What lives here: the duration, phases and distance of one feed change for each order, the
bracketed solve for the peak feed vp, ``reach`` / ``stopping_distance``, ``plan`` (the driver the
three families share: input checks, feasibility, cruise, phase assembly) and the names of the
non-zero boundary-feed cases.
What does not: the rest-to-rest closed forms and their case names (the family modules), the
``Profile`` record and its checker (``profile``).

Derivation (checked by integrating the phases in the tests):

* The acceleration of a feed change is a rest-to-rest "motion" of the acceleration itself: it
  rises from 0 to a peak ap, may hold there, and falls back, and its area is dv. Each rise takes
  Tr(ap), the hold takes dv/ap - Tr(ap) >= 0, so the change lasts T = dv/ap + Tr(ap).
* order 1 (trapezoid): the acceleration steps, Tr = 0, ap = A, T = dv/A.
* order 2 (S-curve): the acceleration ramps at jerk J, Tr(ap) = ap/J. ap = A when
  dv >= A^2/J (T = dv/A + A/J), else ap = sqrt(dv J) (T = 2 sqrt(dv/J)).
* order 3 (smooth): the acceleration itself follows an S-curve with jerk limit J and snap limit
  S: Tr(ap) = ap/J + J/S when ap >= J^2/S (the jerk limit is reached), else 2 sqrt(ap/S).
  ap = A when dv >= A Tr(A); otherwise ap solves ap Tr(ap) = dv: the quadratic
  ap^2/J + ap J/S = dv when dv >= 2 J^3/S^2 (T = J/S + sqrt((J/S)^2 + 4 dv/J)), else
  2 ap^(3/2)/sqrt(S) = dv (T = 4 cbrt(dv/(2S))).
* The acceleration is symmetric in time about the middle of the change, so the feed is
  point-symmetric about (T/2, mean feed) and the distance is (v_start + v_end)/2 * T.

The distance D(vp) of rise + fall grows with vp, so the peak feed is vmax when D(vmax) <= L and
otherwise the root of D(vp) = L in [max(v0, v1), vmax]. The solve works in x = vp - max(v0, v1),
not vp: when vp barely exceeds a large boundary feed, x carries full relative precision and the
distance with it.
"""

from __future__ import annotations

import math
from functools import lru_cache

from planner.kernel import kernel as _kernel
from planner.profile import FEASIBILITY_TOL, InfeasibleProfile, build_profile

# Which limit bounds a feed change: the acceleration limit is reached, or only the jerk limit,
# or (order 3) only the snap limit.
ACCEL = "accel"
JERK = "jerk"
SNAP = "snap"

_MAX_ITER = 200
_BOUNDARY_ULPS = 4.0 * 2.0**-52  # boundary feeds this close (relative) to feasible are accepted

# The compiled kernel has order 3's ``reach`` and ``_solve`` (the smooth family's, with
# ``smooth._rest_peak``, the one order-3 rest peak): the very floats of the code here, at
# a fraction of the cost per call (the lookahead asks for a reach or a duration about
# twenty times per block).
if _kernel is not None:
    _kernel.configure(FEASIBILITY_TOL, _BOUNDARY_ULPS, _MAX_ITER)


class _AccelLimited:
    """Order 1: the acceleration steps between 0 and +-A."""

    __slots__ = ("A", "dv_accel", "rise_accel")
    order = 1

    def __init__(self, A, J=None, S=None):
        self.A = A
        self.dv_accel = 0.0
        self.rise_accel = 0.0

    def time(self, dv):
        return dv / self.A

    def time_slope(self, dv):
        return dv / self.A, 1.0 / self.A

    def level(self, dv):
        return ACCEL

    def jerk_reached(self, dv):
        return False

    def phases(self, dv, sign, durations, derivative):
        durations.append(dv / self.A)
        derivative.append(sign * self.A)


class _JerkLimited:
    """Order 2: the acceleration ramps at +-J, holding at A when the change is large enough."""

    __slots__ = ("A", "J", "dv_accel", "rise_accel")
    order = 2

    def __init__(self, A, J, S=None):
        self.A = A
        self.J = J
        self.rise_accel = A / J
        self.dv_accel = A * A / J  # smallest change that reaches A

    def time(self, dv):
        if dv >= self.dv_accel:
            return dv / self.A + self.rise_accel
        return 2.0 * math.sqrt(dv / self.J)

    def time_slope(self, dv):
        if dv >= self.dv_accel:
            return dv / self.A + self.rise_accel, 1.0 / self.A
        T = 2.0 * math.sqrt(dv / self.J)
        return T, (0.5 * T / dv if dv > 0.0 else math.inf)

    def level(self, dv):
        return ACCEL if dv >= self.dv_accel else JERK

    def jerk_reached(self, dv):
        return True

    def phases(self, dv, sign, durations, derivative):
        J = self.J
        if dv >= self.dv_accel:
            tj = self.rise_accel
            ta = max(dv / self.A - tj, 0.0)
        else:
            tj = math.sqrt(dv / J)
            ta = 0.0
        durations += (tj, ta, tj)
        derivative += (sign * J, 0.0, -sign * J)


class _SnapLimited:
    """Order 3: the acceleration follows an S-curve of its own (jerk J, snap S)."""

    __slots__ = ("A", "J", "S", "c", "jerk_accel", "dv_jerk", "dv_accel", "rise_accel")
    order = 3

    def __init__(self, A, J, S):
        self.A = A
        self.J = J
        self.S = S
        c = J / S  # time for the snap limit to build the jerk limit
        self.c = c
        jerk_accel = J * c  # acceleration reached when the jerk just touches J
        self.jerk_accel = jerk_accel
        if jerk_accel < A:
            self.rise_accel = A / J + c
            self.dv_jerk = 2.0 * jerk_accel * c  # smallest change that reaches J
        else:  # J*J/S >= A: the acceleration limit comes first and J is never reached
            self.rise_accel = 2.0 * math.sqrt(A / S)
            self.dv_jerk = math.inf
        self.dv_accel = A * self.rise_accel  # smallest change that reaches A

    def time(self, dv):
        if dv >= self.dv_accel:
            return dv / self.A + self.rise_accel
        if dv >= self.dv_jerk:
            c = self.c
            return c + math.sqrt(c * c + 4.0 * dv / self.J)
        return 4.0 * math.cbrt(dv / (2.0 * self.S))

    def time_slope(self, dv):
        if dv >= self.dv_accel:
            return dv / self.A + self.rise_accel, 1.0 / self.A
        if dv >= self.dv_jerk:
            c = self.c
            r = math.sqrt(c * c + 4.0 * dv / self.J)
            return c + r, 2.0 / (self.J * r)
        T = 4.0 * math.cbrt(dv / (2.0 * self.S))
        return T, (T / (3.0 * dv) if dv > 0.0 else math.inf)

    def level(self, dv):
        if dv >= self.dv_accel:
            return ACCEL
        return JERK if dv >= self.dv_jerk else SNAP

    def jerk_reached(self, dv):
        if dv >= self.dv_accel:
            return self.jerk_accel <= self.A
        return dv >= self.dv_jerk

    def phases(self, dv, sign, durations, derivative):
        c = self.c
        if dv >= self.dv_accel:
            if self.jerk_accel < self.A:
                ts = c
                tj = self.A / self.J - c
            else:
                ts = math.sqrt(self.A / self.S)
                tj = 0.0
            ta = max(dv / self.A - self.rise_accel, 0.0)
        elif dv >= self.dv_jerk:
            ts = c
            tj = max(0.5 * (math.sqrt(c * c + 4.0 * dv / self.J) - 3.0 * c), 0.0)
            ta = 0.0
        else:
            ts = math.cbrt(dv / (2.0 * self.S))
            tj = 0.0
            ta = 0.0
        S = sign * self.S
        durations += (ts, tj, ts, ta, ts, tj, ts)
        derivative += (S, 0.0, -S, 0.0, -S, 0.0, S)


_MODELS = {1: _AccelLimited, 2: _JerkLimited, 3: _SnapLimited}


@lru_cache(maxsize=64)
def feed_change(order, A, J=None, S=None):
    """The feed-change model for ``order`` and limits (cached: blocks usually share limits).

    Parameters
    ----------
    order : int
        1, 2 or 3.
    A, J, S : float
        Acceleration (mm/s^2), jerk (mm/s^3), snap (mm/s^4) limits; J, S unused below their order.
    """
    return _MODELS[order](A, J, S)


def change_distance(model, v_low, dv):
    """Distance (mm) of the fastest change between ``v_low`` and ``v_low + dv`` (either direction)."""
    return (v_low + 0.5 * dv) * model.time(dv)


def stopping_distance(model, v):
    """Distance (mm) of the fastest feed change from ``v`` (mm/s) to rest."""
    return 0.5 * v * model.time(v)


def _solve_increasing(fun, lo, hi, goal):
    """Root of fun(x)[0] = goal in [lo, hi] for increasing fun with fun(lo) <= goal <= fun(hi).

    ``fun`` returns (value, slope). Newton from ``hi`` (where the slope is finite), falling back to
    bisection whenever a step would leave the bracket or fails to halve the step before last; the
    bracket shrinks on every evaluation, so it always converges. It stops on a residual below
    4e-16 relative, on a Newton step below 1e-8 relative (convergence is quadratic, so the error
    left is ~1e-16 times the curvature scale), or on a bracket below 1e-15 relative.
    """
    x = hi
    step_before = step = hi - lo
    tol_f = 4e-16 * goal
    for _ in range(_MAX_ITER):
        f, df = fun(x)
        f -= goal
        if f > 0.0:
            hi = x
        elif f < 0.0:
            lo = x
        if -tol_f <= f <= tol_f:
            return x
        if 0.0 < df < math.inf:
            xn = x - f / df
            newton = lo < xn < hi and abs(xn - x) < 0.5 * abs(step_before)
        else:
            newton = False
        if not newton:
            xn = 0.5 * (lo + hi)
        step_before = step
        step = xn - x
        if newton and abs(step) <= 1e-8 * abs(xn):
            return xn
        if hi - lo <= 1e-15 * hi:
            return xn
        x = xn
    return x


def peak_excess(model, length, v_high, v_low, x_max):
    """Solve D = length for x = vp - v_high in (0, x_max), bracketed.

    The caller has checked D(0) < length < D(x_max). D is smooth between the points where a side
    changes regime; the bracket is narrowed to one such piece first so Newton converges fast, and
    the piece where both changes reach the acceleration limit is solved in closed form.
    """
    gap = v_high - v_low
    dv_accel = model.dv_accel
    rise = model.rise_accel
    time = model.time

    # Mean feeds of the two changes: (vp + v_high)/2 and (vp + v_low)/2.
    def distance(x):
        return (v_high + 0.5 * x) * time(x) + (v_high + 0.5 * (x - gap)) * time(x + gap)

    lo = 0.0
    hi = x_max
    if dv_accel < x_max:
        if distance(dv_accel) <= length:
            # Both changes reach A: D is a quadratic in vp (see accel_reached_excess).
            return accel_reached_excess(model.A, rise, length, v_high, v_low)
        hi = dv_accel
    dv_jerk = getattr(model, "dv_jerk", math.inf)
    for b in sorted((dv_accel - gap, dv_jerk, dv_jerk - gap)):
        if lo < b < hi:
            if distance(b) <= length:
                lo = b
            else:
                hi = b
                break

    time_slope = model.time_slope
    k = model.order

    def distance_slope(w):
        # In w = x^(1/k) the distance is smooth at x = 0, where dD/dx is infinite (the change time
        # grows like cbrt(dv) for order 3, sqrt(dv) for order 2), so Newton converges fast.
        x = w**k
        t1, d1 = time_slope(x)
        t2, d2 = time_slope(x + gap)
        m1 = v_high + 0.5 * x
        m2 = m1 - 0.5 * gap
        return m1 * t1 + m2 * t2, (0.5 * (t1 + t2) + m1 * d1 + m2 * d2) * k * w ** (k - 1)

    root = 1.0 / k
    return _solve_increasing(distance_slope, lo**root, hi**root, length) ** k


def accel_reached_excess(A, rise, length, v_high, v_low):
    """x = vp - v_high when both changes reach A (closed form).

    Each change lasts dv/A + rise, so D = (2 vp^2 - v0^2 - v1^2)/(2A) + rise (2 vp + v0 + v1)/2,
    a quadratic in vp; written in x it reads x^2/A + b x - c = 0 with
    b = (2 v_high)/A + rise and c = length - D(x=0), and the stable root is 2c / (b + sqrt(b^2 + 4c/A)).
    """
    gap = v_high - v_low
    d0 = (v_high - 0.5 * gap) * (gap / A + rise) + v_high * rise  # D at x = 0
    c = length - d0
    if c <= 0.0:
        return 0.0
    b = 2.0 * v_high / A + rise
    return 2.0 * c / (b + math.sqrt(b * b + 4.0 * c / A))


def reach(model, length, v0, vmax):
    """Highest v1 <= vmax reachable from ``v0`` by a rise of ``length`` (mm); see ``planner.reach``."""
    if model.order == 3 and _kernel is not None:
        return _kernel.reach3(model.A, model.J, model.S, length, v0, vmax)
    dv_max = vmax - v0
    if dv_max <= 0.0:
        return vmax
    if change_distance(model, v0, dv_max) <= length:
        return vmax
    if length <= 0.0:
        return v0
    return v0 + reach_excess(model, length, v0, dv_max)


@lru_cache(maxsize=8192)
def reach_excess(model, length, v0, dv_max):
    """dv of the rise from ``v0`` that covers exactly ``length``, with the rise of dv_max too long.

    Closed forms where the change reaches A (quadratic), for order 1 (always) and for order 2
    below A (a cubic); the order-3 pieces below A are solved bracketed.

    Cached: the lookahead asks again for the same rise as later blocks revise a junction (about
    four calls in ten repeat one of the last few thousand), and the answer is a pure function of
    the arguments, so a repeat returns the very same float.
    """
    A = model.A
    dv_accel = model.dv_accel
    if dv_accel < dv_max and change_distance(model, v0, dv_accel) <= length:
        # (v0 + dv/2)(dv/A + rise) = length  ->  dv^2/(2A) + (v0/A + rise/2) dv - (length - v0 rise) = 0
        rise = model.rise_accel
        b = v0 / A + 0.5 * rise
        c = length - v0 * rise
        if c <= 0.0:
            return 0.0
        return 2.0 * c / (b + math.sqrt(b * b + 2.0 * c / A))
    if model.order == 2:
        # (2 v0 + dv) sqrt(dv/J) = length; u = sqrt(dv): u^3 + 2 v0 u - q = 0, q = length sqrt(J).
        # One real root (Cardano); u = q / (w^2 + p/3 + (p/(3w))^2) avoids the cancellation of w - p/(3w).
        p = 2.0 * v0
        q = length * math.sqrt(model.J)
        w = math.cbrt(0.5 * q + math.sqrt(0.25 * q * q + p * p * p / 27.0))
        u = q / (w * w + p / 3.0 + (p / (3.0 * w)) ** 2)
        # One Newton step polishes the rounding of the cube root.
        u -= (u * u * u + p * u - q) / (3.0 * u * u + p)
        return min(u * u, dv_accel)
    time_slope = model.time_slope

    def distance_slope(w):
        # Solved in w = cbrt(dv), where the distance is smooth at dv = 0 (see peak_excess).
        dv = w * w * w
        T, dT = time_slope(dv)
        return (v0 + 0.5 * dv) * T, (0.5 * T + (v0 + 0.5 * dv) * dT) * 3.0 * w * w

    lo = 0.0
    hi = min(dv_max, dv_accel)
    b = model.dv_jerk
    if lo < b < hi:
        if change_distance(model, v0, b) <= length:
            lo = b
        else:
            hi = b
    return _solve_increasing(distance_slope, math.cbrt(lo), math.cbrt(hi), length) ** 3


def _fmt(x):
    return f"{x:.6g}"


def check_inputs(length, v0, v1, vmax, limits):
    """Validate a block; return (v0, v1) with feeds within 1e-12 of vmax clamped to it.

    Raises ``ValueError`` for malformed input and ``InfeasibleProfile`` for a boundary feed
    above the feed limit.
    """
    for name, value in (("length", length), ("start feed", v0), ("end feed", v1)):
        if not (0.0 <= value < math.inf):
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    for name, value in zip(("feed", "acceleration", "jerk", "snap"), limits):
        if not (0.0 < value < math.inf):
            raise ValueError(f"{name} limit must be finite and > 0, got {value!r}")
    vmax = limits[0]
    if v0 > vmax:
        if v0 > vmax * (1.0 + 1e-12):
            raise InfeasibleProfile(f"start feed {_fmt(v0)} mm/s exceeds the feed limit {_fmt(vmax)} mm/s")
        v0 = vmax
    if v1 > vmax:
        if v1 > vmax * (1.0 + 1e-12):
            raise InfeasibleProfile(f"end feed {_fmt(v1)} mm/s exceeds the feed limit {_fmt(vmax)} mm/s")
        v1 = vmax
    return v0, v1


def _solve(model, rest_peak, length, v0, v1, limits):
    """Peak feed, cruise and feed changes of a block (``plan`` without the phases).

    Returns ``(v0, v1, vp, dv_rise, dv_fall, t_cruise, feed_reached)`` with the boundary
    feeds as ``check_inputs`` clamps them. Order 3 in the compiled kernel where it is there
    (None from it: the code here raises).
    """
    if model.order == 3 and _kernel is not None:
        found = _kernel.solve3(model.A, model.J, model.S, length, v0, v1, limits[0])
        if found is not None:
            return found
    v0, v1 = check_inputs(length, v0, v1, limits[0], limits)
    vmax = limits[0]
    if v0 >= v1:
        v_high, v_low = v0, v1
    else:
        v_high, v_low = v1, v0
    gap = v_high - v_low
    x_max = vmax - v_high
    time = model.time
    # Distance when rising to vmax: both changes at full size.
    d_full = (v_high + 0.5 * x_max) * time(x_max) + (v_low + 0.5 * (x_max + gap)) * time(x_max + gap)
    if d_full <= length:
        # feed limit reached: cruise at vmax for the rest
        x = x_max
        t_cruise = (length - d_full) / vmax
        feed_reached = True
    else:
        t_cruise = 0.0
        feed_reached = False
        d_min = (v_low + 0.5 * gap) * time(gap)  # the feed change alone, no rise above v_high
        ulps = _BOUNDARY_ULPS * v_high
        if d_min >= length * (1.0 - FEASIBILITY_TOL) or (
            gap > 0.0
            and (v_low + 0.5 * (gap + ulps)) * time(gap + ulps) >= length * (1.0 - FEASIBILITY_TOL)
        ):
            # On the feasibility boundary (within FEASIBILITY_TOL, or within a few ulps of the
            # boundary feed: reach() returns the boundary rounded to a float, and when the feed
            # change is tiny next to the feed, one ulp of feed is ~1e-9 of its distance) the block
            # is just the feed change; its size is re-solved to cover exactly ``length``, which
            # moves the end feed by those few ulps at most, instead of leaving a sliver of rise or
            # fall or refusing the boundary.
            limit = length * (1.0 + FEASIBILITY_TOL)
            if d_min > limit:
                gap_lo = max(gap - ulps, 0.0)
                if (v_low + 0.5 * gap_lo) * time(gap_lo) > limit:
                    raise InfeasibleProfile(
                        f"block of {_fmt(length)} mm too short to change feed from {_fmt(v0)} to "
                        f"{_fmt(v1)} mm/s (needs {_fmt(d_min)} mm)"
                    )
            gap = reach_excess(model, length, v_low, vmax - v_low) if length > 0.0 else 0.0
            x = 0.0
        elif v_high == 0.0:
            x = rest_peak(model, length)
        else:
            x = peak_excess(model, length, v_high, v_low, x_max)
    if v0 >= v1:
        dv_rise, dv_fall = x, x + gap
    else:
        dv_rise, dv_fall = x + gap, x
    return v0, v1, v_high + x, dv_rise, dv_fall, t_cruise, feed_reached


def _phases(model, dv_rise, dv_fall, t_cruise):
    durations = []
    derivative = []
    model.phases(dv_rise, 1.0, durations, derivative)
    durations.append(t_cruise)
    derivative.append(0.0)
    model.phases(dv_fall, -1.0, durations, derivative)
    return durations, derivative


def plan(family, model, rest_peak, name_case, length, v0, v1, limits):
    """The driver all three families share: peak feed, cruise, phases, check.

    Parameters
    ----------
    family : str
        Name stored in the profile.
    model : feed-change model from ``feed_change``.
    rest_peak : callable(model, length) -> vp
        The family's closed-form peak feed for rest-to-rest blocks that do not reach vmax.
    name_case : callable(model, feed_reached, v0, v1, dv_rise, dv_fall, t_cruise) -> str
    length, v0, v1 : float
        Block length (mm) and boundary feeds (mm/s).
    limits : tuple of float
        (vmax, amax, jmax, smax) as far as the order uses them.
    """
    v0, v1, peak, dv_rise, dv_fall, t_cruise, feed_reached = _solve(
        model, rest_peak, length, v0, v1, limits)
    durations, derivative = _phases(model, dv_rise, dv_fall, t_cruise)
    case = name_case(model, feed_reached, v0, v1, dv_rise, dv_fall, t_cruise)
    return build_profile(
        family, model.order, case, length, v0, v1, peak, durations, derivative, limits
    )


def duration(model, rest_peak, length, v0, v1, limits):
    """``plan(...).duration`` without building (or checking) the profile: the same phase
    durations, summed in the same order as ``profile.build_profile`` integrates them, so
    the very same float. For decisions that only compare times."""
    v0, v1, _, dv_rise, dv_fall, t_cruise, _ = _solve(model, rest_peak, length, v0, v1,
                                                      limits)
    total = 0.0
    for h in _phases(model, dv_rise, dv_fall, t_cruise)[0]:
        total += h
    return total


def boundary_case(model, v0, v1, dv_rise, dv_fall, t_cruise):
    """Descriptive name for a profile with a non-zero boundary feed.

    ``<shape>`` for order 1, else ``<shape>:<rise level>/<fall level>`` (one level when only one
    change is present); shape is rise-only, fall-only, cruise-only, rise-cruise, cruise-fall,
    rise-fall or rise-cruise-fall, each level the lowest-order limit the change reaches: accel,
    jerk or (order 3) snap.
    """
    parts = []
    levels = []
    if dv_rise > 0.0:
        parts.append("rise")
        levels.append(model.level(dv_rise))
    if t_cruise > 0.0:
        parts.append("cruise")
    if dv_fall > 0.0:
        parts.append("fall")
        levels.append(model.level(dv_fall))
    if not parts:
        return "empty"
    shape = "-".join(parts)
    if len(parts) == 1:
        shape += "-only"
    if model.order == 1 or not levels:
        return shape
    return shape + ":" + "/".join(levels)
