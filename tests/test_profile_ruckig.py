"""Cross-check of the S-curve family against ruckig, an independent time-optimal jerk-limited solver.

Rest to rest, ruckig's time-optimal profile has exactly our structure (rise, cruise, fall), and the
durations agree to ~1e-13 s. With non-zero boundary feeds (accelerations zero) they agree too,
except that ruckig 0.19 occasionally returns a valid but slower profile (about 2 in 10,000 random
blocks, e.g. braking gently across a block instead of cruising at vmax; or a brief dip below v0
when A/J is ~1e-5 s) and raises on a few blocks with extreme A/J. Where they differ ours is the
faster, and it passes an independent dense check here. Blocks our family cannot do (too short for
a monotone feed change) are not compared: ruckig solves them by overshooting, even backwards.
"""

import math
import os
import random

import numpy as np
import pytest

ruckig = pytest.importorskip("ruckig")

from planner import InfeasibleProfile, plan_profile, reach  # noqa: E402

N_CASES = int(os.environ.get("JOUNCE_RANDOM_CASES", "10000"))


def log_uniform(rng, lo, hi):
    return math.exp(rng.uniform(math.log(lo), math.log(hi)))


def ruckig_solve(otg, L, v0, v1, vmax, A, J):
    """ruckig's duration and how far its trajectory ends from the target position."""
    inp = ruckig.InputParameter(1)
    inp.current_position = [0.0]
    inp.current_velocity = [v0]
    inp.current_acceleration = [0.0]
    inp.target_position = [L]
    inp.target_velocity = [v1]
    inp.target_acceleration = [0.0]
    inp.max_velocity = [vmax]
    inp.max_acceleration = [A]
    inp.max_jerk = [J]
    traj = ruckig.Trajectory(1)
    result = otg.calculate(inp, traj)
    assert result == ruckig.Result.Working
    end = traj.at_time(traj.duration)[0][0]
    return traj.duration, abs(end - L)


def ruckig_duration(otg, L, v0, v1, vmax, A, J):
    duration, miss = ruckig_solve(otg, L, v0, v1, vmax, A, J)
    assert miss <= 1e-12 * L + 1e-15
    return duration


def random_limits(rng):
    return log_uniform(rng, 1e-4, 1e3), log_uniform(rng, 1.0, 1e3), log_uniform(rng, 10.0, 1e5), log_uniform(rng, 100.0, 1e7)


def densely_valid(p, L, v1, vmax, A, J):
    t = np.linspace(0.0, p.duration, 20001)
    s, v, a, j, _ = p.evaluate(t)
    return (
        abs(s[-1] - L) <= 1e-9 * L
        and abs(v[-1] - v1) <= 1e-9 * vmax
        and v.max() <= vmax * (1 + 1e-9)
        and v.min() >= -1e-12 * vmax
        and np.abs(a).max() <= A * (1 + 1e-9)
        and np.abs(j).max() <= J * (1 + 1e-9)
        and abs(np.trapezoid(v, t) - L) <= 1e-5 * L
    )


def test_rest_to_rest_scurve_durations_equal_ruckigs_time_optimal_ones():
    rng = random.Random(7)
    otg = ruckig.Ruckig(1)
    worst = 0.0
    cases = set()
    ruckig_errors = 0  # ruckig 0.19 raises on about 1 in 100,000 of these
    for _ in range(N_CASES):
        L, vmax, A, J = random_limits(rng)
        p = plan_profile("scurve", L, 0.0, 0.0, vmax, A, J)
        cases.add(p.case)
        try:
            theirs = ruckig_duration(otg, L, 0.0, 0.0, vmax, A, J)
        except ruckig.RuckigError:
            ruckig_errors += 1
            continue
        worst = max(worst, abs(p.duration - theirs))
    assert worst <= 1e-9
    assert ruckig_errors <= 1e-4 * N_CASES + 1
    if N_CASES >= 1000:
        assert cases == {"complete", "accel-reached-feed-not", "feed-reached-accel-not", "jerk-only"}


def test_boundary_feed_scurve_durations_equal_ruckigs_or_beat_its_rare_slower_answers():
    rng = random.Random(8)
    otg = ruckig.Ruckig(1)
    equal = slower_ruckig = ruckig_errors = ruckig_imprecise = 0
    worst_equal = 0.0
    for _ in range(N_CASES):
        L, vmax, A, J = random_limits(rng)
        v_low = rng.uniform(0.0, vmax) if rng.random() < 0.8 else 0.0
        top = reach("scurve", L, v_low, vmax, A, J)
        v_high = top * (1 - 1e-3 * rng.random()) if rng.random() < 0.3 else rng.uniform(v_low, top)
        v_high = max(v_high, v_low)
        v0, v1 = (v_low, v_high) if rng.random() < 0.5 else (v_high, v_low)
        p = plan_profile("scurve", L, v0, v1, vmax, A, J)
        try:
            theirs, miss = ruckig_solve(otg, L, v0, v1, vmax, A, J)
        except ruckig.RuckigError:
            ruckig_errors += 1
            continue
        diff = p.duration - theirs
        if miss > 1e-10 * L:
            # ruckig's position precision is absolute (~1e-8): on tiny blocks its trajectory
            # misses the target by up to 1e-5 relative, so its duration is that much off too
            ruckig_imprecise += 1
            assert abs(diff) <= 1e-6
            continue
        assert diff <= 1e-9, (L, v0, v1, vmax, A, J, p.case)  # never slower than ruckig
        if diff >= -1e-9:
            equal += 1
            worst_equal = max(worst_equal, abs(diff))
        else:
            slower_ruckig += 1
            assert densely_valid(p, L, v1, vmax, A, J), (L, v0, v1, vmax, A, J)
    compared = N_CASES - ruckig_errors - ruckig_imprecise
    assert ruckig_errors <= 0.005 * N_CASES
    assert ruckig_imprecise <= 0.01 * N_CASES
    assert slower_ruckig <= 0.002 * compared
    assert equal >= 0.998 * compared
    assert worst_equal <= 1e-9


def test_a_block_too_short_for_a_monotone_feed_change_is_not_in_the_family_though_ruckig_solves_it():
    # 20 -> 0 mm/s needs 20^1.5/sqrt(1000) = 2.83 mm with zero end acceleration (jerk-limited
    # stop); ruckig does it in 1 mm by overshooting the target and coming back.
    otg = ruckig.Ruckig(1)
    with pytest.raises(InfeasibleProfile, match="needs 2.82843 mm"):
        plan_profile("scurve", 1.0, 20.0, 0.0, 100.0, 1e6, 1000.0)
    assert ruckig_duration(otg, 1.0, 20.0, 0.0, 100.0, 1e6, 1000.0) > 0.0
