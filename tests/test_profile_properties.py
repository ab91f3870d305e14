"""Hypothesis properties of the profile families: symmetry, monotonicity, family ordering."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner import InfeasibleProfile, plan_profile, reach

FAMILIES = ("trapezoid", "scurve", "smooth")


def log_floats(lo, hi):
    return st.floats(math.log(lo), math.log(hi)).map(math.exp)


limits = st.tuples(log_floats(1.0, 1e3), log_floats(10.0, 1e5), log_floats(100.0, 1e7), log_floats(1e3, 1e10))


@st.composite
def blocks(draw, family=None):
    """A feasible block (family, L, v0, v1, vmax, A, J, S)."""
    family = family or draw(st.sampled_from(FAMILIES))
    L = draw(log_floats(1e-4, 1e3))
    vmax, A, J, S = draw(limits)
    v_low = draw(st.one_of(st.just(0.0), st.floats(0.0, 1.0).map(lambda u: u * vmax)))
    top = reach(family, L, v_low, vmax, A, J, S)
    v_high = v_low + draw(st.floats(0.0, 1.0)) * (top - v_low)
    v0, v1 = (v_low, v_high) if draw(st.booleans()) else (v_high, v_low)
    return family, L, v0, v1, vmax, A, J, S


common = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@common
@given(blocks())
def test_swapping_the_boundary_feeds_plays_the_profile_backwards(block):
    family, L, v0, v1, *lim = block
    fwd = plan_profile(family, L, v0, v1, *lim)
    bwd = plan_profile(family, L, v1, v0, *lim)
    assert bwd.duration == pytest.approx(fwd.duration, rel=1e-9, abs=1e-15)
    t = np.linspace(0.0, fwd.duration, 101)
    _, vf, af, _, _ = fwd.evaluate(t)
    _, vb, ab, _, _ = bwd.evaluate(bwd.duration - t)
    assert np.allclose(vf, vb, rtol=0, atol=1e-7 * lim[0])
    if fwd.order > 1:  # acceleration is continuous, so it can be compared pointwise
        assert np.allclose(af, -ab, rtol=0, atol=1e-6 * lim[1])


@common
@given(blocks(), st.integers(0, 3), st.floats(1.0, 10.0))
def test_raising_any_limit_never_makes_the_profile_slower(block, which, factor):
    family, L, v0, v1, *lim = block
    base = plan_profile(family, L, v0, v1, *lim)
    raised = list(lim)
    raised[which] *= factor
    assert plan_profile(family, L, v0, v1, *raised).duration <= base.duration * (1 + 1e-12) + 1e-15


@common
@given(blocks(), st.floats(1.0, 10.0))
def test_a_longer_block_takes_longer(block, factor):
    family, L, v0, v1, *lim = block
    short = plan_profile(family, L, v0, v1, *lim)
    long = plan_profile(family, L * factor, v0, v1, *lim)
    assert long.duration >= short.duration * (1 - 1e-12)
    assert long.peak_feed >= short.peak_feed * (1 - 1e-12)


@common
@given(blocks(family="smooth"))
def test_each_extra_limit_costs_time_smooth_is_slowest_trapezoid_fastest(block):
    _, L, v0, v1, *lim = block
    times = []
    for family in ("trapezoid", "scurve", "smooth"):
        try:
            times.append(plan_profile(family, L, v0, v1, *lim).duration)
        except InfeasibleProfile:  # pragma: no cover - smooth-feasible is feasible for the others
            pytest.fail(f"{family} infeasible where smooth is feasible")
    assert times[0] <= times[1] * (1 + 1e-12) + 1e-15
    assert times[1] <= times[2] * (1 + 1e-12) + 1e-15


@common
@given(blocks())
def test_position_never_goes_backwards_and_feed_stays_within_its_limit(block):
    family, L, v0, v1, vmax, *rest = block
    p = plan_profile(family, L, v0, v1, vmax, *rest)
    s, v, _, _, _ = p.evaluate(np.linspace(0.0, p.duration, 513))
    assert np.diff(s).min() >= -1e-12 * L
    assert v.min() >= -1e-9 * vmax and v.max() <= vmax * (1 + 1e-9)
    assert p.peak_feed == pytest.approx(p.v.max(), rel=1e-9)


@common
@given(log_floats(1e-4, 1e3), limits, log_floats(1e2, 1e9))
def test_a_large_snap_limit_costs_the_scurve_at_most_a_few_snap_ramps(L, lim, ratio):
    # Each feed change gets slower by at most 2 J/S (the two extra jerk ramps of each rise of
    # the acceleration), and rest to rest the peak feed only drops, so 0 <= T3 - T2 <= 4 J/S.
    vmax, A, J, _ = lim
    S = J * ratio
    sc = plan_profile("scurve", L, 0.0, 0.0, vmax, A, J)
    sm = plan_profile("smooth", L, 0.0, 0.0, vmax, A, J, S)
    assert -1e-12 * sc.duration <= sm.duration - sc.duration <= 4 * J / S + 1e-12 * sc.duration
