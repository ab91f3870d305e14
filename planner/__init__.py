"""Feed planning: motion profiles along one block (and, from other modules, limits and lookahead).

Profile API (mm, s throughout):

* ``plan_profile(family, length, v0, v1, vmax, amax, jmax=None, smax=None) -> Profile``
* ``profile_duration(...)`` (same arguments) ``-> float``: its duration alone
* ``reach(family, length, v0, vmax, amax, jmax=None, smax=None) -> float``
* ``stopping_distance(family, v, amax, jmax=None, smax=None) -> float``
* ``Profile``, ``InfeasibleProfile``, ``FAMILIES``
"""

from __future__ import annotations

import math
from functools import lru_cache

from planner import scurve, smooth, trapezoid, transition
from planner.profile import InfeasibleProfile, Profile

__all__ = ["FAMILIES", "InfeasibleProfile", "Profile", "plan_profile", "profile_duration", "reach", "stopping_distance"]

FAMILIES = ("smooth", "scurve", "trapezoid")
_ORDER = {"trapezoid": 1, "scurve": 2, "smooth": 3}


def plan_profile(family, length, v0, v1, vmax, amax, jmax=None, smax=None):
    """Time-optimal profile of ``family`` covering exactly ``length`` from feed v0 to v1.

    Parameters
    ----------
    family : {"smooth", "scurve", "trapezoid"}
    length : float, mm
    v0, v1 : float, mm/s
        Feed at the start and end; acceleration and jerk are zero at both ends.
    vmax, amax, jmax, smax : float
        Feed (mm/s), acceleration (mm/s^2), jerk (mm/s^3) and snap (mm/s^4) limits; ``jmax`` is
        needed by "scurve" and "smooth", ``smax`` by "smooth"; limits the family does not use are
        ignored.

    Returns
    -------
    Profile
        Never exceeds a limit; a zero-length block at constant feed gives a zero-duration profile.

    Raises
    ------
    InfeasibleProfile
        When the block is too short for the feed change, or v0 or v1 exceeds vmax (beyond 1e-12
        relative).
    ValueError
        For an unknown family, a missing limit, negative or non-finite values.
    """
    module, extra = _family(family, jmax, smax)
    return module.plan(length, v0, v1, vmax, amax, *extra)


def profile_duration(family, length, v0, v1, vmax, amax, jmax=None, smax=None):
    """``plan_profile(...).duration``, the very same float, without building the profile
    (nor running its checker): for decisions that compare the times of candidate plans."""
    module, extra = _family(family, jmax, smax)
    return module.duration(length, v0, v1, vmax, amax, *extra)


def _kept(solve, size: int):
    """``solve`` (``plan_profile`` or ``profile_duration``) called as ``kept(family, length,
    v0, v1, caps)`` with the caps' feed, acceleration, jerk and snap, and kept by those
    arguments for repeats, at most ``size`` at a time (then all forgotten at once; the
    dict is ``kept.memo``). A solve is a pure function of the floats, so a repeat is the
    very same result. A signed zero is solved, not looked up: ``-0.0 == 0.0`` as a key,
    but not in the result."""
    memo: dict = {}
    copysign = math.copysign

    def kept(family, length, v0, v1, c):
        if copysign(1.0, length) < 0.0 or copysign(1.0, v0) < 0.0 or copysign(1.0, v1) < 0.0:
            return solve(family, length, v0, v1, c.feed, c.accel, c.jerk, c.snap)
        key = (family, length, v0, v1, c.feed, c.accel, c.jerk, c.snap)
        found = memo.get(key)
        if found is None:
            found = solve(family, length, v0, v1, c.feed, c.accel, c.jerk, c.snap)
            if len(memo) >= size:
                memo.clear()
            memo[key] = found
        return found

    kept.memo = memo
    return kept


def _family(family, jmax, smax):
    """The family's module and the limits above acceleration it takes."""
    if family == "smooth":
        if jmax is None or smax is None:
            raise ValueError("the smooth family needs jmax and smax")
        return smooth, (jmax, smax)
    if family == "scurve":
        if jmax is None:
            raise ValueError("the scurve family needs jmax")
        return scurve, (jmax,)
    if family == "trapezoid":
        return trapezoid, ()
    raise ValueError(f"unknown profile family {family!r}; expected one of {', '.join(FAMILIES)}")


@lru_cache(maxsize=64)
def _model(family, amax, jmax, smax):
    """The validated feed-change model (cached: an error is raised again, never stored)."""
    order = _ORDER.get(family)
    if order is None:
        raise ValueError(f"unknown profile family {family!r}; expected one of {', '.join(FAMILIES)}")
    limits = (amax, jmax, smax)[:order]
    for name, value in zip(("acceleration", "jerk", "snap"), limits):
        if value is None:
            raise ValueError(f"the {family} family needs a {name} limit")
        if not (0.0 < value < float("inf")):
            raise ValueError(f"{name} limit must be finite and > 0, got {value!r}")
    return transition.feed_change(order, *limits)


def reach(family, length, v0, vmax, amax, jmax=None, smax=None):
    """Highest end feed v1 <= vmax reachable from ``v0`` within ``length`` (mm), mm/s.

    By symmetry (a fall is a rise played backwards) it is also the highest start feed from which
    the block can brake to ``v0``. Closed form where one exists (trapezoid; S-curve; smooth when
    the change reaches the acceleration limit), else a bracketed Newton solve to ~1e-15.
    ``plan_profile(family, length, v0, reach(...), ...)`` succeeds.
    """
    model = _model(family, amax, jmax, smax)
    v0, _ = transition.check_inputs(length, v0, v0, vmax, (vmax,))
    return transition.reach(model, length, v0, vmax)


def stopping_distance(family, v, amax, jmax=None, smax=None):
    """Distance (mm) of the fastest feed change of ``family`` from ``v`` (mm/s) to rest."""
    if not (0.0 <= v < float("inf")):
        raise ValueError(f"feed must be finite and >= 0, got {v!r}")
    return transition.stopping_distance(_model(family, amax, jmax, smax), v)
