"""Seeded random invariants for all three profile families.

Every profile of JOUNCE_RANDOM_CASES (default 10,000) random blocks per family is checked for:
final state, non-negative phases, every limit (from the phase states and by dense evaluation),
continuity at phase boundaries, ``evaluate`` against a scalar loop written independently here,
and ``evaluate`` against numerical integration of itself (Gauss-Legendre per phase, exact for
these polynomials, and a plain trapezoid rule with its error bound).
"""

import collections
import math
import os

import numpy as np
import pytest

from planner import plan_profile, reach

N_CASES = int(os.environ.get("JOUNCE_RANDOM_CASES", "10000"))
REL = 1e-9  # slack on every limit and on the final state, relative to the limit / length
GL_X, GL_W = np.polynomial.legendre.leggauss(3)  # exact up to degree 5; feed is degree <= 3

REST_CASES = {
    "trapezoid": {"complete", "accel-only"},
    "scurve": {"complete", "accel-reached-feed-not", "feed-reached-accel-not", "jerk-only"},
    "smooth": {
        "complete", "paper-1", "paper-2", "paper-3", "feed-reached-accel-not",
        "feed-reached-accel-jerk-not", "feed-accel-reached-jerk-not", "accel-reached-jerk-not",
    },
}


def log_uniform(rng, lo, hi):
    return math.exp(rng.uniform(math.log(lo), math.log(hi)))


def random_block(rng, family):
    """(length, v0, v1, vmax, amax, jmax, smax) of a feasible block for ``family``."""
    L = log_uniform(rng, 1e-4, 1e3)
    vmax = log_uniform(rng, 0.05, 1e3) if rng.random() < 0.2 else log_uniform(rng, 1.0, 1e3)
    A = log_uniform(rng, 10.0, 1e5)
    J = log_uniform(rng, 100.0, 1e7)
    S = log_uniform(rng, 1e3, 1e10)  # J*J/S ranges over both sides of A
    kind = rng.random()
    if kind < 0.25:
        return L, 0.0, 0.0, vmax, A, J, S
    if kind < 0.30:
        v = rng.uniform(0.0, vmax) if rng.random() < 0.7 else vmax
        return L, v, v, vmax, A, J, S
    v_low = 0.0 if kind < 0.55 else rng.uniform(0.0, vmax)
    top = reach(family, L, v_low, vmax, A, J, S)
    u = rng.random()
    if u < 0.15:
        v_high = top  # exactly on the feasibility boundary
    elif u < 0.25:
        v_high = vmax if top == vmax else v_low + (top - v_low) * (1.0 - 1e-7)
    else:
        v_high = v_low + rng.random() * (top - v_low)
    if rng.random() < 0.5:
        return L, v_low, v_high, vmax, A, J, S
    return L, v_high, v_low, vmax, A, J, S


def taylor(order, s, v, a, j, d, h):
    """State after ``h`` of a phase with constant highest derivative ``d`` (explicit powers)."""
    h2 = h * h
    h3 = h2 * h
    if order == 1:
        return s + v * h + d * h2 / 2, v + d * h, d, 0.0, 0.0
    if order == 2:
        return s + v * h + a * h2 / 2 + d * h3 / 6, v + a * h + d * h2 / 2, a + d * h, d, 0.0
    h4 = h3 * h
    return (
        s + v * h + a * h2 / 2 + j * h3 / 6 + d * h4 / 24,
        v + a * h + j * h2 / 2 + d * h3 / 6,
        a + j * h + d * h2 / 2,
        j + d * h,
        d,
    )


def at_rest(order, state, k, n):
    """The middle phase is the cruise, entered at a = j = 0 exactly (the rise ends there by
    construction; a 1e-16 rounding residue would otherwise grow as a h^2/2 over a long cruise)."""
    if order > 1 and k == n // 2:
        return state[0], state[1], 0.0, 0.0
    return state


def scalar_state(order, v0, durations, derivative, t):
    """Walk the phases from (0, v0, 0, 0) to time ``t``: the reference for ``evaluate``."""
    s, v, a, j = 0.0, v0, 0.0, 0.0
    for k, (h, d) in enumerate(zip(durations, derivative)):
        s, v, a, j = at_rest(order, (s, v, a, j), k, len(durations))
        if t < h:
            return taylor(order, s, v, a, j, d, t)
        s, v, a, j, _ = taylor(order, s, v, a, j, d, h)
        t -= h
    return s, v, (a if order > 1 else 0.0), (j if order > 2 else 0.0), 0.0


def check(p, L, v0, v1, vmax, A, J, S):
    """Return a list of violated invariants (empty when the profile is right)."""
    bad = []
    order = p.order
    d = np.asarray(p.durations, dtype=float)
    g = np.asarray(p.derivative, dtype=float)
    T = p.duration
    limits = [vmax, A, J, S][: order + 1]
    scales = [L, vmax, A, J, S]
    arrays = [p.t, p.s, p.v, p.a, p.j, d, g]
    if not all(np.isfinite(x).all() for x in arrays):
        return ["non-finite value"]
    if (d < 0).any():
        bad.append("negative phase")
    if abs(p.t[-1] - d.sum()) > 1e-12 * max(T, 1e-300):
        bad.append("times do not add up")

    # final state
    if abs(p.s[-1] - L) > REL * L:
        bad.append(f"final s {p.s[-1]!r} != {L!r}")
    if abs(p.v[-1] - v1) > REL * vmax:
        bad.append(f"final v {p.v[-1]!r} != {v1!r}")
    if abs(p.v[0] - v0) > 0 or p.s[0] != 0 or p.a[0] != (g[0] if order == 1 else 0.0):
        bad.append("initial state")
    if abs(p.a[-1]) > REL * A or abs(p.j[-1]) > REL * J:
        bad.append("final a or j not zero")

    # limits from the phase states and the phase derivatives
    for name, x, lim in (("v", p.v, vmax), ("a", p.a, A), ("j", p.j, J))[:order]:
        if np.abs(x).max() > lim * (1 + REL):
            bad.append(f"state {name} beyond its limit")
    if p.v.min() < -REL * vmax:
        bad.append("negative feed")
    if np.abs(g).max() > limits[order] * (1 + REL):
        bad.append("phase derivative beyond its limit")

    # dense evaluation: uniform grid plus every boundary
    tt = np.sort(np.concatenate([np.linspace(0.0, T, 201), p.t]))
    dense = p.evaluate(tt)
    for k in range(order + 1):
        if np.abs(dense[k + 1]).max() > limits[k] * (1 + REL):
            bad.append(f"dense derivative {k + 1} beyond its limit")
    if dense[1].min() < -REL * vmax:
        bad.append("dense negative feed")
    if np.diff(dense[0]).min() < -REL * L:
        bad.append("position goes backwards")

    # continuity: the left limit at each boundary (scalar walk to the end of the phase before)
    # equals the state evaluate reports there; feed always, acceleration for order >= 2, jerk
    # for order 3
    state = (0.0, v0, 0.0, 0.0)
    at_bounds = p.evaluate(p.t)
    for k, (h, dk) in enumerate(zip(d, g)):
        state = taylor(order, *at_rest(order, state, k, len(d)), dk, h)[:4]
        for q in range(min(order, 3) + 1):
            if abs(state[q] - at_bounds[q][k + 1]) > REL * scales[q]:
                bad.append(f"discontinuous derivative {q} at boundary {k + 1}")

    # evaluate agrees with the scalar loop (all five outputs at interior times, continuous
    # ones also at 0, T and beyond T)
    rng = np.random.default_rng(len(bad) + int(1e6 * (L % 1)))
    ts = rng.uniform(0.0, T, 8)
    vec = p.evaluate(ts)
    for i, t in enumerate(ts):
        ref = scalar_state(order, v0, d, g, t)
        for q in range(5):
            if abs(vec[q][i] - ref[q]) > 1e-8 * scales[q] + 1e-300:
                bad.append(f"evaluate output {q} at t={t!r} differs from the scalar loop")
    ends = p.evaluate(np.array([0.0, T, T * 2 + 1.0, -1.0]))
    for q, want in enumerate((0.0, v0)):
        if abs(ends[q][0] - want) > REL * scales[q] or abs(ends[q][3] - want) > REL * scales[q]:
            bad.append("evaluate at t <= 0 is not the initial state")
    for q, want in enumerate((L, v1)):
        if abs(ends[q][1] - want) > REL * scales[q] or abs(ends[q][2] - want) > REL * scales[q]:
            bad.append("evaluate at t >= T is not the final state")
    if ends[order + 1][1] != 0.0:
        bad.append("highest derivative after the end is not zero")

    # numerical integration of evaluate: each derivative integrates to the change of the one
    # below, phase by phase (Gauss-Legendre, exact for polynomials of degree <= 5)
    live = d > 0
    if live.any():
        h = d[live][:, None]
        nodes = (p.t[:-1][live][:, None] + 0.5 * (GL_X[None, :] + 1.0) * h).ravel()
        w = (0.5 * GL_W[None, :] * h).ravel()
        y = p.evaluate(nodes)
        bounds = np.concatenate([p.t[:-1][live], [T]])
        yb = p.evaluate(bounds)
        for q in range(order + 1):
            integral = (w * y[q + 1]).reshape(-1, 3).sum(axis=1)
            change = np.diff(yb[q])
            if order == 1 and q == 1:
                continue  # the acceleration steps; its change across a phase is not its integral
            if np.abs(np.cumsum(integral) - np.cumsum(change)).max() > 1e-9 * scales[q] * max(1.0, T):
                bad.append(f"integral of derivative {q + 1} does not match derivative {q}")
        # plain trapezoid rule on a uniform grid, with its error bound
        M = 2001
        tu = np.linspace(0.0, T, M)
        hu = T / (M - 1)
        trap = np.trapezoid(p.evaluate(tu)[1], tu)
        jpk = np.abs(p.j).max() if order > 1 else 0.0
        bound = T * hu * hu * jpk / 12 + (len(d) + 1) * hu * hu * (A if order == 1 else 0.0) / 4 + 1e-11 * L
        if abs(trap - L) > bound:
            bad.append(f"trapezoid integral of the feed {trap!r} is not {L!r} (bound {bound:.3g})")
    return bad


@pytest.mark.parametrize("family", ["trapezoid", "scurve", "smooth"])
def test_random_profiles_end_exactly_respect_every_limit_and_evaluate_consistently(family):
    rng = __import__("random").Random(20240601 + len(family))
    failures = []
    cases = collections.Counter()
    for _ in range(N_CASES):
        block = random_block(rng, family)
        L, v0, v1, vmax, A, J, S = block
        p = plan_profile(family, L, v0, v1, vmax, A, J, S)
        cases[p.case] += 1
        bad = check(p, *block)
        if bad:
            failures.append((block, p.case, bad[:3]))
    assert failures == [], f"{len(failures)} of {N_CASES} failed, first: {failures[:3]}"
    if N_CASES >= 5000:
        # the random blocks reach every rest-to-rest case and many boundary-feed shapes
        assert REST_CASES[family] <= set(cases), set(cases)
        assert sum(1 for c in cases if c.startswith("rise-cruise-fall")) >= (1 if family == "trapezoid" else 4)
        assert {"rise-only", "fall-only"} & {c.split(":")[0] for c in cases}
        assert "cruise-only" in cases


def test_the_random_check_catches_a_wrong_profile():
    # The checker itself: a profile checked against the wrong length or end feed is reported.
    p = plan_profile("smooth", 1.0, 2.0, 3.0, 10.0, 100.0, 1e4, 1e6)
    assert check(p, 1.0, 2.0, 3.0, 10.0, 100.0, 1e4, 1e6) == []
    assert any("final s" in b for b in check(p, 1.001, 2.0, 3.0, 10.0, 100.0, 1e4, 1e6))
    assert any("final v" in b for b in check(p, 1.0, 2.0, 3.001, 10.0, 100.0, 1e4, 1e6))
    assert any("beyond" in b for b in check(p, 1.0, 2.0, 3.0, 10.0, 100.0, 1e4, 0.9e6))
