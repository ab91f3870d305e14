"""Every reference NURBS curve (``/work/shared/reference/nurbs``: ``curves/*.json`` written
as G-code here, and ``programs/*`` as they are) read by the interpreter, planned and sampled:

* the samples lie on the curve, by an independent evaluation (geomdl, point by point, from
  the control points, weights and knots of the data or the program);
* the feed stays below the limit curve, densely inside every planned block, and the tool's
  resultant acceleration and jerk stay within A and J (chain rule on the curve's
  derivatives, and finite differences of the sampled positions);
* the last sample is the curve's end point exactly.

A curve is written as Fanuc G06.2 (any curve), as LinuxCNC's G6.2 dialect (when its knots
become integers when scaled by a power of ten up to 1e6) and as G5.2 (when its knots are
LinuxCNC's uniform clamped ones, up to scale, and its order at least 3); the formats that
cannot express a curve are skipped, saying why.

Finite differences: Delta^n p / h^n is a weighted average of the n-th derivative over n
periods (a B-spline kernel, weights >= 0 summing to 1), so its norm never exceeds the
largest norm of the derivative: no allowance is needed beyond floating point. Positions
of at most ~300 mm carry about 6e-14 mm of rounding; over h = 1 ms that is at most
2^n 6e-14 / h^n (2.4e-7 mm/s^2 and 4.8e-4 mm/s^3), far below the ``FD_TOL`` of 1e-6
relative used here.
"""

from __future__ import annotations

import json
from decimal import Decimal
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from geomdl import NURBS

import gcode
from gcode.nurbs import Nurbs
from planner import trajectory
from planner.limits import Limits
from planner.samples import Samples
from test_nurbs_split import dense_profile_check

REFERENCE = Path("/work/shared/reference/nurbs")
CURVES = sorted((REFERENCE / "curves").glob("*.json"))
PROGRAMS = sorted((REFERENCE / "programs").glob("*"))
pytestmark = pytest.mark.skipif(not CURVES, reason=f"no reference curves in {REFERENCE}")

PERIOD = 0.001
CHORD = 0.001
LIMITS = Limits(feed=10000 / 60, accel=1000.0, jerk=30000.0, snap=1e6)
FEED_WORD = 6000  # mm/min in the programs written here
FD_TOL = 1e-6
ON_CURVE_TOL = 1e-9  # mm, sample to the independently evaluated curve
CHECKED_SAMPLES = 400  # per curve, spread evenly (geomdl evaluates one point at a time)


def _num(v: float) -> str:
    text = repr(float(v))
    return text[:-1] if text.endswith(".0") else text


def as_g06_2(data: dict) -> str:
    pts, w, k = data["control_points"], data["weights"], data["knots"]
    rank = data["degree"] + 1
    lines = ["G21 G17 G90 G94", f"G0 X{_num(pts[0][0])} Y{_num(pts[0][1])}"]
    for i, (p, wi) in enumerate(zip(pts, w)):
        head = f"G06.2 P{rank} " if i == 0 else ""
        tail = f" F{FEED_WORD}" if i == 0 else ""
        lines.append(f"{head}K{_num(k[i])} X{_num(p[0])} Y{_num(p[1])} R{_num(wi)}{tail}")
    lines += [f"K{_num(x)}" for x in k[len(pts):]]
    return "\n".join(lines + [f"G1 X{_num(pts[-1][0])} Y{_num(pts[-1][1])}", "M2"]) + "\n"


def as_g6_2(data: dict) -> str:
    scale = next((10 ** d for d in range(7) if all(
        (Decimal(repr(x)) * 10 ** d) % 1 == 0 for x in data["knots"])), None)
    if scale is None:
        pytest.skip("LinuxCNC's G6.2 takes integer knots: these need more than 6 decimals")
    pts, w, k = data["control_points"], data["weights"], data["knots"]
    ints = [int(Decimal(repr(x)) * scale) for x in k]
    lines = ["G21 G17 G90 G94", f"G0 X{_num(pts[0][0])} Y{_num(pts[0][1])}",
             f"F{FEED_WORD}"]
    for i, (p, wi) in enumerate(zip(pts, w)):
        tail = f" P{data['degree'] + 1} Q1" if i == 0 else ""
        lines.append(("G6.2 " if i == 0 else "    ") +
                     f"X{_num(p[0])} Y{_num(p[1])} R{_num(wi)} K{ints[i]}{tail}")
    lines += [f"G6.2 K{x}" for x in ints[len(pts):]]
    return "\n".join(lines + [f"G1 X{_num(pts[-1][0])} Y{_num(pts[-1][1])}", "M2"]) + "\n"


def as_g5_2(data: dict) -> str:
    order = data["degree"] + 1
    n = len(data["control_points"]) - 1
    if order < 3:
        pytest.skip("G5.2 takes order 3 or more (LinuxCNC reads a lower L as 3)")
    k = [Fraction(repr(x)) for x in data["knots"]]
    scale = k[-1] / (n - order + 2)
    uniform = [0] * order + list(range(1, n - order + 2)) + [n - order + 2] * order
    if any(a != b * scale for a, b in zip(k, uniform)):
        pytest.skip("G5.2 builds uniform clamped knots: this curve's knots are not uniform")
    pts, w = data["control_points"], data["weights"]
    lines = ["G21 G17 G90 G94", f"G0 X{_num(pts[0][0])} Y{_num(pts[0][1])}",
             f"F{FEED_WORD}", f"G5.2 P{_num(w[0])} L{order}"]
    lines += [f"X{_num(p[0])} Y{_num(p[1])} P{_num(wi)}" for p, wi in zip(pts[1:], w[1:])]
    return "\n".join(lines + ["G5.3", "M2"]) + "\n"


def curve_of(text: str, name: str) -> Nurbs:
    [seg] = [s for s in gcode.parse_text(text, name).segments if isinstance(s, Nurbs)]
    return seg


def geomdl_points(seg: Nurbs, u: np.ndarray) -> np.ndarray:
    """The curve's points at ``u`` by geomdl, from the segment's definition."""
    c = seg.curve
    crv = NURBS.Curve(normalize_kv=False)
    crv.degree = c.degree
    crv.ctrlptsw = [list(p * w) + [w] for p, w in zip(c.control_points, c.weights)]
    crv.knotvector = list(c.knots)
    return np.array(crv.evaluate_list([float(x) for x in u]))


def check_planned_curve(seg: Nurbs) -> None:
    plan = trajectory.plan([seg], LIMITS, "smooth", period=PERIOD, chord_tol=CHORD)
    samples = Samples.concat(list(trajectory.sample(plan, PERIOD)))
    p = samples.position
    # the final position exactly, at rest
    assert np.array_equal(p[-1], seg.end) and samples.feed[-1] == 0.0
    # on the curve, independently: the point geomdl evaluates (from the control points,
    # weights and knots) at the parameter of the planned arc length is the sample, within
    # ON_CURVE_TOL (so the sample is a point of the curve, whatever that parameter is)
    rows = np.unique(np.linspace(0, len(p) - 1, CHECKED_SAMPLES).astype(int))
    u = seg.curve.solve(_planned_s(plan, samples.t[rows], seg.length))
    gap = np.linalg.norm(geomdl_points(seg, u) - p[rows], axis=1)
    assert np.max(gap) <= ON_CURVE_TOL, float(np.max(gap))
    # the feed below the limit curve, the resultant within A and J, densely in each block
    excess, acc, jerk = dense_profile_check(seg, plan, LIMITS, per_block=40)
    assert excess <= 0.0 and acc <= 1 + FD_TOL and jerk <= 1 + FD_TOL
    # the same seen by finite differences of the sampled positions
    h = PERIOD
    d1 = np.linalg.norm(np.diff(p, 1, axis=0), axis=1) / h
    d2 = np.linalg.norm(np.diff(p, 2, axis=0), axis=1) / h ** 2
    d3 = np.linalg.norm(np.diff(p, 3, axis=0), axis=1) / h ** 3
    assert d1.max() <= seg.feed * (1 + FD_TOL)
    assert d2.max() <= LIMITS.accel * (1 + FD_TOL)
    assert d3.max() <= LIMITS.jerk * (1 + FD_TOL)


def _planned_s(plan, t: np.ndarray, length: float) -> np.ndarray:
    starts = np.array([b.start for b in plan.blocks])
    index = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(plan.blocks) - 1)
    out = np.full(t.shape, length)
    for i in np.unique(index):
        block, mask = plan.blocks[i], index == i
        tau = np.clip(t[mask] - block.start, 0.0, block.duration)
        s = np.clip(block.profile.evaluate(tau)[0], 0.0, block.path.length)
        out[mask] = block.path.first.s0 + s
    return np.minimum(out, length)


@pytest.mark.parametrize("fmt", [as_g06_2, as_g6_2, as_g5_2], ids=lambda f: f.__name__[3:])
@pytest.mark.parametrize("path", CURVES, ids=lambda p: p.stem)
def test_reference_curve_written_as_gcode_is_read_exactly_and_planned_within_limits(
        path, fmt):
    data = json.loads(path.read_text())
    seg = curve_of(fmt(data), path.name)
    c = seg.curve
    assert np.array_equal(c.control_points[:, :2], np.array(data["control_points"]))
    assert np.array_equal(c.weights, data["weights"])
    assert c.degree == data["degree"]
    assert seg.length == pytest.approx(data["computed"]["arc_length"], rel=1e-10)
    check_planned_curve(seg)


@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.name)
def test_reference_program_is_planned_on_its_curve_within_limits(path):
    text = path.read_text()
    try:
        program = gcode.parse_text(text, path.name)
    except gcode.GCodeError as error:
        # "(OMEGA NURBS CURVE (CNCLITE) ...)": LinuxCNC refuses nested comments too; read
        # the program with the inner parentheses of that comment dropped
        [d] = error.diagnostics
        assert d.code == "E104" and "(CNCLITE)" in d.source
        program = gcode.parse_text(text.replace("(CNCLITE)", "CNCLITE"), path.name)
    seg = next(s for s in program.segments if isinstance(s, Nurbs))
    assert seg.line > 1 and seg.feed > 0
    check_planned_curve(seg)
