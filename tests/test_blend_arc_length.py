"""A blend's arc-length parametrisation (``planner.blend.hermite_inverse``): the path speed
it gives is the planned feed to 1e-9, so a long blend run at the jerk limit keeps the
third differences of its positions within J.

Case: 3D_Chips.ngc (LinuxCNC's nc_files), lines 4115-4119 with its G64 P0.1: two
collinear lines and a 1.3 mrad kink, which corner blending takes over 13 mm. With a
cubic Hermite table (128 intervals) the path speed was off by 4e-7 and its second
derivative in s stepped at every table edge; at 160 mm/s and the S-curve's constant jerk
that showed as 30008 mm/s^3 (1.0003 J) in the sampled positions."""

from __future__ import annotations

import numpy as np
import pytest

from planner import api
from planner.blend import Blend

PROGRAM = ("G21 G90 G17 G64 P0.1\nG0 X-32 Y16.036 Z-30.5\nG1 Y19.318 F75000\nG1 Y32.318\n"
           "G1 Y53\nG1 X-32.028 Y53.293\nG1 X-32.107 Y53.547\nM2\n")
T = 0.001


def _plan(family: str):
    machine = api.machine(profile=family)
    return api.plan(api.read_text(PROGRAM), machine), machine.limits


@pytest.mark.parametrize("family", ["scurve", "smooth"])
def test_a_long_blend_at_the_jerk_limit_keeps_the_sampled_jerk_within_the_limit(family):
    plan, limits = _plan(family)
    blends = [s for b in plan.blocks for s in b.segments if isinstance(s, Blend)]
    assert len(blends) == 1 and blends[0].length == pytest.approx(13.0, abs=1e-3)
    p = api.setpoints(plan, T).position
    jerk = np.linalg.norm(np.diff(p, 3, axis=0), axis=1).max() / T ** 3
    accel = np.linalg.norm(np.diff(p, 2, axis=0), axis=1).max() / T ** 2
    assert jerk <= limits.jerk * (1 + 1e-6) and accel <= limits.accel * (1 + 1e-6)
    if family == "scurve":
        assert jerk >= limits.jerk * (1 - 1e-3)  # the jerk limit is reached there


def test_the_blend_parametrisation_moves_at_unit_speed_in_arc_length():
    plan, _ = _plan("scurve")
    [blend] = [s for b in plan.blocks for s in b.segments if isinstance(s, Blend)]
    s = np.linspace(0.0, blend.length, 400_001)[1:-1]
    h = 1e-5
    du_ds = (blend.parameter(s + h) - blend.parameter(s - h)) / (2 * h)
    speed = np.linalg.norm(blend._eval(blend.parameter(s), 1), axis=1) * du_ds
    # |dC/du| du/ds: 1 to the quintic table's O(h^5) (the central difference's own error,
    # h^2 u''' / 6, is below 1e-12 here)
    assert np.abs(speed - 1.0).max() <= 1e-9
