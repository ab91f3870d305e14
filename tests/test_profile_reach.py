"""Feasibility: InfeasibleProfile messages, reach() as the exact boundary, stopping_distance, bad input."""

import math
import os
import random

import pytest

from planner import InfeasibleProfile, plan_profile, reach, stopping_distance

N_CASES = int(os.environ.get("JOUNCE_RANDOM_CASES", "10000")) // 5
FAMILIES = ("trapezoid", "scurve", "smooth")


def log_uniform(rng, lo, hi):
    return math.exp(rng.uniform(math.log(lo), math.log(hi)))


def test_too_short_block_names_its_length_both_feeds_and_the_length_needed():
    # trapezoid stop from 50 mm/s at 6250 mm/s^2 needs 50^2 / (2 * 6250) = 0.2 mm
    with pytest.raises(InfeasibleProfile) as err:
        plan_profile("trapezoid", 0.01, 50.0, 0.0, 100.0, 6250.0)
    assert str(err.value) == "block of 0.01 mm too short to change feed from 50 to 0 mm/s (needs 0.2 mm)"
    assert isinstance(err.value, ValueError)


def test_feed_above_the_limit_is_infeasible_and_within_1e_12_is_clamped():
    with pytest.raises(InfeasibleProfile, match="start feed 120 mm/s exceeds the feed limit 100 mm/s"):
        plan_profile("smooth", 10.0, 120.0, 0.0, 100.0, 1e3, 1e5, 1e7)
    with pytest.raises(InfeasibleProfile, match="end feed 100.001 mm/s exceeds the feed limit 100 mm/s"):
        plan_profile("scurve", 10.0, 0.0, 100.001, 100.0, 1e3, 1e5)
    p = plan_profile("smooth", 10.0, 100.0 * (1 + 5e-13), 100.0, 100.0, 1e3, 1e5, 1e7)
    assert p.v[0] == 100.0 and p.case == "cruise-only" and p.duration == pytest.approx(0.1, rel=1e-15)


def test_zero_length_block_at_rest_gives_an_empty_profile_and_at_a_feed_change_is_infeasible():
    for family in FAMILIES:
        p = plan_profile(family, 0.0, 0.0, 0.0, 100.0, 1e3, 1e5, 1e7)
        assert (p.case, p.duration, p.length, p.peak_feed) == ("empty", 0.0, 0.0, 0.0)
        s, v, a, j, snap = p.evaluate([0.0, 1.0])
        assert s.tolist() == v.tolist() == a.tolist() == j.tolist() == snap.tolist() == [0.0, 0.0]
        assert plan_profile(family, 0.0, 5.0, 5.0, 100.0, 1e3, 1e5, 1e7).duration == 0.0
        with pytest.raises(InfeasibleProfile, match="block of 0 mm too short"):
            plan_profile(family, 0.0, 5.0, 6.0, 100.0, 1e3, 1e5, 1e7)


@pytest.mark.parametrize(
    "args, message",
    [
        (("cubic", 1.0, 0.0, 0.0, 1.0, 1.0), "unknown profile family 'cubic'"),
        (("smooth", 1.0, 0.0, 0.0, 1.0, 1.0, 1.0), "needs jmax and smax"),
        (("scurve", 1.0, 0.0, 0.0, 1.0, 1.0), "needs jmax"),
        (("trapezoid", -1.0, 0.0, 0.0, 1.0, 1.0), "length must be finite and >= 0"),
        (("trapezoid", 1.0, -1.0, 0.0, 1.0, 1.0), "start feed must be finite and >= 0"),
        (("trapezoid", 1.0, 0.0, math.nan, 1.0, 1.0), "end feed must be finite and >= 0"),
        (("trapezoid", 1.0, 0.0, 0.0, 0.0, 1.0), "feed limit must be finite and > 0"),
        (("scurve", 1.0, 0.0, 0.0, 1.0, 1.0, math.inf), "jerk limit must be finite and > 0"),
    ],
)
def test_malformed_input_raises_value_error_naming_the_value(args, message):
    with pytest.raises(ValueError, match=message) as err:
        plan_profile(*args)
    assert not isinstance(err.value, InfeasibleProfile)


@pytest.mark.parametrize("family", FAMILIES)
def test_reach_is_the_exact_boundary_of_feasibility_in_both_directions(family):
    rng = random.Random(11 + len(family))
    below_vmax = 0
    for _ in range(N_CASES):
        L = log_uniform(rng, 1e-4, 1e3)
        vmax, A, J, S = log_uniform(rng, 1, 1e3), log_uniform(rng, 10, 1e5), log_uniform(rng, 100, 1e7), log_uniform(rng, 1e3, 1e10)
        v0 = rng.uniform(0.0, vmax) if rng.random() < 0.7 else 0.0
        top = reach(family, L, v0, vmax, A, J, S)
        assert v0 <= top <= vmax
        # accelerating to reach() and braking from it both fit the block exactly
        up = plan_profile(family, L, v0, top, vmax, A, J, S)
        down = plan_profile(family, L, top, v0, vmax, A, J, S)
        assert up.s[-1] == L and up.v[-1] == top and down.v[0] == top
        if top < vmax:
            below_vmax += 1
            if top > v0:  # (else the change is below one ulp of v0: a tiny rise-fall, a cruise)
                assert up.case.startswith("rise-only") and down.case.startswith("fall-only")
            assert up.duration == pytest.approx(down.duration, rel=1e-9)
            more = top * (1 + 1e-9) + 1e-300
            with pytest.raises(InfeasibleProfile):
                plan_profile(family, L, v0, more, vmax, A, J, S)
            with pytest.raises(InfeasibleProfile):
                plan_profile(family, L, more, v0, vmax, A, J, S)
    assert below_vmax >= N_CASES // 4


def test_reach_has_closed_forms_for_trapezoid_and_rest_start_scurve():
    # trapezoid: v1^2 = v0^2 + 2 A L
    assert reach("trapezoid", 2.0, 3.0, 100.0, 4.0) == pytest.approx(math.sqrt(9.0 + 16.0), rel=1e-15)
    # scurve from rest below A: (v1/2) 2 sqrt(v1/J) = L -> v1 = (L sqrt(J))^(2/3)
    assert reach("scurve", 0.01, 0.0, 100.0, 1e4, 1e3) == pytest.approx((0.01 * math.sqrt(1e3)) ** (2 / 3), rel=1e-14)
    # long enough for vmax, and no length
    assert reach("smooth", 1e3, 0.0, 50.0, 1e3, 1e5, 1e7) == 50.0
    assert reach("smooth", 0.0, 7.0, 50.0, 1e3, 1e5, 1e7) == 7.0


@pytest.mark.parametrize("family", FAMILIES)
def test_stopping_distance_is_the_inverse_of_reach_from_rest(family):
    rng = random.Random(3)
    for _ in range(500):
        v = log_uniform(rng, 1e-3, 1e3)
        A, J, S = log_uniform(rng, 10, 1e5), log_uniform(rng, 100, 1e7), log_uniform(rng, 1e3, 1e10)
        d = stopping_distance(family, v, A, J, S)
        assert reach(family, d, 0.0, 2 * v, A, J, S) == pytest.approx(v, rel=1e-12)
        assert plan_profile(family, d, v, 0.0, 2 * v, A, J, S).case.startswith("fall-only")


def test_stopping_distance_closed_forms():
    assert stopping_distance("trapezoid", 10.0, 5.0) == pytest.approx(10.0)  # v^2/(2A)
    # S-curve below A: v^1.5 / sqrt(J); above: v/2 (v/A + A/J)
    assert stopping_distance("scurve", 4.0, 100.0, 1.0) == pytest.approx(8.0)
    assert stopping_distance("scurve", 100.0, 10.0, 100.0) == pytest.approx(50.0 * (10.0 + 0.1))
    # smooth, snap only: v/2 * 4 cbrt(v/(2S))
    assert stopping_distance("smooth", 2.0, 1e9, 1e9, 1.0) == pytest.approx(4.0)


def test_braking_to_an_intermediate_feed_can_need_more_room_than_stopping():
    # With zero acceleration at both ends the set of reachable lower end feeds is not an interval:
    # a jerk-limited 20 -> 10 needs 15 * 2 sqrt(10/J) = 3 mm, 20 -> 0 only 20^1.5/sqrt(J) = 2.83 mm.
    # Lookahead must use reach() (monotone) from the lower feed, not bisect on the end feed.
    plan_profile("scurve", 2.9, 20.0, 0.0, 100.0, 1e6, 1000.0)
    with pytest.raises(InfeasibleProfile, match=r"needs 3 mm"):
        plan_profile("scurve", 2.9, 20.0, 10.0, 100.0, 1e6, 1000.0)
    assert reach("scurve", 2.9, 10.0, 100.0, 1e6, 1000.0) < 20.0 <= reach("scurve", 2.9, 0.0, 100.0, 1e6, 1000.0)
