"""Profile.evaluate and the Profile record: shapes, clipping, boundary conventions, immutability."""

import dataclasses
import time

import numpy as np
import pytest

from planner import Profile, plan_profile

LIMITS = (100.0, 1e3, 1e5, 1e7)


@pytest.mark.parametrize("family, n", [("trapezoid", 3), ("scurve", 7), ("smooth", 15)])
def test_every_family_uses_one_record_with_a_fixed_phase_count(family, n):
    p = plan_profile(family, 1.0, 10.0, 20.0, *LIMITS)
    assert isinstance(p, Profile)
    assert p.order == {"trapezoid": 1, "scurve": 2, "smooth": 3}[family]
    assert p.durations.shape == p.derivative.shape == (n,)
    assert p.t.shape == p.s.shape == p.v.shape == p.a.shape == p.j.shape == (n + 1,)
    assert p.duration == pytest.approx(p.durations.sum(), rel=1e-15)
    assert (p.s[0], p.v[0], p.s[-1], p.v[-1], p.a[-1], p.j[-1]) == (0.0, 10.0, 1.0, 20.0, 0.0, 0.0)


def test_evaluate_returns_arrays_shaped_like_t_and_clips_t_to_the_profile():
    p = plan_profile("smooth", 1.0, 0.0, 0.0, *LIMITS)
    t = np.linspace(-1.0, p.duration + 1.0, 24).reshape(4, 6)
    out = p.evaluate(t)
    assert all(x.shape == (4, 6) for x in out)
    s, v, a, j, snap = out
    assert s[0, 0] == 0.0 and v[0, 0] == 0.0 and s[-1, -1] == 1.0 and v[-1, -1] == 0.0
    assert [float(x) for x in p.evaluate(-5.0)] == [0.0, 0.0, 0.0, 0.0, p.derivative[0]]
    assert np.shape(p.evaluate(0.3)[0]) == ()


def test_stepping_derivatives_take_the_value_of_the_phase_that_starts_at_a_boundary():
    # trapezoid: acceleration +A from t = 0, -A from the start of the fall, 0 after the end
    p = plan_profile("trapezoid", 1.0, 0.0, 0.0, *LIMITS)
    _, _, a, j, snap = p.evaluate(np.array([0.0, p.t[1], p.t[2], p.duration]))
    assert a.tolist() == [1e3, -1e3, -1e3, 0.0]  # t[1] == t[2]: no cruise, the zero phase is skipped
    assert j.tolist() == snap.tolist() == [0.0] * 4
    # scurve with every phase present: jerk +J, 0 at the hold, -J ... and 0 after the end
    p = plan_profile("scurve", 20.0, 0.0, 0.0, *LIMITS)
    assert p.case == "complete" and p.durations.min() > 0
    assert p.evaluate(p.t)[3].tolist() == [*p.derivative, 0.0]
    # smooth: snap, including across zero-length phases
    p = plan_profile("smooth", 0.01, 0.0, 0.0, 100.0, 1e3, 1e4, 1e7)
    assert p.case == "paper-2" and (p.durations == 0).sum() == 3  # no hold at A, no cruise
    live = np.flatnonzero(p.durations > 0)
    assert p.evaluate(p.t[live])[4].tolist() == p.derivative[live].tolist()
    assert p.evaluate(p.duration)[4] == 0.0


def test_evaluate_matches_closed_form_values_of_a_trapezoid():
    # 0 -> 100 mm/s at 1000 mm/s^2 in 0.1 s covering 5 mm, 0.5 s cruise, brake to 0
    p = plan_profile("trapezoid", 60.0, 0.0, 0.0, *LIMITS)
    assert p.case == "complete" and p.duration == pytest.approx(0.7, rel=1e-15)
    s, v, a, _, _ = p.evaluate(np.array([0.05, 0.1, 0.35, 0.65]))
    assert s == pytest.approx([1.25, 5.0, 30.0, 60.0 - 1.25], rel=1e-14)
    assert v == pytest.approx([50.0, 100.0, 100.0, 50.0], rel=1e-14)
    assert a.tolist() == [1e3, 0.0, 0.0, -1e3]


def test_profile_is_immutable():
    p = plan_profile("scurve", 1.0, 0.0, 0.0, *LIMITS)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.case = "other"
    with pytest.raises(ValueError):
        p.v[0] = 1.0
    with pytest.raises(ValueError):
        p.durations[0] = 1.0


def test_evaluate_samples_a_million_points_without_a_python_loop():
    p = plan_profile("smooth", 50.0, 3.0, 7.0, *LIMITS)
    t = np.linspace(0.0, p.duration, 1_000_000)
    start = time.perf_counter()
    s, v, a, j, snap = p.evaluate(t)
    elapsed = time.perf_counter() - start
    assert elapsed < 2.0  # about 0.1 s on a 2-core machine
    assert s[-1] == 50.0 and v[-1] == 7.0 and np.all(np.diff(s) >= 0)
