"""Curvature caps: the resultant acceleration and jerk of arcs and helices stay in limits."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from gcode.segments import Arc
from planner.caps import path_caps
from planner.limits import Limits

CASES = int(os.environ.get("JOUNCE_RANDOM_CASES", "10000")) // 10


def _helix(radius: float, rise_per_turn: float, turns: float = 1.0) -> Arc:
    sweep = 2 * math.pi * turns
    start = np.array([radius, 0.0, 0.0])
    end = np.array([radius * math.cos(sweep), radius * math.sin(sweep), rise_per_turn * turns])
    return Arc(start, end, np.zeros(3), 17, sweep, None, 1)


def _resultant(arc: Arc, v: float, a: float, j: float):
    """Acceleration and jerk magnitudes of the tool on a helix about the Z axis.

    Chain rule on the explicit parametrisation x = r cos(ws), y = r sin(ws),
    z = z0 + h s / L (w = sweep / L), with ds/dt = v, d2s/dt2 = a, d3s/dt3 = j:
    acceleration = P2 v^2 + P1 a and jerk = P3 v^3 + 3 P2 v a + P1 j, where Pn is the
    n-th derivative of the position with respect to s. No Frenet frame is involved,
    so this checks the derivation in planner.caps independently.
    """
    r, w, rise = arc.radius, arc.sweep / arc.length, arc.rise / arc.length
    theta = 0.3  # any angle: a helix looks the same everywhere
    c, s = math.cos(theta), math.sin(theta)
    d1 = np.array([-r * w * s, r * w * c, rise])
    d2 = np.array([-r * w**2 * c, -r * w**2 * s, 0.0])
    d3 = np.array([r * w**3 * s, -r * w**3 * c, 0.0])
    acc = d2 * v**2 + d1 * a
    jerk = d3 * v**3 + 3 * d2 * v * a + d1 * j
    return float(np.linalg.norm(acc)), float(np.linalg.norm(jerk))


def test_the_chain_rule_check_agrees_with_finite_differences_of_sampled_points():
    arc = _helix(5.0, 2.0)
    v, a, j = 40.0, 300.0, 5000.0
    h = 1e-4
    t = h * np.arange(-2, 3)
    p = arc.point(arc.length / 2 + v * t + a * t**2 / 2 + j * t**3 / 6)
    acc_fd = np.linalg.norm(p[3] - 2 * p[2] + p[1]) / h**2
    jerk_fd = np.linalg.norm(p[4] - 2 * p[3] + 2 * p[1] - p[0]) / (2 * h**3)
    acc, jerk = _resultant(arc, v, a, j)
    assert acc_fd == pytest.approx(acc, rel=1e-4)
    assert jerk_fd == pytest.approx(jerk, rel=1e-3)


def test_straight_segments_keep_the_machine_limits():
    limits = Limits(feed=100, accel=1000, jerk=30000, snap=1e6)
    caps = path_caps(80.0, 0.0, 0.0, limits)
    assert (caps.feed, caps.accel, caps.jerk, caps.snap) == (80.0, 1000, 30000, 1e6)


def test_a_gentle_arc_keeps_the_programmed_feed_and_most_of_the_acceleration():
    limits = Limits(feed=100, accel=1000, jerk=30000, snap=1e6)
    # r = 1000 mm at 50 mm/s: centripetal 2.5 mm/s^2, so At = sqrt(1000^2 - 2.5^2).
    caps = path_caps(50.0, 1e-3, 0.0, limits)
    assert caps.feed == 50.0
    assert caps.accel == pytest.approx(math.sqrt(1000**2 - 2.5**2), rel=1e-12)
    assert caps.jerk > 0.99 * 30000


def test_a_tight_arc_caps_the_feed_where_half_the_limits_remain_tangential():
    limits = Limits(feed=200, accel=1000, jerk=30000, snap=1e30)  # no snap room to speak of
    caps = path_caps(200.0, 1.0, 0.0, limits)  # r = 1 mm
    assert caps.feed < 200.0
    assert min(caps.accel / 1000, caps.jerk / 30000) == pytest.approx(0.5, rel=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_random_helices_hold_resultant_limits_at_every_corner_of_the_tangential_box(seed):
    rng = np.random.default_rng(seed)
    for _ in range(CASES // 4):
        radius = 10 ** rng.uniform(-1.5, 2.5)
        rise = rng.choice([0.0, 10 ** rng.uniform(-2, 1.5)])
        arc = _helix(radius, rise)
        A = 10 ** rng.uniform(2, 4)
        J = 10 ** rng.uniform(3.5, 6)
        limits = Limits(feed=500, accel=A, jerk=J, snap=1e30)  # the snap room: below
        feed = 10 ** rng.uniform(0, 2.5)
        caps = path_caps(feed, arc.max_curvature, arc.torsion, limits)
        assert 0 < caps.feed <= feed
        assert caps.accel >= 0.5 * A * (1 - 1e-9) and caps.jerk >= 0.5 * J * (1 - 1e-9)
        for v in (caps.feed, 0.5 * caps.feed):
            for a in (caps.accel, -caps.accel):
                for j in (caps.jerk, -caps.jerk):
                    acc, jerk = _resultant(arc, v, a, j)
                    assert acc <= A * (1 + 1e-12), (radius, rise, v, a, j)
                    assert jerk <= J * (1 + 1e-12), (radius, rise, v, a, j)


def _helix_snap(arc: Arc, v: float, a: float, j: float, snap: float) -> float:
    """|d^4 p / dt^4| on a helix about Z by the chain rule (Faa di Bruno) on the explicit
    parametrisation: P4 v^4 + 6 P3 v^2 a + P2 (4 v j + 3 a^2) + P1 snap (Pn as in
    ``_resultant``)."""
    r, w, rise = arc.radius, arc.sweep / arc.length, arc.rise / arc.length
    c, s = math.cos(0.3), math.sin(0.3)
    d1 = np.array([-r * w * s, r * w * c, rise])
    d2 = np.array([-r * w**2 * c, -r * w**2 * s, 0.0])
    d3 = np.array([r * w**3 * s, -r * w**3 * c, 0.0])
    d4 = np.array([r * w**4 * c, r * w**4 * s, 0.0])
    return float(np.linalg.norm(d4 * v**4 + 6 * d3 * v**2 * a + d2 * (4 * v * j + 3 * a * a)
                                + d1 * snap))


@pytest.mark.parametrize("seed", range(4))
def test_random_helices_hold_the_snap_limit_at_every_corner_of_the_tangential_box(seed):
    rng = np.random.default_rng(100 + seed)
    for _ in range(CASES // 4):
        radius = 10 ** rng.uniform(-1.5, 2.5)
        rise = rng.choice([0.0, 10 ** rng.uniform(-2, 1.5)])
        arc = _helix(radius, rise)
        A, J = 10 ** rng.uniform(2, 4), 10 ** rng.uniform(3.5, 6)
        S = 10 ** rng.uniform(5, 8)
        limits = Limits(feed=500, accel=A, jerk=J, snap=S)
        caps = path_caps(10 ** rng.uniform(0, 2.5), arc.max_curvature, arc.torsion, limits)
        assert 0 < caps.feed and caps.accel > 0 and caps.jerk > 0
        assert caps.snap == pytest.approx(0.5 * S)
        for v in (caps.feed, 0.5 * caps.feed):
            for a in (caps.accel, -caps.accel):
                for j in (caps.jerk, -caps.jerk):
                    for q in (caps.snap, -caps.snap):
                        acc, jerk = _resultant(arc, v, a, j)
                        assert acc <= A * (1 + 1e-12) and jerk <= J * (1 + 1e-12)
                        assert _helix_snap(arc, v, a, j, q) <= S * (1 + 1e-12), \
                            (radius, rise, v, a, j, q)
