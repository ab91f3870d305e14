"""Hand-derived reference values: Yu, Ding & Tian (2022), Table 1 and its worked examples.

Units in the paper's example are consistent (F = 3.2, A = 8, J = 40, S = 400, L = 2, 1, 0.3);
Table 1 was computed from phase times rounded to 1 ms, so exact durations differ by a few ms.
"""

import math

import pytest

from planner import plan_profile

F, A, J, S = 3.2, 8.0, 40.0, 400.0

# Exact durations (s) of our closed forms, and the paper's Table 1 (ms):
#   scurve L=2: 1.225 exactly (complete: 2/3.2 + 3.2/8 + 8/40)              paper 1225
#   scurve L=1: 0.934846922834953 (vp = 4(sqrt(0.54) - 0.2) = 2.13939)        paper 934
#   scurve L=0.3: 0.621446501190772 (4 cbrt(0.3/80))                          paper 620
#   smooth L=2: 1.344030650891055 (paper-1, vp = 4(sqrt(1.09) - 0.3))         paper 1344
#   smooth L=1: 1.082591420269364 (paper-2, cubic)                            paper 1084
#   smooth L=0.3: 0.787195868506172 (paper-3, 8 (0.3/3200)^(1/4))             paper 784
TABLE_1 = [
    ("scurve", 2.0, 1.2250000000000000, 1225, "complete"),
    ("scurve", 1.0, 0.9348469228349534, 934, "accel-reached-feed-not"),
    ("scurve", 0.3, 0.6214465011907718, 620, "jerk-only"),
    ("smooth", 2.0, 1.3440306508910551, 1344, "paper-1"),
    ("smooth", 1.0, 1.0825914202693640, 1084, "paper-2"),
    ("smooth", 0.3, 0.7871958685061723, 784, "paper-3"),
]


@pytest.mark.parametrize("family, length, exact, paper_ms, case", TABLE_1)
def test_table_1_durations_match_the_paper_within_its_rounding(family, length, exact, paper_ms, case):
    p = plan_profile(family, length, 0.0, 0.0, F, A, J, S)
    assert p.case == case
    assert p.duration == pytest.approx(exact, rel=1e-13)
    assert abs(p.duration * 1000.0 - paper_ms) < 4.0


def test_table_1_closed_forms_derived_by_hand():
    # scurve L=1: vp^2/A + vp A/J = L -> vp = (A/2)(-A/J + sqrt((A/J)^2 + 4L/A)); T = 2(vp/A + A/J)
    vp = 4.0 * (math.sqrt(0.04 + 0.5) - 0.2)
    assert plan_profile("scurve", 1.0, 0, 0, F, A, J).duration == pytest.approx(2 * (vp / A + 0.2), rel=1e-14)
    # scurve L=0.3: four jerk phases of cbrt(L/(2J)) each
    assert plan_profile("scurve", 0.3, 0, 0, F, A, J).duration == pytest.approx(4 * math.cbrt(0.3 / 80), rel=1e-14)
    # smooth L=2: vp^2/A + vp (A/J + J/S) = L -> vp = 4(sqrt(0.09 + 1) - 0.3); T = 2(vp/A + 0.3)
    vp = 4.0 * (math.sqrt(1.09) - 0.3)
    p = plan_profile("smooth", 2.0, 0, 0, F, A, J, S)
    assert p.peak_feed == pytest.approx(vp, rel=1e-14)
    assert p.duration == pytest.approx(2 * (vp / A + 0.3), rel=1e-14)
    # smooth L=1: x = rise time of the acceleration solves 2 J x^2 (x - J/S) = L; T = 4x
    p = plan_profile("smooth", 1.0, 0, 0, F, A, J, S)
    x = p.duration / 4
    assert 2 * J * x * x * (x - J / S) == pytest.approx(1.0, rel=1e-13)
    # smooth L=0.3: T1 = (L/(8S))^(1/4), eight phases of T1
    assert plan_profile("smooth", 0.3, 0, 0, F, A, J, S).duration == pytest.approx(8 * (0.3 / 3200) ** 0.25, rel=1e-14)


def test_worked_example_phase_times_round_to_the_papers_printed_values():
    # Section 4: smooth L1: T1 = 0.1, T2 = 0.1, constant-acceleration time ("T3", T4 in Fig. 1) 0.072.
    d = plan_profile("smooth", 2.0, 0, 0, F, A, J, S).durations
    assert [round(x, 3) for x in d[:4]] == [0.1, 0.1, 0.1, 0.072]
    # smooth L2: T2 = 0.071 (exact 0.070648); smooth L3: T1 = 0.098 (exact 0.098399)
    assert round(plan_profile("smooth", 1.0, 0, 0, F, A, J, S).durations[1], 3) == 0.071
    assert round(plan_profile("smooth", 0.3, 0, 0, F, A, J, S).durations[0], 3) == 0.098
    # S-curve: L1 cruise 0.025; L2 constant acceleration T2 = 0.067; L3 T1 = 0.155
    assert plan_profile("scurve", 2.0, 0, 0, F, A, J).durations[3] == pytest.approx(0.025, abs=1e-12)
    assert round(plan_profile("scurve", 1.0, 0, 0, F, A, J).durations[1], 3) == 0.067
    assert round(plan_profile("scurve", 0.3, 0, 0, F, A, J).durations[0], 3) == 0.155


def test_papers_printed_cubic_has_a_wrong_constant_and_the_corrected_one_matches():
    # Eq. (8): T2 = (-5 T1 - cbrt(y1) - cbrt(y2)) / 3 with y = -3.5 T1^3 - 27L/(4kT1) +- 1.5 sqrt(...).
    # Depressing z^3 + 2 T1 z^2 + T1^2 z - L/(2kT1) = 0 (z = T1 + T2) gives -T1^3, not -3.5 T1^3.
    T1, k, L = J / S, S, 1.0

    def eq8(constant):
        r = 1.5 * math.sqrt(6 * T1**2 * L / k + 81 * L**2 / (4 * k**2 * T1**2))
        base = -constant * T1**3 - 27 * L / (4 * k * T1)
        return (-5 * T1 - math.cbrt(base + r) - math.cbrt(base - r)) / 3

    ours = plan_profile("smooth", L, 0, 0, F, A, J, S).durations[1]
    assert eq8(3.5) == pytest.approx(0.111697, abs=1e-6)  # as printed: not the paper's own 0.071
    assert eq8(1.0) == pytest.approx(ours, rel=1e-9)


def test_complete_smooth_duration_is_length_over_feed_plus_the_three_limit_ratios():
    # Each feed change 0 <-> F lasts Tc = F/A + A/J + J/S (hold at A for F/A - Tr plus two rises
    # Tr = A/J + J/S) and, being point-symmetric, covers F Tc / 2. Both changes cover F Tc, the
    # cruise (L - F Tc)/F, so T = 2 Tc + L/F - Tc = L/F + F/A + A/J + J/S.
    for L in (10.0, 3.0, 2.25):  # complete from F (F/A + A/J + J/S) = 2.24
        p = plan_profile("smooth", L, 0.0, 0.0, F, A, J, S)
        assert p.case == "complete"
        assert abs(p.duration - (L / F + F / A + A / J + J / S)) < 1e-12


def test_complete_case_starts_exactly_where_the_paper_condition_5_says():
    # Eq. (5) with the paper's "T3" read as the constant-acceleration time T4 = F/A - (2T1 + T2):
    # L_complete = k T1 (T1 + T2) (2T1 + T2 + T4) (4T1 + 2T2 + T4) = F (F/A + A/J + J/S).
    T1 = J / S
    T2 = A / (S * T1) - T1
    T4 = F / A - (2 * T1 + T2)
    L5 = S * T1 * (T1 + T2) * (2 * T1 + T2 + T4) * (4 * T1 + 2 * T2 + T4)
    assert L5 == pytest.approx(F * (F / A + A / J + J / S), rel=1e-14)
    assert plan_profile("smooth", L5 * (1 + 1e-9), 0, 0, F, A, J, S).case == "complete"
    assert plan_profile("smooth", L5 * (1 - 1e-9), 0, 0, F, A, J, S).case == "paper-1"
    # Eq. (6)/(7) lower bounds: paper-1 from 2kT1(T1+T2)(2T1+T2)^2, paper-2 from 8kT1^4.
    L6 = 2 * S * T1 * (T1 + T2) * (2 * T1 + T2) ** 2
    L7 = 8 * S * T1**4
    assert plan_profile("smooth", L6 * (1 + 1e-9), 0, 0, F, A, J, S).case == "paper-1"
    assert plan_profile("smooth", L6 * (1 - 1e-9), 0, 0, F, A, J, S).case == "paper-2"
    assert plan_profile("smooth", L7 * (1 + 1e-9), 0, 0, F, A, J, S).case == "paper-2"
    assert plan_profile("smooth", L7 * (1 - 1e-9), 0, 0, F, A, J, S).case == "paper-3"


@pytest.mark.parametrize(
    "vmax, amax, jmax, smax, length, case",
    [
        # feed limit below A (A/J + J/S) = 2.4: reached before A
        (1.0, 8.0, 40.0, 400.0, 10.0, "feed-reached-accel-not"),
        # feed limit below 2 J^3/S^2 = 0.8: reached before the jerk limit too
        (0.5, 8.0, 40.0, 400.0, 10.0, "feed-reached-accel-jerk-not"),
        # J^2/S = 16 > A = 8: the acceleration limit comes before the jerk limit
        (3.2, 8.0, 80.0, 400.0, 10.0, "feed-accel-reached-jerk-not"),
        (3.2, 8.0, 80.0, 400.0, 2.0, "accel-reached-jerk-not"),
        (3.2, 8.0, 80.0, 400.0, 0.3, "paper-3"),
        (3.2, 8.0, 40.0, 400.0, 100.0, "complete"),
    ],
)
def test_smooth_cases_the_paper_leaves_out_are_named_after_what_they_reach(vmax, amax, jmax, smax, length, case):
    p = plan_profile("smooth", length, 0.0, 0.0, vmax, amax, jmax, smax)
    assert p.case == case
    assert (p.peak_feed == vmax) == (case.startswith("feed") or case == "complete")
    peak_a = max(abs(p.a))
    peak_j = max(abs(p.j))
    assert (abs(peak_a - amax) < 1e-12 * amax) == ("accel-reached" in case or case in ("complete", "paper-1"))
    assert (abs(peak_j - jmax) < 1e-12 * jmax) == (case in ("complete", "paper-1", "paper-2", "feed-reached-accel-not"))


def test_accel_reached_jerk_not_duration_uses_the_snap_only_rise_time():
    # J^2/S > A: each rise of the acceleration takes 2 sqrt(A/S) (jerk peaks at sqrt(A S) < J);
    # vp (vp/A + 2 sqrt(A/S)) = L, T = 2 (vp/A + 2 sqrt(A/S)).
    amax, jmax, L = 8.0, 80.0, 2.0
    tr = 2 * math.sqrt(amax / S)
    vp = 0.5 * amax * (-tr + math.sqrt(tr * tr + 4 * L / amax))
    p = plan_profile("smooth", L, 0.0, 0.0, 3.2, amax, jmax, S)
    assert p.peak_feed == pytest.approx(vp, rel=1e-14)
    assert p.duration == pytest.approx(2 * (vp / amax + tr), rel=1e-14)
    assert max(p.j) == pytest.approx(math.sqrt(amax * S), rel=1e-14)


def test_trapezoid_and_scurve_rest_to_rest_cases_and_durations():
    # trapezoid: complete T = L/F + F/A; triangle T = 2 sqrt(L/A)
    p = plan_profile("trapezoid", 2.0, 0, 0, F, A)
    assert (p.case, p.duration) == ("complete", pytest.approx(2 / F + F / A, rel=1e-14))
    p = plan_profile("trapezoid", 1.0, 0, 0, F, A)
    assert (p.case, p.duration) == ("accel-only", pytest.approx(2 * math.sqrt(1 / A), rel=1e-14))
    # scurve feed reached before A (F < A^2/J = 1.6): T = L/F + 2 sqrt(F/J)
    p = plan_profile("scurve", 5.0, 0, 0, 1.0, A, J)
    assert (p.case, p.duration) == ("feed-reached-accel-not", pytest.approx(5.0 + 2 * math.sqrt(1 / J), rel=1e-14))
    # complete S-curve identity: T = L/F + F/A + A/J
    p = plan_profile("scurve", 7.0, 0, 0, F, A, J)
    assert abs(p.duration - (7 / F + F / A + A / J)) < 1e-12
