"""Slight spirals (an arc whose end radius differs from its start radius, as LinuxCNC
accepts within its tolerance) respect every limit on the sampled positions.

An arc of a program rounded to four decimals is such a spiral: its radius changes
linearly with the angle, so the tool's speed along it differs from the planned feed by
up to |r1 - r0| / (2 r) and its acceleration, jerk and snap gain terms in the radius
change. The caps hold for it through ``planner.caps.spiral_margin``.

Every check is a finite difference of the sampled positions of one arc run from rest to
rest: the n-th difference over n periods is the n-th derivative averaged by a positive
kernel of unit weight (a B-spline), so it is at most the largest true value.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcode.segments import Arc
from planner.caps import segment_caps, spiral_margin
from planner.limits import AxisLimits, Limits
from planner.trajectory import plan, sample

PERIOD = 1e-3
ORDERS = {"trapezoid": 2, "scurve": 3, "smooth": 4}


def _spiral(r0: float, dr: float, sweep: float, feed: float = 250.0, plane: int = 17) -> Arc:
    r1 = r0 + dr
    start = np.array([r0, 0.0, 0.0])
    end = np.array([r1 * math.cos(sweep), r1 * math.sin(sweep), 0.0])
    return Arc(start=start, end=end, center=np.zeros(3), plane=plane, sweep=sweep,
               feed=feed, line=1, exact_stop=True)


def _differences(arc: Arc, limits: Limits, family: str) -> list[np.ndarray]:
    planned = plan([arc], limits, family)
    rows = sample(planned, PERIOD)
    p = np.concatenate([r.position for r in rows])
    return [np.diff(p, n, axis=0) / PERIOD ** n for n in range(1, 5)]


def _limits_of(limits: Limits) -> list[float]:
    return [limits.feed, limits.accel, limits.jerk, limits.snap]


# (r0 mm, dr mm, sweep rad, feed mm/s): inch-rounded, short, long, the largest radius
# change LinuxCNC accepts; feeds low enough for the tangential acceleration to reach A.
CASES = [
    (50.894, -0.00254, math.pi, 16.93),
    (5.0, 0.001, 0.3, 1.0),
    (5.0, -0.005, 2 * math.pi - 0.2, 1.0),
    (1.0, 0.028, 1.0, 0.3),
    (20.0, 0.02, 2.5, 250.0),
]


@pytest.mark.parametrize("family", list(ORDERS))
@pytest.mark.parametrize("r0,dr,sweep,feed", CASES)
def test_a_spiral_keeps_the_path_limits_on_its_sampled_positions(family, r0, dr, sweep, feed):
    limits = Limits(feed=250.0, accel=1000.0, jerk=30000.0, snap=1.0e6)
    diffs = _differences(_spiral(r0, dr, sweep, feed), limits, family)
    bounds = [min(feed, limits.feed)] + _limits_of(limits)[1:]
    for n, (d, limit) in enumerate(zip(diffs, bounds), start=1):
        if n > ORDERS[family]:
            break
        assert np.linalg.norm(d, axis=1).max() <= limit * (1.0 + 1e-9), (n, family)


@pytest.mark.parametrize("family", list(ORDERS))
def test_a_spiral_keeps_every_axis_limit(family):
    axis = AxisLimits(velocity=100.0, acceleration=400.0, jerk=12000.0, snap=4.0e5)
    limits = Limits(feed=250.0, accel=1000.0, jerk=30000.0, snap=1.0e6, axes=(axis,) * 3)
    diffs = _differences(_spiral(20.0, 0.02, 2.5, 5.0), limits, family)
    for n, (d, limit) in enumerate(zip(diffs, [axis.velocity, axis.acceleration, axis.jerk,
                                                axis.snap]), start=1):
        if n > ORDERS[family]:
            break
        assert np.abs(d).max() <= limit * (1.0 + 1e-9), (n, family)


def test_the_trapezoid_of_an_inch_rounded_half_circle_exceeded_the_acceleration_unmarged():
    """The case the margin is for (fusion-inch.nc line 27): without it the positions
    accelerate at 1000.01 mm/s^2 against 1000."""
    arc = _spiral(50.894, -0.00254, math.pi, feed=16.93)
    limits = Limits(feed=250.0, accel=1000.0, jerk=30000.0, snap=1.0e6)
    margin = spiral_margin(arc)
    assert 1.0 < margin < 1.001
    accel = np.linalg.norm(_differences(arc, limits, "trapezoid")[1], axis=1).max()
    assert 999.0 < accel <= 1000.0


def test_circles_and_helices_keep_their_caps():
    circle = _spiral(5.0, 0.0, 1.0)
    assert spiral_margin(circle) == 1.0
    limits = Limits()
    spiral = _spiral(5.0, 0.001, 1.0)
    plain, marged = segment_caps(circle, limits), segment_caps(spiral, limits)
    assert marged.accel < plain.accel and marged.accel > plain.accel / 1.01
