"""gcode.nurbs: validation rules, evaluation against geomdl, arc length and its inverse."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gcode.nurbs import RULES, Nurbs, NurbsCurve, NurbsError, geometry

CURVES = Path(__file__).resolve().parents[2] / "shared" / "reference" / "nurbs" / "curves"
CURVE_FILES = sorted(CURVES.glob("*.json"))
pytestmark = pytest.mark.skipif(not CURVE_FILES, reason=f"no reference curves in {CURVES}")


def load(path: Path) -> tuple[NurbsCurve, dict]:
    data = json.loads(path.read_text())
    points = np.array(data["control_points"], dtype=float)
    if points.shape[1] == 2:
        points = np.column_stack([points, np.zeros(len(points))])
    return NurbsCurve(data["degree"], points, data["weights"], data["knots"]), data


def butterfly() -> NurbsCurve:
    return load(CURVES / "butterfly.json")[0]


# ------------------------------------------------------------------ validation

def _cubic(**change):
    """A valid cubic with 5 control points, with some fields replaced."""
    args = dict(degree=3,
                control_points=np.array([[0, 0, 0], [1, 2, 0], [3, 2, 0], [4, 0, 0], [6, 1, 0]],
                                        dtype=float),
                weights=np.ones(5),
                knots=np.array([0, 0, 0, 0, 0.5, 1, 1, 1, 1], dtype=float))
    args.update(change)
    return args


def _error(**change) -> NurbsError:
    with pytest.raises(NurbsError) as info:
        NurbsCurve(**_cubic(**change))
    assert info.value.rule in RULES
    assert info.value.message == str(info.value)
    assert not info.value.message[0].isupper()
    return info.value


def test_a_valid_curve_is_accepted_and_read_only():
    c = NurbsCurve(**_cubic())
    assert c.order == 4 and c.domain == (0.0, 1.0)
    with pytest.raises(ValueError):
        c.knots[0] = 5.0


def test_degree_out_of_range_is_rejected():
    assert _error(degree=6).rule == "degree"
    assert _error(degree=0).rule == "degree"
    assert _error(degree=2.5).rule == "degree"


def test_weights_must_match_the_control_points():
    assert _error(weights=np.ones(4)).rule == "shape"


def test_too_few_control_points_for_the_order():
    e = _error(control_points=np.zeros((3, 3)), weights=np.ones(3),
               knots=np.array([0, 0, 0, 0, 1, 1, 1], dtype=float))
    assert e.rule == "too_few_points"


def test_knot_count_must_be_points_plus_order():
    e = _error(knots=np.array([0, 0, 0, 0, 1, 1, 1, 1], dtype=float))
    assert e.rule == "knot_count" and "need 9 knots, got 8" in e.message


def test_decreasing_knot_names_its_index():
    e = _error(knots=np.array([0, 0, 0, 0, 0.5, 0.4, 1, 1, 1], dtype=float))
    assert e.rule == "knot_order" and e.item == "knot" and e.index == 5


def test_unclamped_start_names_the_first_differing_knot():
    e = _error(knots=np.array([0, 0, 0, 0.1, 0.5, 1, 1, 1, 1], dtype=float))
    assert e.rule == "clamped_start" and e.index == 3


def test_unclamped_end_names_the_first_differing_knot():
    e = _error(knots=np.array([0, 0, 0, 0, 0.5, 0.9, 1, 1, 1], dtype=float))
    assert e.rule == "clamped_end" and e.index == 5


def test_knot_repeated_more_than_order_times():
    points = np.array([[0, 0, 0], [1, 2, 0], [3, 2, 0], [4, 0, 0], [6, 1, 0], [7, 1, 0],
                       [8, 0, 0], [9, 1, 0], [9, 2, 0], [10, 3, 0]], dtype=float)
    knots = np.array([0, 0, 0, 0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.7, 1, 1, 1, 1], dtype=float)
    e = _error(control_points=points, weights=np.ones(10), knots=knots)
    assert e.rule == "multiplicity" and "repeats 5 times" in e.message and e.index == 8


def test_start_knot_repeated_more_than_order_times():
    e = _error(knots=np.array([0, 0, 0, 0, 0, 1, 1, 1, 1], dtype=float))
    assert e.rule == "multiplicity" and "the first knot" in e.message


def test_full_multiplicity_interior_knot_must_not_break_the_curve():
    # order 4 interior knot: the curve ends at P3 and restarts at P4
    points = np.array([[0, 0, 0], [1, 2, 0], [3, 2, 0], [4, 0, 0], [5, 0, 0], [6, 1, 0],
                       [7, 2, 0], [8, 0, 0]], dtype=float)
    knots = np.array([0, 0, 0, 0, 0.5, 0.5, 0.5, 0.5, 1, 1, 1, 1], dtype=float)
    e = _error(control_points=points, weights=np.ones(8), knots=knots)
    assert e.rule == "gap" and e.item == "control point" and e.index == 4
    points[4] = points[3]  # now they meet: a corner, allowed
    NurbsCurve(3, points, np.ones(8), knots)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, np.inf])
def test_weights_must_be_finite_and_positive(bad):
    weights = np.ones(5)
    weights[2] = bad
    e = _error(weights=weights)
    assert e.rule == "weight" and e.item == "weight" and e.index == 2


def test_control_points_must_be_finite():
    points = _cubic()["control_points"].copy()
    points[1, 2] = np.nan
    e = _error(control_points=points)
    assert e.rule == "control_point" and e.index == 1


def test_knots_must_be_finite():
    e = _error(knots=np.array([0, 0, 0, 0, np.nan, 1, 1, 1, 1]))
    assert e.rule == "knot_value" and e.index == 4


# ------------------------------------------------------------------ evaluation

def _geomdl(curve: NurbsCurve):
    """geomdl's curve; it maps the knot vector onto [0, 1]."""
    from geomdl import NURBS

    g = NURBS.Curve()
    g.degree = curve.degree
    g.ctrlpts = curve.control_points.tolist()
    g.weights = curve.weights.tolist()
    g.knotvector = curve.knots.tolist()
    return g


@pytest.mark.parametrize("path", CURVE_FILES, ids=lambda p: p.stem)
def test_positions_and_derivatives_agree_with_geomdl(path):
    curve, _ = load(path)
    g = _geomdl(curve)
    u0, u1 = curve.domain
    width = u1 - u0
    u = np.linspace(u0, u1, 101)
    ours = curve.derivatives(u, 3)
    theirs = np.array([g.derivatives(float(x), 3) for x in (u - u0) / width]).transpose(1, 0, 2)
    assert np.max(np.abs(ours[0] - theirs[0])) <= 1e-12 * max(1.0, np.abs(theirs[0]).max())
    for k in (1, 2, 3):
        theirs_k = theirs[k] / width ** k
        # relative to the size of that derivative along the curve (at least length / width^k,
        # for derivatives that vanish, such as the third of a polynomial quadratic)
        scale = max(np.linalg.norm(theirs_k, axis=-1).max(), curve.length / width ** k)
        assert np.max(np.linalg.norm(ours[k] - theirs_k, axis=-1)) <= 1e-12 * scale, k


def test_left_limits_at_a_knot_come_from_the_span_that_ends_there():
    # degree 2 with simple knots: C1, the second derivative jumps at every knot
    curve, _ = load(CURVES / "cnclite_star.json")
    knot = curve.breaks[1]
    eps = 1e-7 * (curve.domain[1] - curve.domain[0])
    left = curve.derivatives(np.array([knot]), 2, left=True)[2, 0]
    right = curve.derivatives(np.array([knot]), 2)[2, 0]
    near_left = curve.derivatives(np.array([knot - eps]), 2)[2, 0]
    near_right = curve.derivatives(np.array([knot + eps]), 2)[2, 0]
    assert np.linalg.norm(left - right) > 1.0
    assert np.allclose(left, near_left, rtol=1e-5, atol=1e-6)
    assert np.allclose(right, near_right, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("path", CURVE_FILES, ids=lambda p: p.stem)
def test_arc_length_matches_the_reference(path):
    curve, data = load(path)
    assert curve.length == pytest.approx(data["computed"]["arc_length"], rel=1e-11)


def test_butterfly_and_circle_arc_lengths():
    assert butterfly().length == pytest.approx(382.859558, abs=5e-7)
    circle, _ = load(CURVES / "cnclite_circle.json")
    assert circle.length == pytest.approx(100.0 * np.pi, rel=1e-13)


def test_circle_curvature_is_one_over_fifty():
    circle, _ = load(CURVES / "cnclite_circle.json")
    g = geometry(circle.derivatives(np.linspace(0, 1, 1001), 3))
    assert np.max(np.abs(g.curvature - 0.02)) < 1e-14
    assert np.max(np.abs(g.curvature_rate)) < 1e-13  # constant curvature


def test_butterfly_maximum_curvature():
    curve = butterfly()
    u = np.linspace(0.2563, 0.2564, 20001)
    k = geometry(curve.derivatives(u, 3)).curvature
    assert k.max() == pytest.approx(43.2513, abs=1e-4)


@pytest.mark.parametrize("path", CURVE_FILES, ids=lambda p: p.stem)
def test_inverse_arc_length_is_accurate(path):
    curve, _ = load(path)
    L = curve.length
    s = np.sort(np.random.default_rng(4).uniform(0.0, L, 4000))
    u = curve.param(s)
    # s(u(s)) by the independent quadrature of |C'| from the table, within 5e-15 of the
    # length plus what u itself resolves (a few ulp of u times the speed dC/du)
    floor = 1e-15 * np.abs(u) * curve.speed(u)
    assert np.all(np.abs(curve.arc_length(u) - s) <= 5e-15 * L + 8 * floor + 1e-13)
    assert curve.param(np.array([0.0, L]))[0] == curve.knots[0]
    assert curve.param(np.array([0.0, L]))[1] == curve.knots[-1]


def test_equal_arc_steps_give_equal_arcs_between_samples():
    """Feedrate fluctuation of the interpolator: samples at equal arc-length steps are
    equally far apart along the curve (1e-9 of the step), and their chords are shorter
    only by the curvature's own (k ds)^2 / 24."""
    curve = butterfly()
    step = 0.01  # mm, as a 10 mm/s feed at 1 kHz
    s = np.arange(0.0, curve.length, step)
    u = curve.param(s)
    arcs = np.diff(curve.arc_length(u))
    assert np.max(np.abs(arcs - step)) <= 1e-9 * step
    chords = np.linalg.norm(np.diff(curve.points(u), axis=0), axis=1)
    k = geometry(curve.derivatives(u, 3)).curvature
    kmax = np.maximum(k[1:], k[:-1]) * 1.05  # curvature over one step
    assert np.all(chords <= step * (1 + 1e-9))
    assert np.all(step - chords <= step * ((kmax * step) ** 2 / 24.0 + 1e-9))


def test_segment_ends_are_the_control_points_exactly():
    curve = butterfly()
    seg = Nurbs(curve, 100.0, 7)
    assert seg.kind == "nurbs" and not seg.rapid and not seg.exact_stop and seg.blend_tol is None
    ends = seg.point(np.array([0.0, seg.length]))
    assert np.array_equal(ends[0], curve.control_points[0])
    assert np.array_equal(ends[1], curve.control_points[-1])
    assert np.array_equal(seg.start, curve.control_points[0])
    assert np.array_equal(seg.end, curve.control_points[-1])


def test_segment_geometry_is_vectorised_over_arc_length():
    seg = Nurbs(butterfly(), 100.0, 1)
    s = np.linspace(0.0, seg.length, 257)
    p, t, k = seg.point(s), seg.tangent(s), seg.curvature(s)
    assert p.shape == (257, 3) and t.shape == (257, 3) and k.shape == (257,)
    assert np.allclose(np.linalg.norm(t, axis=1), 1.0)
    # the tangent is the derivative of the position in s
    h = 1e-6
    mid = s[1:-1]
    fd = (seg.point(mid + h) - seg.point(mid - h)) / (2 * h)
    assert np.max(np.linalg.norm(fd - seg.tangent(mid), axis=1)) < 1e-6
    assert seg.max_curvature == pytest.approx(43.25, rel=0.1)
