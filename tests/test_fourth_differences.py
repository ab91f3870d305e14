"""Every sampled output respects its limits in the finite differences of its positions, the
way ``jounce check`` computes them: Delta^4 p / T^4 within the snap limit (per axis and for
the resultant), Delta^3 p / T^3 within the jerk limit and Delta^2 p / T^2 within the
acceleration limit, at unblended corners, tangent junctions with curvature jumps, rotary
corners and NURBS curves (``planner.junction``, ``planner.caps``, ``planner.nurbs``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gcode.segments import Arc, Line
from planner import api
from planner.junction import N2_PEAK, N2_SLOPE, N3_CURVE, N3_PEAK, N3_SLOPE, junction_feed
from planner.limits import AxisLimits, Limits
from planner.trajectory import plan, sample

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
T = 0.001
REL = 1e-6  # what ``jounce check`` allows by default (--rtol)
DEFAULT = Limits()
OTHERS = (
    Limits(feed=250.0, accel=500.0, jerk=20000.0, snap=2.0e5),
    Limits(feed=60.0, accel=3000.0, jerk=1.0e5, snap=5.0e6),
    Limits(accel=1000.0, jerk=30000.0, snap=1.0e6,
           axes=(AxisLimits(200.0, 800.0, 20000.0, 6.0e5),
                 AxisLimits(200.0, 600.0, 25000.0, 4.0e5),
                 AxisLimits(100.0, 500.0, 10000.0, 3.0e5))),
)


def _differences(position: np.ndarray, order: int) -> np.ndarray:
    return np.diff(position, n=order, axis=0) / T ** order


def _assert_within(position: np.ndarray, limits: Limits, what: str) -> None:
    """Second, third and fourth differences within the path limits (resultant) and every
    axis's limits (each axis against the path limit too: the resultant bounds it)."""
    for order, name in ((2, "accel"), (3, "jerk"), (4, "snap")):
        d = _differences(position, order)
        path_limit = getattr(limits, name)
        resultant = np.linalg.norm(d, axis=1).max()
        assert resultant <= path_limit * (1 + REL), \
            f"{what}: resultant {name} {resultant:.6g} > {path_limit:.6g}"
        field = {"accel": "acceleration", "jerk": "jerk", "snap": "snap"}[name]
        for i, axis in enumerate(limits.axes):
            largest = np.abs(d[:, i]).max()
            limit = min(path_limit, getattr(axis, field))
            assert largest <= limit * (1 + REL), \
                f"{what}: axis {'xyz'[i]} {name} {largest:.6g} > {limit:.6g}"


def _positions(segments, limits: Limits, blend: bool = False, family: str = "smooth"):
    planned = plan(segments, limits, family, period=T, blend=blend)
    chunks = list(sample(planned, T, chunk_rows=1 << 16))
    return np.concatenate([c.position for c in chunks]), planned


def _corner(theta: float, feed: float, lengths=(12.0, 12.0), tilt: float = 0.0):
    """Two lines meeting at the angle ``theta`` (rad) between their directions; the first
    along (cos tilt, sin tilt, 0), the second turned by theta about a skew axis."""
    d1 = np.array([math.cos(tilt), math.sin(tilt), 0.0])
    axis = np.array([0.3, -0.2, 1.0]) / math.sqrt(1.13)
    axis -= d1 * (axis @ d1)
    axis /= np.linalg.norm(axis)
    d2 = d1 * math.cos(theta) + np.cross(axis, d1) * math.sin(theta)
    a = np.array([1.0, 2.0, 3.0])
    b = a + lengths[0] * d1
    c = b + lengths[1] * d2
    return [Line(a, b, feed, 1), Line(b, c, feed, 2)]


# -------------------------------------------------------------- the B-spline constants

def test_a_step_of_velocity_acceleration_or_jerk_shows_in_the_differences_as_derived():
    # A step at t0 of the n-th derivative of f, sampled every T: the k-th difference
    # Delta^k f / T^k is the integral of f^(k) against the B-spline M_k (order k, knots
    # 0..kT, integral 1), so a velocity step dv shows as dv M_k''(x), an acceleration
    # step as da M_k'(x), a jerk step as dj M_k(x). Their largest values, searched over
    # the offset x of the step from the grid, are the constants of planner.junction.
    offsets = np.linspace(0.0, 1.0, 2001)[:-1]
    t = np.arange(-8, 9) * T
    fourth = {1: 0.0, 2: 0.0, 3: 0.0}
    third = {1: 0.0, 2: 0.0}
    for x in offsets:
        tau = t - x * T
        ramp = np.maximum(tau, 0.0)  # f = (t - t0)_+: its velocity steps by 1
        for n, f in ((1, ramp), (2, ramp ** 2 / 2), (3, ramp ** 3 / 6)):
            fourth[n] = max(fourth[n], np.abs(np.diff(f, 4)).max() / T ** 4)
            if n < 3:
                third[n] = max(third[n], np.abs(np.diff(f, 3)).max() / T ** 3)
    assert fourth[1] == pytest.approx(N3_CURVE / T ** 3, rel=1e-9)  # 2 dv / T^3
    assert fourth[2] == pytest.approx(N3_SLOPE / T ** 2, rel=1e-6)  # (2/3) da / T^2, at 4/3 T from the step
    assert fourth[3] == pytest.approx(N3_PEAK / T, rel=1e-6)  # (2/3) dj / T
    assert third[1] == pytest.approx(N2_SLOPE / T ** 2, rel=1e-9)  # dv / T^2
    assert third[2] == pytest.approx(N2_PEAK / T, rel=1e-6)  # (3/4) da / T


# -------------------------------------------------------------- corners

TINY = (1e-7, 3e-7, 1e-6, 3e-6, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3)


@pytest.mark.parametrize("theta", TINY + (0.01, 0.1, 0.5, 1.0, math.pi / 2, 2.5, 3.1))
def test_unblended_line_corners_keep_every_difference_within_the_limits(theta):
    segments = _corner(theta, 100.0)
    position, _ = _positions(segments, DEFAULT)
    _assert_within(position, DEFAULT, f"corner {theta:g} rad")


def test_random_line_corners_at_several_limits_keep_every_difference_within_the_limits():
    rng = np.random.default_rng(5)
    for which, limits in enumerate((DEFAULT,) + OTHERS):
        for _ in range(6):
            theta = float(10.0 ** rng.uniform(-7, -3)) if rng.random() < 0.5 \
                else float(rng.uniform(0.0, math.pi))
            feed = float(rng.uniform(5.0, 250.0))
            lengths = tuple(float(x) for x in rng.uniform(0.5, 15.0, 2))
            segments = _corner(theta, feed, lengths, tilt=float(rng.uniform(0, 2 * math.pi)))
            for blend in (False, True):
                position, _ = _positions(segments, limits, blend)
                _assert_within(position, limits, f"corner {theta:g} rad, feed {feed:g}, "
                               f"blend {blend}, limits {which}")


def test_a_kink_below_a_micro_radian_passes_at_speed_and_a_right_angle_practically_stops():
    line_a = Line(np.zeros(3), np.array([10.0, 0.0, 0.0]), 100.0, 1)
    theta = 1e-7
    end = np.array([10.0 + 10.0 * math.cos(theta), 10.0 * math.sin(theta), 0.0])
    v = junction_feed(line_a, Line(line_a.end, end, 100.0, 2), DEFAULT, T)
    # 2 v |dt| / T^3 = 0.1 S with |dt| = 2 sin(theta / 2)
    assert v == pytest.approx(0.1 * DEFAULT.snap * T ** 3 / (2 * 2 * math.sin(theta / 2)),
                              rel=1e-9)
    right = junction_feed(line_a, Line(line_a.end, np.array([10.0, 10.0, 0.0]), 100.0, 2),
                          DEFAULT, T)
    assert right == pytest.approx(0.1 * DEFAULT.snap * T ** 3 / (2 * math.sqrt(2)), rel=1e-9)


def _tangent_arc_program(radius: float, feed: float, turn: float = 1.0):
    """A line along +x into a tangent arc (counter-clockwise, ``radius`` mm) of ``turn``
    rad, then a tangent line out of it."""
    a = np.array([0.0, 0.0, 0.0])
    b = np.array([10.0, 0.0, 0.0])
    center = np.array([10.0, radius, 0.0])
    c = center + radius * np.array([math.sin(turn), -math.cos(turn), 0.0])
    out = c + 8.0 * np.array([math.cos(turn), math.sin(turn), 0.0])
    arc = Arc(b, c, center, 17, turn, feed, 2)
    return [Line(a, b, feed, 1), arc, Line(c, out, feed, 3)]


@pytest.mark.parametrize("radius", [0.5, 3.0, 40.0, 2000.0])
def test_line_arc_tangent_junctions_with_curvature_jumps_keep_the_differences_within_limits(radius):
    for which, limits in enumerate((DEFAULT,) + OTHERS):
        for feed in (20.0, 150.0):
            position, _ = _positions(_tangent_arc_program(radius, feed), limits)
            _assert_within(position, limits, f"r {radius}, feed {feed}, limits {which}")


def test_arcs_of_different_radii_meeting_tangentially_keep_the_differences_within_limits():
    # an S-bend: a 5 mm arc into a 50 mm arc of the other sense, tangent at (5, 5)
    start, mid, end = np.array([0.0, 0.0, 0.0]), np.array([5.0, 5.0, 0.0]), None
    first = Arc(start, mid, np.array([0.0, 5.0, 0.0]), 17, math.pi / 2, 100.0, 1)
    theta = 0.3
    center = np.array([55.0, 5.0, 0.0])
    end = center + 50.0 * np.array([-math.cos(theta), math.sin(theta), 0.0])
    second = Arc(mid, end, center, 17, -theta, 100.0, 2)
    position, _ = _positions([first, second], DEFAULT)
    _assert_within(position, DEFAULT, "arc into arc")


def test_rotary_axis_corners_keep_the_linear_axes_differences_within_limits():
    program = api.read_text("G21 G90 G64 P0.01 F3000\nG1 X10 A5\nG1 X10.0001 Y10 A10\n"
                            "G1 X20 Y10.001 A12\nG1 X30 Y10.0011 A12.5\nM2\n")
    machine = api.machine()
    planned = api.plan(program, machine)
    s = api.setpoints(planned, T)
    _assert_within(s.position, machine.limits, "rotary corners")


def test_g64_p0_corner_chain_of_cam_noise_keeps_the_differences_within_limits():
    # nearly collinear CAM output: kinks of 1e-6 .. 1e-3 rad every 0.4 mm
    rng = np.random.default_rng(11)
    point, heading = np.zeros(3), 0.0
    lines = []
    for i in range(60):
        heading += float(rng.choice([-1, 1]) * 10.0 ** rng.uniform(-6, -3))
        nxt = point + 0.4 * np.array([math.cos(heading), math.sin(heading), 0.0])
        lines.append(Line(point, nxt, 120.0, i + 1))
        point = nxt
    for blend in (False, True):
        position, _ = _positions(lines, DEFAULT, blend)
        _assert_within(position, DEFAULT, f"CAM noise, blend {blend}")


# -------------------------------------------------------------- NURBS

def test_butterfly_nurbs_keeps_axis_and_resultant_fourth_differences_within_the_snap_limit():
    machine = api.machine()
    planned = api.plan(api.read(SAMPLES / "butterfly_g06_2.nc"), machine)
    s = api.setpoints(planned, T)
    _assert_within(s.position, machine.limits, "butterfly")


def test_omega_nurbs_keeps_axis_and_resultant_fourth_differences_within_the_snap_limit():
    machine = api.machine()
    planned = api.plan(api.read(SAMPLES / "omega_g5_2.ngc"), machine)
    s = api.setpoints(planned, T)
    _assert_within(s.position, machine.limits, "omega")
