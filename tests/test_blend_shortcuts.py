"""The corner and arc-fit shortcuts give the very numbers of the plain code they replace.

* ``blend._shape`` evaluates the finer grids of its four quantities in one pass (and the
  dense grid's bases once): the same bounds as refining each quantity on its own.
* ``blend._within`` decides ``_deviation(points, pieces) <= tol`` measuring a point
  against an arc only where no line piece already brought it within the tolerance.
* ``blend._helix_nearest`` is the plain helix Newton step, its constants found once,
  and ``blend._arc_local`` the plain arc derivatives at one point, in floats.
* ``arcfit._Runs`` fits the short windows of a block of starts at once (the sizes one
  search fits together): each window's deviation and fit are those of fitting it from its
  start alone.
* Fitted arcs and the arc pieces corners leave keep their ``segment_caps`` per limits.

The plain code is kept here as the reference; the comparisons are bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcode.segments import PLANES, Arc, Line
from planner import arcfit
from planner import blend as B
from planner.caps import arc_length_derivatives, segment_caps
from planner.limits import Limits


def _plain_shape_at(derivs, u):
    if u.ndim == 1:
        d1, d2, d3, d4 = (np.moveaxis(np.tensordot(B._bernstein(c.shape[-2] - 1, u), c,
                                                   axes=([1], [-2])), 0, -2) for c in derivs)
    else:
        d1, d2, d3, d4 = (np.einsum("...mk,...kc->...mc", B._bernstein(c.shape[-2] - 1, u), c)
                          for c in derivs)
    p1, p2, p3, p4 = arc_length_derivatives(d1, d2, d3, d4)
    third = p3 - (p3 * p1).sum(axis=-1)[..., None] * p1
    return (np.linalg.norm(p2, axis=-1), np.linalg.norm(third, axis=-1),
            np.linalg.norm(p3, axis=-1), np.linalg.norm(p4, axis=-1))


def _plain_shape(derivs):
    """``_shape`` as it was: each quantity refined on its own grids."""
    batch = derivs[0].shape[:-2]
    dense = np.linspace(0.0, 1.0, 513)
    values = _plain_shape_at(derivs, dense)
    u = np.broadcast_to(dense, batch + dense.shape)
    out = []
    for q in range(4):
        best = values[q].max(axis=-1)
        i = values[q].argmax(axis=-1)[..., None]
        lo = np.take_along_axis(u, np.maximum(i - 1, 0), -1)[..., 0]
        hi = np.take_along_axis(u, np.minimum(i + 1, u.shape[-1] - 1), -1)[..., 0]
        for _ in range(2):
            fine = lo[..., None] + (hi - lo)[..., None] * np.linspace(0.0, 1.0, 33)
            v = _plain_shape_at(derivs, fine)[q]
            best = np.maximum(best, v.max(axis=-1))
            centre = np.take_along_axis(fine, v.argmax(axis=-1)[..., None], -1)[..., 0]
            step = (hi - lo) / 32.0
            lo, hi = np.maximum(centre - step, 0.0), np.minimum(centre + step, 1.0)
        out.append(1.01 * best)
    return tuple(out)


def _same(a, b) -> bool:
    return all(np.asarray(x).tobytes() == np.asarray(y).tobytes() for x, y in zip(a, b))


def test_shape_gives_the_bounds_of_refining_each_quantity_alone():
    rng = np.random.default_rng(3)
    for k in range(400):
        control = rng.normal(size=(8, 3)) * 10.0 ** rng.uniform(-3, 1)
        if k % 3 == 0:
            control[:, 2] = 0.0
        derivs = B._derivative_controls(control)
        got, want = B._shape(derivs), _plain_shape(derivs)
        assert _same(got, want), k
        assert all(g > 0.0 for g in got)
    # a batch of curves (the line-shape table's path)
    control = rng.normal(size=(16, 8, 3))
    derivs = B._derivative_controls(control)
    got, want = B._shape(derivs), _plain_shape(derivs)
    assert got[0].shape == (16,) and _same(got, want)


def _arc(center, radius, theta0, sweep, rise, plane=17) -> Arc:
    p, q, n = PLANES[plane]
    c = np.asarray(center, dtype=float)
    start, end = c.copy(), c.copy()
    start[p] += radius * math.cos(theta0)
    start[q] += radius * math.sin(theta0)
    end[p] += radius * math.cos(theta0 + sweep)
    end[q] += radius * math.sin(theta0 + sweep)
    end[n] += rise
    return Arc(start, end, c, plane, sweep, 50.0, 1)


def _random_corner(rng):
    """Two blocks meeting at a small kink: arc-line, line-arc or arc-arc (helices and
    planar arcs, any plane), with a blend distance d near what the search tries."""
    plane = int(rng.choice([17, 18, 19]))
    radius = 10.0 ** rng.uniform(-0.5, 1.5)
    sweep = rng.uniform(0.2, 2.0) * rng.choice([-1.0, 1.0])
    rise = rng.choice([0.0, rng.normal(0.0, 0.3)])
    a = _arc(rng.normal(size=3) * 10.0, radius, rng.uniform(-math.pi, math.pi), sweep, rise,
             plane)
    end = a.end
    t = a.tangent(np.array([a.length]))[0]
    kink = rng.normal(size=3) * rng.uniform(0.001, 0.2)
    direction = t + kink - (kink @ t) * t
    direction /= np.linalg.norm(direction)
    line = Line(end, end + direction * rng.uniform(0.2, 5.0), 50.0, 2)
    kind = rng.integers(3)
    if kind == 0:
        held, seg = a, line
    elif kind == 1:
        back = Line(a.start - a.tangent(np.array([0.0]))[0] * rng.uniform(0.2, 5.0), a.start,
                    50.0, 0)
        held, seg = back, a
    else:
        p, q, _ = a.axes
        theta = math.atan2(end[q] - a.center[q], end[p] - a.center[p])
        centre = end.copy()
        r2 = radius * rng.uniform(0.5, 2.0)
        centre[p] -= r2 * math.cos(theta + rng.normal(0.0, 0.05))
        centre[q] -= r2 * math.sin(theta + rng.normal(0.0, 0.05))
        theta2 = math.atan2(end[q] - centre[q], end[p] - centre[p])
        r2 = math.hypot(end[p] - centre[p], end[q] - centre[q])
        b = _arc(centre, r2, theta2, math.copysign(rng.uniform(0.2, 2.0), sweep),
                 rng.choice([0.0, rng.normal(0.0, 0.3)]), plane)
        b = Arc(end, b.end, b.center, plane, b.sweep, 50.0, 2)
        held, seg = a, b
    d = rng.uniform(0.01, 0.5) * min(held.length, seg.length)
    for piece in (held, seg):
        if isinstance(piece, Arc):
            d = min(d, B.ARC_TURN * piece.length / abs(piece.sweep))
    return held, seg, d


def test_within_is_the_comparison_of_the_deviation_with_the_tolerance(monkeypatch):
    # numpy's ``_within`` against numpy's ``_deviation``, to the last bit (the compiled
    # kernel's ``within`` rounds its distances its own way: tests/test_kernel.py)
    monkeypatch.setattr(B, "kernel", None)
    rng = np.random.default_rng(11)
    decided = {True: 0, False: 0}
    for k in range(300):
        held, seg, d = _random_corner(rng)
        control = B._arc_controls(held, seg, d)
        pieces = ((held, held.length - d, held.length), (seg, 0.0, d))
        for basis in (B._SEARCH_BASIS, B._CHECK_BASIS):
            points = basis @ control
            deviation = B._deviation(points, pieces)
            assert deviation >= 0.0
            for tol in (deviation, np.nextafter(deviation, 0.0), np.nextafter(deviation, 1.0),
                        0.5 * deviation, 2.0 * deviation, rng.uniform(0.0, 0.05)):
                want = deviation <= tol
                assert B._within(points, pieces, tol) == want, (k, tol, deviation)
                decided[want] += 1
    assert decided[True] > 500 and decided[False] > 500


def test_within_fails_a_nan_as_the_deviation_does():
    held, seg, d = _random_corner(np.random.default_rng(2))
    points = B._SEARCH_BASIS @ B._arc_controls(held, seg, d)
    points[7, 0] = np.nan
    pieces = ((held, held.length - d, held.length), (seg, 0.0, d))
    assert not B._deviation(points, pieces) <= 1.0
    assert not B._within(points, pieces, 1.0)


def _plain_arc_frame(arc: Arc, s: np.ndarray):
    """Radial and angular unit vectors, radius and angle at arc lengths ``s`` of ``arc``."""
    p, q, _ = arc.axes
    L = arc.length
    theta0 = math.atan2(arc.start[q] - arc.center[q], arc.start[p] - arc.center[p])
    theta = theta0 + arc.sweep * s / L
    r = arc.start_radius + (arc.end_radius - arc.start_radius) * s / L
    e_r = np.zeros(np.shape(s) + (3,))
    e_t = np.zeros(np.shape(s) + (3,))
    e_r[..., p], e_r[..., q] = np.cos(theta), np.sin(theta)
    e_t[..., p], e_t[..., q] = -np.sin(theta), np.cos(theta)
    return e_r, e_t, r


def _plain_arc_derivatives(arc: Arc, s: np.ndarray):
    """Position and its first three derivatives in s on ``arc`` (``planner.blend``'s module
    docstring), on arrays: the plain code ``_arc_local`` and ``_helix_nearest`` replace."""
    s = np.asarray(s, dtype=float)
    L = arc.length
    w, h = arc.sweep / L, arc.rise / L
    dr = (arc.end_radius - arc.start_radius) / L
    e_r, e_t, r = _plain_arc_frame(arc, s)
    r = r[..., None]
    n = np.zeros(3)
    n[arc.axes[2]] = 1.0
    position = arc.point(s)
    d1 = dr * e_r + r * w * e_t + h * n
    d2 = 2.0 * dr * w * e_t - r * w * w * e_r
    d3 = -3.0 * dr * w * w * e_r - r * w**3 * e_t
    return position, d1, d2, d3


def _plain_helix_newton(points, seg, s, s0, s1):
    for _ in range(3):
        c, c1, c2, _ = _plain_arc_derivatives(seg, s)
        off = points - c
        slope = -(off * c1).sum(axis=1)
        curve = (c1 * c1).sum(axis=1) - (off * c2).sum(axis=1)
        s = np.clip(s - np.divide(slope, curve, out=np.zeros_like(s), where=curve > 0),
                    s0, s1)
    return s


def test_helix_nearest_takes_the_plain_newton_steps():
    rng = np.random.default_rng(5)
    for k in range(300):
        plane = int(rng.choice([17, 18, 19]))
        arc = _arc(rng.normal(size=3), 10.0 ** rng.uniform(-1, 2), rng.uniform(-3, 3),
                   rng.uniform(-6, 6), rng.normal(0.0, 2.0), plane)
        if k % 4 == 0:  # a spiral: the end radius differs
            arc = Arc(arc.start, arc.end * 1.01, arc.center, plane, arc.sweep, 50.0, 1)
        s0, s1 = sorted(rng.uniform(0.0, arc.length, 2))
        points = arc.point(rng.uniform(s0, s1, 40)) + rng.normal(size=(40, 3)) * 0.01
        s = rng.uniform(s0, s1, 40)
        p, q, _ = arc.axes
        theta0 = math.atan2(arc.start[q] - arc.center[q], arc.start[p] - arc.center[p])
        radii = (arc.start_radius, arc.end_radius)
        got = B._helix_nearest(points, arc, s, s0, s1, theta0, radii)
        want = _plain_helix_newton(points, arc, s, s0, s1)
        assert got.tobytes() == want.tobytes(), k
        assert np.all((s0 <= got) & (got <= s1))
        at = np.concatenate([got, [0.0, arc.length, 2.0 * arc.length]])
        assert B._arc_point(arc, at, theta0, radii).tobytes() == arc.point(at).tobytes()


def _points(rng, count: int) -> np.ndarray:
    """A noisy helix of short chords, with straight stretches and a corner."""
    t = np.cumsum(rng.uniform(0.02, 0.1, count + 1))
    points = np.column_stack([5.0 * np.cos(t / 5.0), 5.0 * np.sin(t / 5.0), 0.05 * t])
    points[count // 2:, 0] += np.linspace(0.0, 3.0, count + 1 - count // 2)
    return points + rng.normal(size=points.shape) * 2e-4


@pytest.mark.parametrize("seed", range(3))
def test_tabled_windows_are_fitted_as_from_their_start_alone(seed):
    rng = np.random.default_rng(seed)
    points = _points(rng, 700)
    runs = arcfit._Runs(points, 0.005)
    wanted = runs.candidates()
    assert len(wanted) > 100
    starts = list(wanted[::7]) + [s for s in range(0, 690, 13) if s not in set(wanted)]
    compared = 0
    for start in starts:
        for plane in runs.stretch:
            top = runs._top(start, runs.count, plane)
            for sizes in ([4], [4, 8], [4, 8, 16, 32], [5, 6, 7]):
                if max(sizes) > top and start in set(wanted):
                    continue  # the search asks for no such window
                if start + max(sizes) > runs.count:
                    continue
                deviation, fit = runs._batch(start, sizes, plane, None)
                if len(sizes) == 3:  # one call: the width of the longest
                    alone = arcfit._Fits(points, np.full(3, start), np.array(sizes), plane, None)
                    want = [(alone.deviation[k], alone.fit(k)) for k in range(3)]
                else:  # the doubling's tables: each size on its own
                    want = []
                    for size in sizes:
                        alone = arcfit._Fits(points, np.array([start]), np.array([size]),
                                             plane, None)
                        want.append((alone.deviation[0], alone.fit(0)))
                for k, (dev, f) in enumerate(want):
                    assert deviation[k].tobytes() == np.float64(dev).tobytes()
                    got = fit(k)
                    assert (got is None) == (f is None)
                    if f is not None:
                        assert got.center.tobytes() == f.center.tobytes()
                        assert (got.sweep, got.radius, got.deviation, got.residual) == \
                            (f.sweep, f.radius, f.deviation, f.residual)
                    compared += 1
    assert compared > 1000


def test_fitted_arcs_and_arc_pieces_keep_their_segment_caps_per_limits():
    arc = arcfit.ArcFit(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.2]), np.zeros(3), 17,
                        math.pi / 2, 50.0, 1, fit_deviation=0.001)
    piece = B._trimmed(arc, 0.1, 0.2)
    assert isinstance(piece, B.ArcPiece)
    assert piece.length == pytest.approx(arc.length - 0.3, rel=1e-12)
    for limits in (Limits(), Limits(accel=50.0, jerk=500.0)):
        for seg in (arc, piece):
            first = seg.caps(limits)
            assert first == segment_caps(seg, limits)
            assert seg.caps(limits) is first  # kept
    assert arc.caps(Limits()).accel != arc.caps(Limits(accel=50.0, jerk=500.0)).accel


def _plain_arc_controls(a, b, d):
    """``_arc_controls`` as it was: the end controls from arrays."""
    def local(seg, s):
        if isinstance(seg, Line):
            zero = np.zeros(3)
            return (seg.point(np.array([s]))[0], (seg.end - seg.start) / seg.length, zero,
                    zero)
        return tuple(x[0] for x in _plain_arc_derivatives(seg, np.array([s])))

    def ends(position, d1, d2, d3, lam):
        p1 = position + lam / 7.0 * d1
        p2 = 2.0 * p1 - position + lam * lam / 42.0 * d2
        p3 = 3.0 * p2 - 3.0 * p1 + position + lam**3 / 210.0 * d3
        return [position, p1, p2, p3]

    lam = 1.75 * d
    head = ends(*local(a, a.length - d), lam)
    tail = ends(*local(b, d), -lam)
    return np.array(head + tail[::-1])


def test_arc_controls_are_those_of_the_vector_formulas():
    rng = np.random.default_rng(13)
    for k in range(300):
        held, seg, d = _random_corner(rng)
        got = B._arc_controls(held, seg, d)
        assert got.shape == (8, 3) and got.dtype == np.float64
        assert got.tobytes() == _plain_arc_controls(held, seg, d).tobytes(), k
        # the curve starts and ends on the pieces it replaces
        assert np.allclose(got[0], held.point(np.array([held.length - d]))[0], atol=1e-9)
        assert np.allclose(got[-1], seg.point(np.array([d]))[0], atol=1e-9)


def test_arc_local_is_arc_derivatives_at_one_point():
    rng = np.random.default_rng(8)
    for k in range(500):
        plane = int(rng.choice([17, 18, 19]))
        arc = _arc(rng.normal(size=3), 10.0 ** rng.uniform(-1, 2), rng.uniform(-3, 3),
                   rng.uniform(-6, 6), rng.choice([0.0, rng.normal(0.0, 2.0)]), plane)
        if k % 4 == 0:  # a spiral
            arc = Arc(arc.start, arc.end * 1.01, arc.center, plane, arc.sweep, 50.0, 1)
        for s in (rng.uniform(0.0, arc.length), 0.0, arc.length, 0.5 * arc.length):
            got = B._arc_local(arc, s)
            want = [x[0] for x in _plain_arc_derivatives(arc, np.array([s]))]
            assert all(g.shape == (3,) and g.tobytes() == x.tobytes()
                       for g, x in zip(got, want)), (k, s)
        # and they are the arc's: unit tangent, and the central differences of the point
        s, h = 0.5 * arc.length, 1e-4 * arc.length
        position, d1, d2, _ = B._arc_local(arc, s)
        near = arc.point(np.array([s - h, s, s + h]))
        assert np.allclose(position, near[1], rtol=0.0, atol=1e-12 * (1.0 + abs(near).max()))
        if k % 4:  # a helix or circle: s is its arc length (a spiral's is nominal)
            assert np.linalg.norm(d1) == pytest.approx(1.0, rel=1e-9)
        assert np.allclose(d1, (near[2] - near[0]) / (2.0 * h), atol=1e-6)
        assert np.allclose(d2, (near[2] - 2.0 * near[1] + near[0]) / h**2,
                           atol=1e-4 * (1.0 + np.linalg.norm(d2)))
