"""The compiled kernel (planner/_kernel.c) against its numpy twins.

Each kernel function follows its twin's formulas in the same order; numpy's sums, matrix
products and transcendental functions round differently, so the two agree to rounding,
not bit for bit. Checked here on seeded random inputs (corners of lines, arcs and
helices, degree-7 curves, windows of vertices on noisy circles and helices, straight
runs, zig-zags and repeated points), on the arcs fitted in whole programs, and on whole
plans of the samples and corpus programs: the same blocks, their times and feeds within
1e-11. The smooth family's feed changes, the trial runs' queue and the curve caps'
bisection are the very floats of their twins, checked bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from gcode.segments import PLANES, Arc, Line
from planner import api, arcfit
from planner import blend as B
from planner import kernel as K
from planner.trajectory import plan_blocks

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_speed_equivalence import _plan_programs, _segments  # noqa: E402

needs_kernel = pytest.mark.skipif(K.kernel is None, reason="the compiled kernel is not built "
                                "here (JOUNCE_KERNEL=numpy, or no C compiler at install)")


def test_the_kernel_is_built_wherever_a_c_compiler_is_there():
    # pyproject.toml builds it as optional: an install without a compiler still works.
    # Where one is there, a kernel missing is a broken build, not a choice.
    if os.environ.get("JOUNCE_KERNEL", "").lower() == "numpy":
        pytest.skip("JOUNCE_KERNEL=numpy")
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler on this machine")
    assert K.name() == "compiled"
    assert Path(K.kernel.__file__).name.startswith("_kernel")


def _arc(rng, start: np.ndarray, helix: bool) -> Arc:
    centre = start + np.r_[rng.uniform(-5.0, 5.0, 2), 0.0]
    sweep = float(rng.uniform(-2.0, 2.0))
    r = math.hypot(*(start - centre)[:2])
    angle = math.atan2(start[1] - centre[1], start[0] - centre[0]) + sweep
    end = np.array([centre[0] + r * math.cos(angle), centre[1] + r * math.sin(angle),
                    start[2] + (float(rng.uniform(-1.0, 1.0)) if helix else 0.0)])
    return Arc(start, end, centre, 17, sweep, 10.0, 1)


def _corner(rng, trial: int):
    """A random corner next to an arc or helix, its blend distance d and tolerance."""
    a = _arc(rng, rng.uniform(-10.0, 10.0, 3), helix=trial % 2 == 0)
    b = Line(a.end, a.end + rng.uniform(-5.0, 5.0, 3), 10.0, 2) if trial % 3 else \
        _arc(rng, a.end, helix=True)
    d = float(rng.uniform(0.01, 0.45)) * min(a.length, b.length)
    return a, b, d, float(10.0 ** rng.uniform(-3.0, -1.0))


@needs_kernel
@pytest.mark.parametrize("seed", range(3))
def test_within_decides_as_numpy_does_on_random_corners_next_to_arcs(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    decided = {True: 0, False: 0}
    for trial in range(400):
        a, b, d, tol = _corner(rng, trial)
        pieces = ((a, a.length - d, a.length), (b, 0.0, d))
        points = B._CHECK_BASIS @ B._arc_controls(a, b, d)
        compiled = B._within(points, pieces, tol)
        with monkeypatch.context() as m:
            m.setattr(B, "kernel", None)
            plain = B._within(points, pieces, tol)
        deviation = B._deviation(points, pieces)
        # the one place the two may part: a deviation at the tolerance to rounding
        if abs(deviation - tol) > 1e-12 * tol:
            assert compiled == plain == (deviation <= tol), (trial, deviation, tol)
        decided[compiled] += 1
    assert decided[True] > 40 and decided[False] > 40  # both answers are exercised


@needs_kernel
def test_within_takes_the_lines_first_and_fails_on_nan():
    line = Line(np.array([0.0, 0.0, 0.0]), np.array([10.0, 0.0, 0.0]), 10.0, 1)
    on = np.array([[1.0, 0.0, 0.0], [2.0, 0.005, 0.0]])
    assert K.kernel.within(on, [K.piece(line, 0.0, 10.0)], 0.01) is True
    # 0.02 off the line: beyond 0.01, within 0.03
    off = np.array([[1.0, 0.0, 0.0], [2.0, 0.02, 0.0]])
    assert K.kernel.within(off, [K.piece(line, 0.0, 10.0)], 0.01) is False
    assert K.kernel.within(off, [K.piece(line, 0.0, 10.0)], 0.03) is True
    # beyond the piece's end the distance is to its end point: (12, 0) is 2 from (10, 0)
    assert K.kernel.within(np.array([[12.0, 0.0, 0.0]]), [K.piece(line, 0.0, 10.0)], 1.9) \
        is False
    assert K.kernel.within(np.array([[12.0, 0.0, 0.0]]), [K.piece(line, 0.0, 10.0)], 2.1) \
        is True
    nan = np.array([[1.0, 0.0, 0.0], [math.nan, 0.0, 0.0]])
    assert K.kernel.within(nan, [K.piece(line, 0.0, 10.0)], 1.0) is False
    assert K.kernel.within(on, [], 1.0) is False  # no piece: as numpy's ``_within``
    with pytest.raises(TypeError, match="contiguous array of 'd'"):
        K.kernel.within(on.astype(np.float32), [K.piece(line, 0.0, 10.0)], 0.01)


@needs_kernel
def test_within_measures_a_helix_as_numpy_does_point_by_point():
    rng = np.random.default_rng(11)
    for trial in range(50):
        arc = _arc(rng, rng.uniform(-10.0, 10.0, 3), helix=True)
        s0, s1 = 0.2 * arc.length, 0.7 * arc.length
        points = arc.point(rng.uniform(0.0, arc.length, 64)) + rng.normal(0.0, 0.05, (64, 3))
        distance = B._distance_to_piece(points, arc, s0, s1)
        for point, near in zip(points, distance):
            # each point is within its distance (to rounding) and not within 0.999 of it
            one = point[None, :]
            assert K.kernel.within(one, [K.piece(arc, s0, s1)], near * (1 + 1e-9) + 1e-15)
            assert not K.kernel.within(one, [K.piece(arc, s0, s1)], near * 0.999)


@pytest.mark.parametrize("seed", range(2))
@needs_kernel
def test_shape_is_numpys_shape_to_rounding_on_random_curves(seed):
    rng = np.random.default_rng(100 + seed)
    for trial in range(200):
        a, b, d, _ = _corner(rng, trial)
        control = B._arc_controls(a, b, d)
        compiled = K.kernel.shape(control)
        plain = tuple(float(x) for x in B._shape(B._derivative_controls(control)))
        assert len(compiled) == 4
        np.testing.assert_allclose(compiled, plain, rtol=1e-12, atol=0.0)
    # a straight curve: no curvature, no third or fourth derivative
    line = np.linspace([0.0, 0.0, 0.0], [7.0, 0.0, 0.0], 8)
    assert K.kernel.shape(line) == (0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="8 points"):
        K.kernel.shape(np.zeros((7, 3)))


_KINDS = ("circle", "helix", "wide", "straight", "zigzag", "repeated", "nan")
_FIELDS = ("deviation", "residual", "sweep", "radius", "cx", "cy")


def _vertices(rng, kind: str, plane: int, count: int) -> tuple[np.ndarray, np.ndarray]:
    """count + 1 vertices (mm) of one kind in ``plane``, somewhere in a 600 mm cube, and a
    centre for the ``centre`` variant (the circle's own where there is one): a noisy
    circle or helix (chords of 0.02-0.25 rad, noise 1e-7 to 1e-3 of the radius), one of
    longer chords whose windows go past half a turn ("wide"), a nearly straight run (a bow
    of at most 1e-4 of its length), a zig-zag, each vertex twice (or all one point), and a
    noisy circle with one NaN coordinate."""
    p, q, n = PLANES[plane]
    j = np.arange(count + 1)
    offset = rng.uniform(-300.0, 300.0, 3)
    centre = offset + rng.normal(0.0, 20.0, 3)
    w = np.zeros(count + 1)
    noise = 0.0
    if kind in ("circle", "helix", "wide", "nan"):
        r = 10.0 ** rng.uniform(-0.5, 2.0)
        step = rng.uniform(0.1, 0.25) if kind == "wide" else rng.uniform(0.02, 0.25)
        step *= rng.choice([-1.0, 1.0])
        angle = rng.uniform(-math.pi, math.pi) + step * j
        angle += rng.normal(0.0, 0.05 * abs(step), count + 1)
        u, v = r * np.cos(angle), r * np.sin(angle)
        if kind == "helix":
            w = rng.uniform(-0.5, 0.5) * r * step * j
        noise = r * 10.0 ** rng.uniform(-7.0, -3.0)
        centre = offset.copy()
    elif kind == "straight":
        length = rng.uniform(0.05, 2.0)
        u = length * j
        v = rng.uniform(-1e-4, 1e-4) * length * count * 4.0 * (j / count) * (1.0 - j / count)
        w = rng.uniform(-0.1, 0.1) * j
        noise = 10.0 ** rng.uniform(-8.0, -5.0)
    elif kind == "zigzag":
        spacing = rng.uniform(0.05, 1.0)
        u = spacing * j
        v = spacing * rng.uniform(0.5, 3.0) * (-1.0) ** j
    else:  # repeated
        walk = rng.uniform(-1.0, 1.0, (count + 1, 2)).cumsum(0)
        index = j // 2 if rng.random() < 0.7 else np.zeros(count + 1, dtype=int)
        u, v = walk[index, 0], walk[index, 1]
    points = np.zeros((count + 1, 3))
    points[:, p], points[:, q], points[:, n] = u, v, w
    points += offset + rng.normal(0.0, 1.0, points.shape) * noise
    if kind == "nan":
        points[rng.integers(1, count), rng.integers(0, 3)] = math.nan
    return points, centre


def _windows(rng, kind: str, count: int) -> tuple[np.ndarray, np.ndarray]:
    # one window per call where a vertex is NaN: numpy's windows read the vertices past
    # their ends (masked, but 0 * NaN is NaN), the kernel's do not
    number = 1 if kind == "nan" else int(rng.integers(1, 12))
    least = {"wide": 8, "zigzag": 3}.get(kind, 1)
    sizes = rng.integers(least, count + 1, number)
    starts = np.array([rng.integers(0, count - size + 1) for size in sizes])
    return starts, sizes


def _assert_fits_agree(compiled, plain, points, starts, sizes, plane) -> int:
    """The kernel's ``_Fits`` against numpy's, window by window; the windows that fit."""
    p, q, _ = PLANES[plane]
    ok = np.isfinite(plain.deviation)
    assert np.array_equal(np.isfinite(compiled.deviation), ok)  # no window of these seeds
    assert np.all(compiled.deviation[~ok] == np.inf)  # lies at a bound to rounding
    for name in _FIELDS:
        got, want = getattr(compiled, name), getattr(plain, name)
        assert np.array_equal(np.isnan(got), np.isnan(want)), name
    # Rounding: the sums run in another order (numpy's over the longest window, pairwise)
    # and numpy's arctan2 and power are not libm's, each an ulp or so of the coordinates:
    # 1e-14 of x, the largest coordinate or radius. The centre on the bisector is a ratio
    # of sums whose part that matters is the sagitta, span^2 / (8 r): its rounding grows
    # by (r / span)^2 (the nearly straight runs), the sweep's (span / r) with it.
    x = np.array([np.nanmax(np.abs(points[s:s + z + 1])) for s, z in zip(starts, sizes)])
    x = x + np.abs(plain.radius)
    chord = points[starts + sizes] - points[starts]
    grow = (plain.radius / np.hypot(chord[:, p], chord[:, q])) ** 2
    atol = {"deviation": 1e-14 * x, "residual": 1e-14 * x, "radius": 1e-14 * x * grow,
            "cx": 1e-14 * x * grow, "cy": 1e-14 * x * grow,
            "sweep": 1e-14 * x / plain.radius * grow * np.abs(plain.sweep)}
    # Where no arc fits, only the deviation (inf) counts: the sweep there can sum steps
    # at a half turn (wrapped either way by an ulp) and the shares a sweep near 0.
    for name in _FIELDS:
        got, want = getattr(compiled, name)[ok], getattr(plain, name)[ok]
        assert np.all(np.abs(got - want) <= 1e-12 * np.abs(want) + atol[name][ok]), name
    for k in range(len(sizes)):
        a, b = compiled.fit(k), plain.fit(k)
        assert (a is None) == (b is None)
        if b is not None:
            assert np.all(np.abs(a.center - b.center) <= 1e-12 * np.abs(b.center) + atol["cx"][k])
            assert abs(a.radius - b.radius) <= 1e-12 * b.radius + atol["radius"][k]
            assert abs(a.sweep - b.sweep) <= 1e-12 * abs(b.sweep) + atol["sweep"][k]
            assert abs(a.deviation - b.deviation) <= 1e-12 * b.deviation + atol["deviation"][k]
            assert abs(a.residual - b.residual) <= 1e-12 * b.residual + atol["residual"][k]
    return int(ok.sum())


@pytest.mark.parametrize("seed", range(3))
@needs_kernel
def test_fit_windows_is_numpys_fits_to_rounding_on_random_windows(seed, monkeypatch):
    rng = np.random.default_rng(200 + seed)
    windows = {kind: 0 for kind in _KINDS}
    fitting = dict(windows)
    past_half = 0  # windows whose sweep exceeds MAX_SWEEP
    for trial in range(700):
        kind, plane = _KINDS[trial % len(_KINDS)], (17, 18, 19)[trial % 3]
        count = int(rng.integers(8, 80))
        points, centre = _vertices(rng, kind, plane, count)
        starts, sizes = _windows(rng, kind, count)
        if trial % 4 == 0:  # leaving along the tangent of a circle about ``centre``
            starts[:] = 0
        else:
            centre = None
        compiled = arcfit._Fits(points, starts, sizes, plane, centre)
        with monkeypatch.context() as m:
            m.setattr(arcfit, "kernel", None)
            plain = arcfit._Fits(points, starts, sizes, plane, centre)
        assert compiled.start.shape == plain.start.shape == (len(sizes), 3)
        fitting[kind] += _assert_fits_agree(compiled, plain, points, starts, sizes, plane)
        windows[kind] += len(sizes)
        beyond = np.abs(plain.sweep) > arcfit.MAX_SWEEP
        assert np.all(compiled.deviation[beyond] == np.inf)
        past_half += int(beyond.sum())
    # both answers exercised: circles and helices mostly fit; zig-zags of 3 chords and
    # more mostly go back and forth about the centre (some, seen from far off, go one
    # way); repeated vertices (a zero step, or no chord) never fit
    for kind in ("circle", "helix"):
        assert 0.5 * windows[kind] < fitting[kind] < windows[kind], kind
    assert 0 < fitting["wide"] < windows["wide"] and past_half > 100
    assert 0 < fitting["straight"] < windows["straight"]  # past MAX_RADIUS or not
    assert 0 < fitting["zigzag"] < 0.3 * windows["zigzag"]
    assert fitting["repeated"] == 0 and windows["repeated"] > 100
    assert fitting["nan"] < windows["nan"]


@needs_kernel
def test_fit_windows_fits_each_window_from_its_own_vertices_alone():
    # numpy's sums run over the longest window of a call (``_Runs._tabled`` keeps its
    # tables per sizes for that); the kernel's numbers for a window are its own
    rng = np.random.default_rng(7)
    points, centre = _vertices(rng, "helix", 18, 90)
    sizes = np.array([4, 9, 60, 17, 5])
    starts = np.array([0, 3, 10, 40, 80])
    for c in (None, centre):
        together = arcfit._Fits(points, starts, sizes, 18, c)
        for k in range(len(sizes)):
            alone = arcfit._Fits(points, starts[k:k + 1], sizes[k:k + 1], 18, c)
            for name in _FIELDS:
                assert getattr(alone, name)[0].tobytes() == getattr(together, name)[k].tobytes()
    assert np.isfinite(together.deviation).sum() >= 3


@needs_kernel
def test_fit_windows_takes_a_circle_exactly_and_refuses_bad_arrays(monkeypatch):
    # 9 vertices on the circle of radius 2 about (1, -1) in G17, from angle 0.3 by 0.1 rad
    # steps, z rising 0.01 a chord: sweep 0.8, eps 0 (a helix on its own line), and
    # the chord bound r (1 - cos h) + r h^3 / 12 at h = 0.05
    angle = 0.3 + 0.1 * np.arange(9)
    points = np.column_stack([1.0 + 2.0 * np.cos(angle), -1.0 + 2.0 * np.sin(angle),
                              0.01 * np.arange(9)])
    out = np.empty((6, 1))
    args = (0, 1, 2, None, arcfit.MAX_TURN, arcfit.MAX_SWEEP, arcfit.MAX_RADIUS, out)
    assert K.kernel.fit_windows(points, np.array([0]), np.array([8]), *args) is None
    deviation, residual, sweep, radius, cx, cy = out[:, 0]
    assert sweep == pytest.approx(0.8, rel=1e-13)
    assert (radius, cx, cy) == pytest.approx((2.0, 1.0, -1.0), rel=1e-13, abs=1e-13)
    assert residual < 1e-14
    h = 0.05
    assert deviation == pytest.approx(2.0 * (1.0 - math.cos(h)) + 2.0 * h**3 / 12.0, rel=1e-9)
    # a bound lower than the chord's turn: no arc
    K.kernel.fit_windows(points, np.array([0]), np.array([8]), 0, 1, 2, None, 0.09,
                         arcfit.MAX_SWEEP, arcfit.MAX_RADIUS, out)
    assert out[0, 0] == math.inf and out[2, 0] == pytest.approx(0.8, rel=1e-13)
    # past the last vertex a window repeats it, as numpy's clipped index does
    for c in (None, points[0] + np.array([-1.0, 1.0, 0.0])):
        compiled = arcfit._Fits(points, np.array([4, 0]), np.array([8, 8]), 17, c)
        monkeypatch.setattr(arcfit, "kernel", None)
        plain = arcfit._Fits(points, np.array([4, 0]), np.array([8, 8]), 17, c)
        monkeypatch.undo()
        for name in _FIELDS:
            np.testing.assert_allclose(getattr(compiled, name), getattr(plain, name),
                                       rtol=1e-12, atol=1e-14)
    with pytest.raises(ValueError, match="starts: vertex indices"):
        K.kernel.fit_windows(points, np.array([9]), np.array([1]), *args)
    with pytest.raises(ValueError, match="sizes: chords"):
        K.kernel.fit_windows(points, np.array([0]), np.array([-1]), *args)
    with pytest.raises(ValueError, match="one size for each start"):
        K.kernel.fit_windows(points, np.array([0, 1]), np.array([4]), *args)
    with pytest.raises(ValueError, match=r"out: \(6, K\)"):
        K.kernel.fit_windows(points, np.array([0, 1]), np.array([4, 4]), *args)
    with pytest.raises(TypeError, match=r"starts: expected a contiguous array of 'lq' \(int64\)"):
        K.kernel.fit_windows(points, np.array([0], dtype=np.int32), np.array([8]), *args)
    with pytest.raises(TypeError, match="points: expected a contiguous array of 'd'"):
        K.kernel.fit_windows(points.astype(np.float32), np.array([0]), np.array([8]), *args)
    with pytest.raises(ValueError, match="axes are 0, 1 or 2"):
        K.kernel.fit_windows(points, np.array([0]), np.array([8]), 0, 3, 2, *args[3:])


def _screen_twins(points, plane, limit):
    p, q, n = PLANES[plane]
    compiled = np.frombuffer(K.kernel.screen(np.ascontiguousarray(points), p, q, n, limit),
                             dtype=bool)
    planar, length, normal = arcfit._screen_values(points, plane)
    return compiled, (planar <= limit) & (length > 0.0) & (normal <= limit)


@needs_kernel
def test_the_screen_is_numpys_bit_for_bit():
    # the same floats: every window passes or fails alike at its own two values (the
    # nearer of circle and line, the normal's distance from linear) as the limit, and
    # one ulp either side of them, on noisy circles and helices, random walks, straight
    # runs with repeated and zero points, and rounded zig-zags, in the three planes
    rng = np.random.default_rng(2100)
    compared = 0
    for trial in range(1500):
        kind = trial % 4
        if kind == 0:
            t = rng.uniform(0.0, 1.0, 5).cumsum()
            r = 10.0 ** rng.uniform(-1.0, 3.0)
            pts = np.column_stack([r * np.cos(t / r), r * np.sin(t / r), 0.01 * t])
            pts += rng.normal(size=(5, 3)) * 10.0 ** rng.uniform(-7.0, -3.0)
        elif kind == 1:
            pts = np.cumsum(rng.normal(size=(5, 3)) * 0.05, 0) + 100.0
        elif kind == 2:
            pts = np.outer(np.arange(5) * 0.01, rng.normal(size=3))
            pts[rng.integers(0, 5, 2)] = 0.0
        else:
            pts = np.round(rng.normal(size=(5, 3)) * 3.0, 1)
            pts[1] = pts[0]
        for plane in (17, 18, 19):
            planar, _, normal = arcfit._screen_values(pts, plane)
            for v in (planar[0], normal[0]):
                for limit in (v, np.nextafter(v, -np.inf), np.nextafter(v, np.inf)):
                    compiled, plain = _screen_twins(pts, plane, float(limit))
                    assert compiled.tolist() == plain.tolist(), (trial, plane, limit)
                    compared += 1
    assert compared == 1500 * 3 * 6
    # long runs: a tessellated arc with noise and a random walk, at a few limits
    t = np.cumsum(rng.uniform(0.001, 0.2, 3000))
    arc = np.column_stack([50.0 * np.cos(t / 50.0), 50.0 * np.sin(t / 50.0), 1e-3 * t])
    walk = np.cumsum(rng.normal(size=(3000, 3)) * 0.05, 0)
    noisy = arc + rng.normal(size=arc.shape) * 1e-4
    for pts in (noisy, walk):
        for limit in (0.0, 1e-4, 5e-3 * math.sqrt(5.0), 0.05, math.inf):
            compiled, plain = _screen_twins(pts, 17, limit)
            assert compiled.tolist() == plain.tolist()
    passing = _screen_twins(noisy, 17, 1e-4)[0].sum()
    assert 0 < passing < len(arc) - 4 and _screen_twins(arc, 17, 1e-6)[0].all()
    with pytest.raises(ValueError, match=r"points are \(N, 3\), N > 4"):
        K.kernel.screen(np.zeros((4, 3)), 0, 1, 2, 1.0)
    with pytest.raises(ValueError, match="axes are 0, 1 or 2"):
        K.kernel.screen(np.zeros((6, 3)), 0, 3, 2, 1.0)


@pytest.mark.parametrize("path", _plan_programs(), ids=lambda p: p.name)
@needs_kernel
def test_arcs_fitted_with_the_kernel_are_numpys_to_rounding(path, monkeypatch):
    machine = api.machine(None)
    segments = _segments(path)
    tol = machine.planning()["blend_tol"]
    compiled = list(arcfit.fit_arcs(segments, tol, machine.limits))
    with monkeypatch.context() as m:
        m.setattr(arcfit, "kernel", None)
        plain = list(arcfit.fit_arcs(segments, tol, machine.limits))
    assert [(type(x), x.line) for x in compiled] == [(type(y), y.line) for y in plain]
    for x, y in zip(compiled, plain):
        if isinstance(y, arcfit.ArcFit):
            scale = float(np.abs(y.start).max()) + y.start_radius
            assert x.start.tobytes() == y.start.tobytes() and x.end.tobytes() == y.end.tobytes()
            np.testing.assert_allclose(x.center, y.center, rtol=0.0, atol=1e-13 * scale)
            assert x.sweep == pytest.approx(y.sweep, rel=1e-12, abs=1e-14)
            assert x.fit_deviation == pytest.approx(y.fit_deviation, rel=1e-11)


def _blocks(segments, limits, planning):
    return [(b.start, b.duration, b.v0, b.v1, len(b.segments), b.caps)
            for b in plan_blocks(segments, limits, "smooth", **planning)]


# 3D_Chips.ngc parted here (333 blocks and 63.384 s against 334 and 63.321 s) while a
# blend and what it leaves of a fitted arc joined into one run only where their curvature
# jump was exactly zero, which with one path's arcs it was and with the other's it was
# 8e-18 /mm: ``planner.junction.SAME_CURVATURE`` now reads a jump of rounding size as none.
@pytest.mark.parametrize("path", _plan_programs(), ids=lambda p: p.name)
@needs_kernel
def test_plans_with_the_kernel_are_numpys_plans_to_rounding(path, monkeypatch):
    machine = api.machine(None)
    segments = _segments(path)
    compiled = _blocks(segments, machine.limits, machine.planning())
    with monkeypatch.context() as m:
        m.setattr(B, "kernel", None)
        m.setattr(arcfit, "kernel", None)
        plain = _blocks(segments, machine.limits, machine.planning())
    assert len(compiled) == len(plain) > 0
    # 1e-11: a fitted arc's deviation (to about 4e-13, the blend's tolerance is what it
    # leaves) moves the blend next to it, and its caps, by several times that
    for x, y in zip(compiled, plain):
        assert x[4] == y[4]  # the same segments in each block
        np.testing.assert_allclose(x[:4], y[:4], rtol=1e-11, atol=1e-12)
        assert (x[5] is None) == (y[5] is None)  # a dwell has no caps
        if x[5] is not None:
            np.testing.assert_allclose([x[5].feed, x[5].accel, x[5].jerk, x[5].snap],
                                       [y[5].feed, y[5].accel, y[5].jerk, y[5].snap],
                                       rtol=1e-11)


def _limits(rng):
    """Random smooth-family limits: J^2/S below A and above it (the jerk limit never
    reached), feeds from slow to fast."""
    A = 10.0 ** rng.uniform(1.0, 4.0)
    J = 10.0 ** rng.uniform(2.0, 6.0)
    S = 10.0 ** rng.uniform(3.0, 8.0)
    return A, J, S, 10.0 ** rng.uniform(0.0, 3.0)


def _python(monkeypatch):
    """The Python code of planner.transition and planner.smooth, the kernel aside."""
    from planner import smooth, transition

    monkeypatch.setattr(transition, "_kernel", None)
    monkeypatch.setattr(smooth, "kernel", None)
    transition.reach_excess.cache_clear()


@needs_kernel
@pytest.mark.parametrize("seed", range(4))
def test_reach_solve_and_duration_are_the_python_codes_floats_bit_for_bit(seed, monkeypatch):
    from planner import smooth, transition
    from planner.profile import InfeasibleProfile

    rng = np.random.default_rng(200 + seed)
    cases = []
    for _ in range(1500):
        A, J, S, vmax = _limits(rng)
        length = 10.0 ** rng.uniform(-5.0, 2.0)
        v0 = float(rng.choice([0.0, vmax, rng.uniform(0.0, vmax)]))
        model = transition.feed_change(3, A, J, S)
        top = transition.reach(model, length, v0, vmax)
        # the end feed: at rest, at the limit, anywhere, at the reach itself (the
        # feasibility boundary) and just beyond it (infeasible)
        v1 = float(rng.choice([0.0, vmax, rng.uniform(0.0, vmax), top, top * (1 + 1e-9)]))
        cases.append((A, J, S, vmax, length, v0, min(v1, vmax * (1 + 2e-12))))
    compiled = []
    for A, J, S, vmax, length, v0, v1 in cases:
        model = transition.feed_change(3, A, J, S)
        compiled.append((K.kernel.reach3(A, J, S, length, v0, vmax),
                         K.kernel.solve3(A, J, S, length, v0, v1, vmax),
                         K.kernel.duration3(A, J, S, length, v0, v1, vmax)))
    _python(monkeypatch)
    kinds = set()
    for (A, J, S, vmax, length, v0, v1), (reach, solved, duration) in zip(cases, compiled):
        model = transition.feed_change(3, A, J, S)
        assert reach.hex() == transition.reach(model, length, v0, vmax).hex()
        try:
            plain = transition._solve(model, smooth._rest_peak, length, v0, v1,
                                      (vmax, A, J, S))
        except InfeasibleProfile:
            assert solved is None and duration is None
            kinds.add("infeasible")
            continue
        assert solved is not None
        assert [x.hex() for x in solved[:6]] == [x.hex() for x in plain[:6]]
        assert solved[6] is plain[6]
        assert duration.hex() == smooth.duration(length, v0, v1, vmax, A, J, S).hex()
        kinds.add(("feed" if plain[6] else "peak", v0 == 0.0 and v1 == 0.0,
                   model.jerk_accel < A))
    # every kind of block was met: infeasible, feed reached or not, from rest to rest or
    # not, with the jerk limit reachable or not
    assert "infeasible" in kinds and len(kinds) >= 8, kinds


@needs_kernel
def test_the_kernel_gives_none_where_python_raises_and_python_keeps_its_errors():
    from planner import smooth
    from planner.profile import InfeasibleProfile

    A, J, S = 1000.0, 1e5, 1e7
    assert K.kernel.solve3(A, J, S, -1.0, 0.0, 0.0, 100.0) is None
    assert K.kernel.solve3(A, J, S, 1.0, 0.0, 0.0, math.inf) is None
    assert K.kernel.duration3(A, J, S, 1.0, 101.0, 0.0, 100.0) is None
    # within 1e-12 of the feed limit: clamped to it
    solved = K.kernel.solve3(A, J, S, 10.0, 100.0 * (1 + 1e-13), 0.0, 100.0)
    assert solved[0] == 100.0
    # 1 mm cannot take 100 mm/s to rest: InfeasibleProfile, with the Python message
    assert K.kernel.duration3(A, J, S, 1.0, 100.0, 0.0, 100.0) is None
    with pytest.raises(InfeasibleProfile, match="too short to change feed from 100 to 0"):
        smooth.duration(1.0, 100.0, 0.0, 100.0, A, J, S)
    with pytest.raises(ValueError, match="length must be finite"):
        smooth.duration(-1.0, 0.0, 0.0, 100.0, A, J, S)


def _caps_hex(caps) -> list[str]:
    """A ``Caps``' four floats, bit for bit."""
    return [x.hex() for x in (caps.feed, caps.accel, caps.jerk, caps.snap)]


@needs_kernel
@pytest.mark.parametrize("seed", range(3))
def test_curve_caps_are_the_python_codes_caps_bit_for_bit(seed, monkeypatch):
    from planner import caps as C
    from planner.limits import AxisLimits, Limits

    rng = np.random.default_rng(300 + seed)
    axes = tuple(AxisLimits(velocity=float(rng.uniform(50.0, 500.0)),
                            acceleration=float(rng.uniform(500.0, 5000.0)),
                            jerk=float(rng.uniform(5e4, 5e5)), snap=float(rng.uniform(1e6, 1e8)))
                 for _ in range(3))
    machines = [Limits(), Limits(axes=axes)]
    cases, binding = [], 0
    for _ in range(600):
        limits = machines[int(rng.integers(2))]
        k = float(10.0 ** rng.uniform(-3.0, 2.0))
        k_s = float(10.0 ** rng.uniform(-4.0, 3.0)) * float(rng.integers(2))
        m4 = float(10.0 ** rng.uniform(-4.0, 5.0)) * float(rng.integers(2))
        feed = float(10.0 ** rng.uniform(0.0, 3.0))
        share_a, share_j = float(rng.uniform(0.05, 1.0)), float(rng.uniform(0.05, 1.0))
        cases.append((feed, k, k_s, limits, share_a, share_j, None, m4))
    compiled = [C.curve_caps(*case) for case in cases]
    monkeypatch.setattr(C, "kernel", None)
    for case, caps in zip(cases, compiled):
        plain = C.curve_caps(*case)
        assert _caps_hex(caps) == _caps_hex(plain), case
        binding += plain.feed < min(case[0], case[3].feed)
    assert binding > 100  # most cases bisect below the feed, not at it
    with pytest.raises(TypeError, match="tuple of 14"):
        K.kernel.varying_caps(1.0, [(1.0, 2.0)])
    with pytest.raises(TypeError, match="a tuple of 7"):
        K.kernel.varying_caps(1.0, [(1.0,) * 13 + ((1.0,) * 6,)])


@needs_kernel
@pytest.mark.parametrize("path", [p for p in _plan_programs() if p.name in (
    "part.ngc", "3D_Chips.ngc", "trochoidal.ngc", "tiger.nc", "tangent_helix.ngc")],
    ids=lambda p: p.name)
def test_every_trial_run_of_corner_blending_takes_the_python_codes_time(path, monkeypatch):
    # each ``_local_time`` of the plan, run three ways: the kernel's runs, junctions,
    # passes and durations (``trial_runs``), the kernel's passes and durations over the
    # Python code's runs (``rest_to_rest3``), and the Python code alone (``rest_to_rest``
    # and ``_duration``), bit for bit
    from planner import lookahead as L

    machine = api.machine(None)
    plain_time = B._local_time
    runs = []
    whole = []  # the runs trial_runs took on its own (not left to the Python code)
    pieces_of = L._trial_pieces

    def both(segments, limits, period, family):
        compiled = plain_time(segments, limits, period, family)
        pieces = pieces_of(segments, limits)
        if pieces is not None:
            whole.append(K.kernel.trial_runs(pieces, limits.accel, limits.jerk, limits.snap,
                                             period) is not None)
        with monkeypatch.context() as m:
            m.setattr(L, "_trial_pieces", lambda *args: None)
            queue_only = plain_time(segments, limits, period, family)
        with monkeypatch.context() as m:
            m.setattr(L, "kernel", None)
            plain = plain_time(segments, limits, period, family)
        runs.append((len(segments), compiled.hex(), queue_only.hex(), plain.hex()))
        return compiled

    monkeypatch.setattr(B, "_local_time", both)
    # line corners too (``line_corner``'s own test checks the kernel's runs of them)
    monkeypatch.setattr(B, "_line_corner_times", lambda *args: None)
    for _ in plan_blocks(_segments(path), machine.limits, "smooth", **machine.planning()):
        pass
    assert runs, "no trial runs"
    assert all(c == q == p for _, c, q, p in runs), [r for r in runs if not r[1] == r[2] == r[3]][:3]
    assert sum(whole) > 0.9 * len(runs)  # nearly all of them whole in the kernel
    assert L.rest_to_rest_time(
        [Line(np.zeros(3), np.array([10.0, 0.0, 0.0]), 100.0, 1)], machine.limits,
        0.001) == plain_time([Line(np.zeros(3), np.array([10.0, 0.0, 0.0]), 100.0, 1)],
                             machine.limits, 0.001, "smooth")


@needs_kernel
@pytest.mark.parametrize("seed", range(3))
def test_the_kernels_queue_is_the_python_queue_on_random_runs(seed):
    # random runs (NURBS-piece runs and rest snaps included, which trial runs never
    # have): the Python queue's passes and ``profile_duration`` summed, bit for bit
    from planner import lookahead as L
    from planner import profile_duration
    from planner.caps import Caps

    rng = np.random.default_rng(400 + seed)
    kinds = set()
    for _ in range(300):
        runs = []
        for i in range(int(rng.integers(1, 7))):
            A, J, S, feed = _limits(rng)
            caps = Caps(feed, A, J, S)
            unit = L.Unit(None, None, caps, junction=0.0 if i == 0 else float(
                rng.choice([0.0, feed * rng.uniform(0.0, 1.0), feed])),
                length=float(10.0 ** rng.uniform(-3.0, 2.0)), on_curve=bool(rng.integers(2)),
                rest_snap=float(S * rng.uniform(1.0, 2.0)) if rng.integers(2) else None)
            runs.append(unit)
        compiled = K.kernel.rest_to_rest3([
            (u.length, u.caps.feed, u.caps.accel, u.caps.jerk, u.caps.snap, u.junction,
             1.0 if u.on_curve else 0.0, -1.0 if u.rest_snap is None else u.rest_snap)
            for u in runs])
        queue = L._Queue("smooth")
        queue.units.extend(runs)
        total = 0.0
        for unit, v0, v1 in queue.finish():
            c = unit.caps
            total += profile_duration("smooth", unit.length, v0, v1, c.feed, c.accel,
                                      c.jerk, c.snap)
            kinds.add(("curve" if unit.on_curve else "run", v0 > 0.0, v1 > 0.0))
        assert compiled.hex() == total.hex()
    assert len(kinds) >= 7, kinds
    # caps that planner.reach refuses: left to the Python code, which raises
    assert K.kernel.rest_to_rest3([(1.0, 10.0, 0.0, 1e5, 1e7, 0.0, 0.0, -1.0)]) is None


@needs_kernel
def test_chord_deviation_is_numpys_to_rounding_on_random_chains():
    rng = np.random.default_rng(500)
    points = np.empty((B.MAX_MERGE + 1, 3))
    for _ in range(2000):
        count = int(rng.integers(2, B.MAX_MERGE + 1))
        start = rng.uniform(-100.0, 100.0, 3)
        direction = rng.normal(size=3)
        along = np.sort(rng.uniform(0.0, rng.uniform(0.01, 10.0), count))
        noise = rng.normal(0.0, 10.0 ** rng.uniform(-5.0, -1.0), (count, 3))
        points[:count] = start + along[:, None] * direction + noise
        end = points[count - 1] + rng.normal(0.0, 0.01, 3)
        compiled = K.kernel.chord_deviation(points, count, end)
        plain = B._chord_deviation(points, count, end)
        # the offsets are differences of coordinates of up to 100 mm: each way rounds
        # them to about 1e-14 mm
        assert compiled == pytest.approx(plain, rel=1e-12, abs=1e-12)
    # a chain back to its start keeps its loop; a NaN is no deviation within any tolerance
    points[:3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    assert K.kernel.chord_deviation(points, 3, np.zeros(3)) == math.inf
    points[1] = [math.nan, 0.0, 0.0]
    assert math.isnan(K.kernel.chord_deviation(points, 3, np.array([2.0, 0.0, 0.0])))
    with pytest.raises(ValueError, match="count beyond the points"):
        K.kernel.chord_deviation(points, 100, np.zeros(3))


def _numpy_arc_table(blend: B.Blend, monkeypatch) -> tuple:
    monkeypatch.setattr(B, "kernel", None)
    blend._table = blend._rows = None
    table = blend._arc_table()
    monkeypatch.undo()
    return table


@needs_kernel
def test_arc_table_is_numpys_to_rounding_on_random_blends(monkeypatch):
    rng = np.random.default_rng(600)
    for trial in range(400):
        a, b, d, _ = _corner(rng, trial)
        control = B._arc_controls(a, b, d)
        blend = B.Blend(control, a.end, (np.zeros(3),) * 4, (), 10.0, 1,
                        shape=B._curve_shape(control))
        compiled = blend._arc_table()
        plain = _numpy_arc_table(blend, monkeypatch)
        for got, want in zip(compiled, plain):
            assert got.shape == (B._TABLE + 1,)
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())
        # s runs from 0 to the length (to an ulp or two, as numpy's), rising
        assert compiled[0][0] == 0.0 and compiled[0][-1] == pytest.approx(blend.length, rel=5e-16)
        assert (np.diff(compiled[0]) > 0.0).all() and (compiled[1] > 0.0).all()
    # a curve that stands still at an end: ds/du = 0 there, d2s/du2 taken as 0
    control = np.zeros((8, 3))
    control[2:, 0] = np.arange(1.0, 7.0)
    blend = B.Blend(control, control[3], (np.zeros(3),) * 4, (), 10.0, 1, shape=(1, 1, 1, 1))
    grid, slope, bend = blend._arc_table()
    assert slope[0] == 0.0 and bend[0] == 0.0 and slope[-1] > 0.0
    np.testing.assert_allclose(grid, _numpy_arc_table(blend, monkeypatch)[0], rtol=1e-13)
    # control points that are not C-contiguous (a transposed copy) give the same table
    strided = B.Blend(np.asfortranarray(control), control[3], (np.zeros(3),) * 4, (), 10.0, 1,
                      shape=(1, 1, 1, 1))
    assert not strided.control.flags["C_CONTIGUOUS"]
    assert all(np.array_equal(a, b) for a, b in zip(strided._arc_table(), (grid, slope, bend)))
    assert np.array_equal(strided.point(np.array([0.5])), blend.point(np.array([0.5])))
    with pytest.raises(ValueError, match=r"expected control \(8, 3\) and out \(3, 129\)"):
        K.kernel.arc_table(np.zeros((7, 3)), 1.0, np.empty((3, 129)))
    with pytest.raises(TypeError, match="contiguous array of 'd'"):
        K.kernel.arc_table(control, 1.0, np.empty((3, 129), dtype=np.float32))


@needs_kernel
@pytest.mark.parametrize("seed", range(3))
def test_helix_caps_are_the_python_codes_caps_bit_for_bit(seed, monkeypatch):
    from planner import caps as C

    rng = np.random.default_rng(700 + seed)
    cases, binding, kinds = [], 0, set()
    for trial in range(1500):
        feed = float(10.0 ** rng.uniform(-1.0, 3.5))
        k = float(10.0 ** rng.uniform(-4.0, 2.5))
        t = float(10.0 ** rng.uniform(-4.0, 2.0)) * float(rng.integers(2))
        A = float(10.0 ** rng.uniform(1.0, 5.0))
        J = float(10.0 ** rng.uniform(3.0, 8.0)) if trial % 7 else math.inf
        S = float(10.0 ** rng.uniform(5.0, 11.0)) if trial % 5 else math.inf
        cases.append((feed, k, t, A, J, S))
    # a helix whose jerk room squares a coupling that glibc's pow (Python's ``**``) rounds
    # an ulp away from the product, which the kernel once computed instead
    cases.append(tuple(float.fromhex(x) for x in (
        "0x1.2bdbdd1d9f636p+6", "0x1.6dd3583407029p+4", "0x1.7e0335eb39e9cp+6",
        "0x1.47e6222e5c59fp+12", "0x1.06ef67bc14ec5p+15", "0x1.20d72c55fb395p+29")))
    compiled = [C._path_caps(*case) for case in cases]
    monkeypatch.setattr(C, "kernel", None)
    for case, caps in zip(cases, compiled):
        plain = C._path_caps(*case)
        assert _caps_hex(caps) == _caps_hex(plain), case
        binding += plain.feed < case[0]
        kinds.add((math.isfinite(case[4]), math.isfinite(case[5]), plain.feed < case[0]))
    assert binding > 300  # the bisection ran in many cases, not only the feed itself
    assert len(kinds) == 8  # finite and infinite jerk and snap, bisected and not
    # the arcs of a program take them: caps of a fitted arc with and without the kernel
    arc = Arc(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.5]), np.zeros(3), 17,
              math.pi / 2, 200.0, 1)
    plain = C.segment_caps(arc, api.machine().limits)
    monkeypatch.undo()
    assert C.segment_caps(arc, api.machine().limits) == plain
    with pytest.raises(TypeError, match=r"helix_caps\(feed, k, t"):
        K.kernel.helix_caps(1.0, 2.0)


def _random_chain(rng, count: int) -> list:
    """Lines turning by small angles or none (runs that join, with kicks, or not, and that
    go on straight), some with another feed, arcs of either sense, arcs going on from an
    arc with nearly its curvature, and line blends between the lines of a corner."""
    out, point = [], np.zeros(3)
    direction = np.array([1.0, 0.0, 0.0])
    feed = float(rng.uniform(20.0, 200.0))
    while len(out) < count:
        kind = rng.integers(6)
        angle = float(10.0 ** rng.uniform(-15.0, -1.0)) * float(rng.choice([-1.0, 0.0, 1.0]))
        c, s = math.cos(angle), math.sin(angle)
        turned = np.array([c * direction[0] - s * direction[1],
                           s * direction[0] + c * direction[1], 0.0])
        length = float(10.0 ** rng.uniform(-2.0, 1.0))
        if rng.random() < 0.2:
            feed = float(rng.uniform(20.0, 200.0))
        if kind == 0 or kind == 5 and out and isinstance(out[-1], Arc):
            # an arc leaving along the direction; after an arc (kind 5), one of the same
            # sense and nearly its radius
            r = float(10.0 ** rng.uniform(-0.5, 1.5))
            sense = float(rng.choice([-1.0, 1.0]))
            if kind == 5:
                r = out[-1].start_radius * (1.0 + float(10.0 ** rng.uniform(-13.0, -2.0)))
                sense = 1.0 if out[-1].sweep > 0.0 else -1.0
            normal = np.array([-direction[1], direction[0], 0.0]) * sense
            centre = point + r * normal
            sweep = sense * float(rng.uniform(0.05, 1.5))
            a0 = math.atan2(point[1] - centre[1], point[0] - centre[0])
            end = centre + r * np.array([math.cos(a0 + sweep), math.sin(a0 + sweep), 0.0])
            out.append(Arc(point.copy(), end, centre, 17, sweep, feed, len(out)))
            turned = np.array([-math.sin(a0 + sweep), math.cos(a0 + sweep), 0.0]) * sense
            point = end
        elif kind == 1 and out and isinstance(out[-1], Line) and out[-1].length > 0.2:
            # a corner of 5-60 degrees blended: the previous line cut, the blend, on along
            big = float(rng.uniform(0.09, 1.0)) * float(rng.choice([-1.0, 1.0]))
            c, s = math.cos(big), math.sin(big)
            turned = np.array([c * direction[0] - s * direction[1],
                               s * direction[0] + c * direction[1], 0.0])
            d = float(rng.uniform(0.01, 0.1))
            last = out.pop()
            out.append(Line(last.start, point - d * direction, last.feed, last.line))
            out.append(B.line_blend(point, direction, turned, d, feed, len(out)))
            point = point + d * turned
        else:
            end = point + length * turned
            out.append(Line(point.copy(), end, feed, len(out)))
            point = end
        direction = turned
    return out


@needs_kernel
@pytest.mark.parametrize("seed", range(3))
def test_trial_runs_are_the_python_codes_runs_bit_for_bit_on_random_chains(seed, monkeypatch):
    from planner import lookahead as L
    from planner.limits import Limits

    rng = np.random.default_rng(800 + seed)
    taken = kicked = 0
    for trial in range(300):
        segments = _random_chain(rng, int(rng.integers(1, 9)))
        limits = Limits(feed=float(rng.uniform(50.0, 300.0)), accel=float(10.0 ** rng.uniform(2, 4)),
                        jerk=float(10.0 ** rng.uniform(4, 6)), snap=float(10.0 ** rng.uniform(6, 9)))
        period = float(10.0 ** rng.uniform(-4.0, -2.0))
        compiled = L.rest_to_rest_time(segments, limits, period)
        with monkeypatch.context() as m:
            m.setattr(L, "kernel", None)
            plain = B._local_time(segments, limits, period, "smooth")
            units = list(L._units(segments, limits, "smooth", period, False))
        if compiled is None:  # left to the Python code: only for as many runs as a batch
            assert len(units) >= L._Queue.BATCH
            continue
        taken += 1
        kicked += any(u.caps.accel < limits.accel * (1.0 - L.MERGE_SHARE) * 1.0000001 and
                      len(u.run.segments) > 1 for u in units)
        assert compiled.hex() == plain.hex(), (trial, segments)
    assert taken == 300 and kicked > 20  # runs that joined with kicks among them


def _python_time(segments, limits, period, monkeypatch) -> float:
    from planner import lookahead as L

    with monkeypatch.context() as m:
        m.setattr(L, "kernel", None)
        return B._local_time(segments, limits, period, "smooth")


@needs_kernel
def test_trial_runs_take_blended_chains_as_the_python_code_does(monkeypatch):
    # windows of what corner blending makes of random chains (line and arc blends, what
    # they leave of lines and arcs), and a blend whose end curvature misses its arc's by
    # 1e-6 of it (a curvature jump: SAME_CURVATURE does not take it for none)
    import copy

    from planner import lookahead as L

    rng = np.random.default_rng(900)
    machine = api.machine(None)
    limits, period = machine.limits, 0.001
    kinds = set()
    meets = []  # a piece, an arc blend and the arc it meets
    for trial in range(60):
        blended = list(B.blend_corners(iter(_random_chain(rng, 12)), limits, period))
        meets += [blended[i - 1:i + 2] for i in range(1, len(blended) - 1)
                  if isinstance(blended[i], B.Blend) and isinstance(blended[i + 1], Arc)]
        for lo in range(0, len(blended) - 1, 2):
            window = blended[lo:lo + int(rng.integers(1, 7))]
            kinds.update(type(seg).__name__ for seg in window)
            compiled = L.rest_to_rest_time(window, limits, period)
            assert compiled is not None
            assert compiled.hex() == _python_time(window, limits, period, monkeypatch).hex()
    assert {"Line", "Blend", "ArcPiece", "Arc"} <= kinds, kinds
    assert len(meets) > 10
    split = 0
    for meet in meets:
        off = copy.copy(meet[1])
        off._k_out = off._k_out * (1.0 + 1e-6)
        window = [meet[0], off, meet[2]]
        compiled = L.rest_to_rest_time(window, limits, period)
        assert compiled.hex() == _python_time(window, limits, period, monkeypatch).hex()
        # where the blend and its arc shared a run, the jump splits them: another time
        split += compiled != L.rest_to_rest_time(meet, limits, period)
    assert split > 0


@needs_kernel
@pytest.mark.parametrize("seed", range(3))
def test_longest_in_is_the_python_search_over_the_kernels_windows(seed):
    # the kernel's search against ``_Runs._search`` (batches of the kernel's windows):
    # the same run and fit, bit for bit, on noisy circles, helices, straight runs and
    # zig-zags, from the bisector and from a given centre
    rng = np.random.default_rng(1000 + seed)
    found = between = beyond = centred = 0
    for trial in range(120):
        kind = ("circle", "helix", "wide", "straight", "zigzag")[trial % 5]
        plane = (17, 18, 19)[int(rng.integers(3))]
        points, centre = _vertices(rng, kind, plane, int(rng.integers(8, 400)))
        budget = float(10.0 ** rng.uniform(-4.0, -1.0)) * float(np.ptp(points))
        runs = arcfit._Runs(points, budget)
        for start in rng.integers(0, len(points) - arcfit.MIN_CHORDS - 1, 4).tolist():
            top = int(rng.integers(arcfit.MIN_CHORDS, len(points) - start))
            with_centre = centre if trial % 3 == 0 else None
            compiled = runs._longest_in(start, top, plane, with_centre)
            plain = runs._search(start, top, plane, with_centre)
            assert (compiled is None) == (plain is None), (trial, start, top)
            if plain is None:
                continue
            (chords, fit), (want_chords, want) = compiled, plain
            assert chords == want_chords
            assert fit.center.tobytes() == want.center.tobytes()
            assert [x.hex() for x in (fit.sweep, fit.radius, fit.deviation, fit.residual)] == \
                [x.hex() for x in (want.sweep, want.radius, want.deviation, want.residual)]
            found += 1
            between += chords & (chords - 1) != 0  # not a size of the doubling
            beyond += chords >= arcfit._LONG
            centred += with_centre is not None
    assert found > 100 and between > 30 and beyond > 10 and centred > 10, \
        (found, between, beyond, centred)
    with pytest.raises(ValueError, match=r"start \+ top < m"):
        K.kernel.longest_in(np.zeros((6, 3)), 0, 9, 0, 1, 2, None, 1e-3, 0.3, math.pi, 1e4,
                            4, 4.0, 32, 8)


@needs_kernel
def test_blend_points_are_numpys_to_rounding_and_blend_point_itself(monkeypatch):
    from planner import trajectory as T

    rng = np.random.default_rng(1100)
    blends = []
    for trial in range(200):
        if trial % 2:
            a, b, d, _ = _corner(rng, trial)
            control = B._arc_controls(a, b, d)
            blends.append(B.Blend(control, a.end, (np.zeros(3),) * 4, (), 10.0, 1,
                                  shape=B._curve_shape(control)))
        else:
            t_in, t_out = rng.normal(size=3), rng.normal(size=3)
            blends.append(B.line_blend(rng.uniform(-300.0, 300.0, 3), t_in / np.linalg.norm(t_in),
                                       t_out / np.linalg.norm(t_out),
                                       float(10.0 ** rng.uniform(-3.0, 0.0)), 100.0, 1))
    counts = rng.integers(1, 30, len(blends))
    which = np.repeat(np.arange(len(blends)), counts)
    # inside, at and beyond both ends
    s = np.concatenate([np.sort(rng.uniform(-0.1, 1.1, c)) * b.length for c, b in zip(counts, blends)])
    s[::7] = 0.0
    compiled = T._blend_points(blends, which, s, counts)
    with monkeypatch.context() as m:
        m.setattr(T, "kernel", None)
        m.setattr(B, "kernel", None)
        plain = T._blend_points(blends, which, s, counts)
        plain_point = np.concatenate([b.point(s[which == i]) for i, b in enumerate(blends)])
    assert np.array_equal(plain, plain_point)  # numpy's batch is Blend.point (numpy's)
    # numpy's power and matrix product round their own way, and the kernel's powers are
    # products (a rounding each): two ulps of the coordinates here, four allowed
    scale = np.abs(plain).max(axis=1, keepdims=True) + 1.0
    assert np.all(np.abs(compiled - plain) <= 8e-16 * scale)
    # the kernel's Blend.point is the kernel's batch, bit for bit, the ends exact
    point = np.concatenate([b.point(s[which == i]) for i, b in enumerate(blends)])
    assert np.array_equal(compiled, point)
    ends = np.array([b.end for b in blends])[which][s >= np.array([b.length for b in blends])[which]]
    assert np.array_equal(compiled[s >= np.array([b.length for b in blends])[which]], ends)
    assert np.array_equal(compiled[s <= 0.0], np.array([b.start for b in blends])[which][s <= 0.0])
    with pytest.raises(ValueError, match="which holds indices of the blends"):
        K.kernel.blend_points(np.zeros((1, 8, 3)), np.zeros((1, 3, 129)), np.ones(1),
                              np.array([1]), np.zeros(1), np.empty((1, 3)))


_SAMPLED_TEXT = "\n".join([
    "G21 G90 G64 P0.01 F6000",
    "G0 X0 Y0 Z1", "G1 Z0",
    # collinear lines (a run of several), a dwell, corners to blend
    "G1 X1", "G1 X2", "G1 X3.5", "G4 P0.02", "G1 X4 Y1", "G1 X6 Y1.2", "G1 X6.5 Y3",
    # arcs in each plane, a helix, a spiral, and lines meeting them
    "G17 G2 X8.5 Y3 I1 J0", "G3 X10 Y4.5 I0 J1.5", "G1 X11 Y4",
    "G18 G2 X12 Z1 I0.5 K0.5", "G19 G3 Y5.5 Z0 J0.75 K-0.5", "G17",
    "G2 X13 Y4.5 Z-0.5 I0.5 J-0.5", "G3 X15 Y4.5 I1.0005 J0",
    # lines on a circle (fitted as an arc), short lines turning a few degrees (blended,
    # some runs of a line and a blend), then a rotary move
    *[f"G1 X{16 + 2 * math.sin(a / 20):.4f} Y{6.5 - 2 * math.cos(a / 20):.4f}"
      for a in range(1, 30)],
    *[f"G1 X{17.8 + 0.3 * a:.4f} Y{5.6 + 0.05 * (a % 3) + 0.02 * (a % 2):.4f}"
      for a in range(1, 40)],
    "G1 A10", "G1 X20 A20",
    "G0 Z5", "M2",
])


def _sampler_pieces(family: str, period: float) -> list[tuple]:
    """Pieces of 37 rows at most of the blocks of ``_SAMPLED_TEXT``, and of runs of several
    kinds (as the lookahead makes them on CAM programs) joined from its blocks."""
    import gcode
    from planner import plan_profile
    from planner import trajectory as T
    from planner.limits import Limits
    from planner.path import Run

    limits = Limits(feed=150.0, accel=1500.0, jerk=40000.0, snap=2.0e6, rapid=300.0)
    segments = gcode.parse_text(_SAMPLED_TEXT).segments
    blocks = list(T.plan_blocks(segments, limits, family))
    smooth = blocks if family == "smooth" else list(T.plan_blocks(segments, limits, "smooth"))
    kinds = [tuple(type(seg).__name__ for seg in b.path.segments) if b.path else None
             for b in smooth]
    # runs of several kinds, as the lookahead makes them on CAM programs: joined here
    joined = []
    for names in [("Blend", "ArcPiece", "Line"), ("Blend", "Line"), ("Arc", "Line")]:
        at = next(i for i in range(len(kinds)) if
                  all(kinds[i + k] == (name,) for k, name in enumerate(names)))
        segs = [smooth[at + k].segment for k in range(len(names))]
        if names == ("Arc", "Line"):  # the rotary move after an arc
            segs[1] = next(b.segment for b in smooth
                           if b.path and getattr(b.segment, "rotary", None) is not None)
        run = Run(segs)
        c = smooth[at].caps
        profile = plan_profile(family, run.length, 0.0, 0.0, c.feed, c.accel, c.jerk, c.snap)
        joined.append(T.Block(segs, profile, c, 0.01, profile.duration, run))
    assert ("Line", "Line", "Line") in kinds and ("Arc",) in kinds
    blocks += joined
    pieces = []
    for b in blocks:
        k0, k1 = T._grid_index(b.start, period), T._grid_index(b.start + b.duration, period)
        pieces += [(b, lo, min(k1, lo + 37)) for lo in range(k0, k1, 37)]
    return pieces


@needs_kernel
@pytest.mark.parametrize("family", ["smooth", "scurve", "trapezoid"])
def test_compiled_sampler_makes_lines_arcs_and_blends_as_the_numpy_sampler(family):
    from planner import trajectory as T

    period = 0.0007
    pieces = _sampler_pieces(family, period)
    blocks = [b for b, _, _ in pieces]
    compiled = T._sample_pieces(pieces, period)
    plain = T._sample_pieces_numpy(pieces, period)
    for name in ("t", "position", "feed", "accel", "jerk", "snap", "line"):
        assert np.array_equal(getattr(compiled, name), getattr(plain, name)), name

    # what the kernel makes itself: every block with a profile but the rotary ones
    n = len(plain.t)
    out = [np.full(n, np.nan), np.full((n, 3), np.nan), *(np.full(n, np.nan) for _ in range(4)),
           np.zeros(n, dtype=np.int64)]
    done = np.zeros(len(pieces), dtype=np.int64)
    K.kernel.sample_pieces(pieces, period, Line, B.Blend, T._ARC_TYPES, *out, done)
    rotary = [any(getattr(seg, "rotary", None) is not None for seg in b.path.segments)
              if b.path else False for b, _, _ in pieces]
    arcs = [b.path is not None and any(isinstance(seg, Arc) for seg in b.path.segments)
            for b, _, _ in pieces]
    want = [b.profile is not None and not (r and a) for (b, _, _), r, a in
            zip(pieces, rotary, arcs)]
    assert done.astype(bool).tolist() == want
    assert not all(want) and any(r and not a for r, a in zip(rotary, arcs))
    bounds = np.cumsum([0] + [hi - lo for _, lo, hi in pieces])
    for i in np.flatnonzero(done):
        rows = slice(bounds[i], bounds[i + 1])
        assert np.array_equal(out[1][rows], plain.position[rows])
        assert np.array_equal(out[2][rows], plain.feed[rows])
    # every arc class whose point is Arc.point is the kernel's
    classes, subclasses = set(), [Arc]
    while subclasses:
        cls = subclasses.pop()
        classes.add(cls)
        subclasses += cls.__subclasses__()
    assert classes == set(T._ARC_TYPES) and all(cls.point is Arc.point for cls in classes)
    # its errors
    with pytest.raises(TypeError, match=r"a piece is \(block, lo, hi\)"):
        K.kernel.sample_pieces([blocks[1]], period, Line, B.Blend, T._ARC_TYPES, *out,
                               np.zeros(1, dtype=np.int64))
    with pytest.raises(ValueError, match="the pieces hold more rows than t"):
        K.kernel.sample_pieces([(blocks[1], 0, n + 1)], period, Line, B.Blend,
                               T._ARC_TYPES, *out, np.zeros(1, dtype=np.int64))
    with pytest.raises(ValueError, match="done holds one flag per piece"):
        K.kernel.sample_pieces(pieces, period, Line, B.Blend, T._ARC_TYPES, *out,
                               np.zeros(1, dtype=np.int64))


def _empty_rows(n: int) -> list[np.ndarray]:
    return [np.full(n, np.nan), np.full((n, 3), np.nan), *(np.full(n, np.nan) for _ in range(4)),
            np.full(n, -7, dtype=np.int64)]


@needs_kernel
@pytest.mark.parametrize("family", ["smooth", "scurve", "trapezoid"])
def test_packed_pieces_sample_to_the_sampler_rows_in_another_process(family):
    import pickle

    from planner import trajectory as T

    period = 0.0007
    pieces = _sampler_pieces(family, period)
    n = sum(hi - lo for _, lo, hi in pieces)
    out = _empty_rows(n)
    done = np.zeros(len(pieces), dtype=np.int64)
    K.kernel.sample_pieces(pieces, period, Line, B.Blend, T._ARC_TYPES, *out, done)
    made = [p for p, ok in zip(pieces, done.tolist()) if ok]
    left = [p for p, ok in zip(pieces, done.tolist()) if not ok]
    assert len(made) > 50 and left  # the rotary line after an arc is left to numpy
    kinds = {type(seg).__name__ for b, _, _ in made for seg in b.path.segments}
    assert {"Line", "Blend", "Arc", "ArcPiece"} <= kinds
    # what sample_pieces made, packed: the numpy sampler's rows, bit for bit, unpickled
    packed, rows = K.kernel.pack_pieces(made, Line, B.Blend, T._ARC_TYPES)
    assert rows == sum(hi - lo for _, lo, hi in made)
    assert len(packed) % 8 == 0 and len(packed) < 72 * rows
    chunk = pickle.loads(pickle.dumps(T.PackedSamples(packed, rows, period, -1)))
    got = chunk.sample()
    want = T._sample_pieces_numpy(made, period)
    for name in ("t", "position", "feed", "accel", "jerk", "snap", "line"):
        assert np.array_equal(getattr(got, name), getattr(want, name)), name
    assert np.isfinite(got.position).all()
    # a piece the sampler leaves to numpy: nothing packed
    assert K.kernel.pack_pieces(made[:3] + left[:1], Line, B.Blend, T._ARC_TYPES) is None
    assert T.PackedSamples.of(made[:3] + left[:1], period) is None
    assert T.PackedSamples.of(made[:3], period).last_line == made[2][0].segments[-1].line
    # its errors: a buffer cut short, rows that do not match the columns
    with pytest.raises(ValueError, match="does not hold whole pieces"):
        K.kernel.sample_packed(packed[:-8], period, *_empty_rows(rows))
    with pytest.raises(ValueError, match="does not hold whole pieces"):
        K.kernel.sample_packed(packed[:-3], period, *_empty_rows(rows))
    with pytest.raises(ValueError, match="more rows than t"):
        K.kernel.sample_packed(packed, period, *_empty_rows(rows - 1))
    with pytest.raises(ValueError, match=f"the pieces hold {rows} rows, t {rows + 1}"):
        K.kernel.sample_packed(packed, period, *_empty_rows(rows + 1))
    with pytest.raises(TypeError, match=r"a piece is \(block, lo, hi\)"):
        K.kernel.pack_pieces([made[0][0]], Line, B.Blend, T._ARC_TYPES)


@needs_kernel
def test_sample_blocks_packed_makes_the_same_rows(tmp_path):
    import gcode
    from planner import trajectory as T

    segments = gcode.parse_text(_SAMPLED_TEXT).segments
    from planner.limits import DEFAULT_LIMITS

    blocks = list(T.plan_blocks(segments, DEFAULT_LIMITS, "smooth"))
    for rotary in (None, np.zeros(3)):
        plain = list(T.sample_blocks(blocks, 0.0003, chunk_rows=500, rotary=rotary))
        chunks = list(T.sample_blocks(blocks, 0.0003, chunk_rows=500, rotary=rotary,
                                      packed=True))
        packed = [c for c in chunks if isinstance(c, T.PackedSamples)]
        # the chunks holding the dwell, and all with rotary axes, are made here
        assert (len(packed) > 3 and len(packed) < len(chunks)) if rotary is None else not packed
        made = [c.sample() if isinstance(c, T.PackedSamples) else c for c in chunks]
        got, want = T.Samples.concat(made), T.Samples.concat(plain)
        for name in ("t", "position", "feed", "accel", "jerk", "snap", "line"):
            assert np.array_equal(getattr(got, name), getattr(want, name)), name
        assert (want.rotary is None) == (rotary is None)


@needs_kernel
@pytest.mark.parametrize("family", ["smooth", "scurve", "trapezoid"])
def test_integrate_is_build_profiles_steps_and_check_bit_for_bit(family, monkeypatch):
    from planner import plan_profile
    from planner import profile as P

    rng = np.random.default_rng({"smooth": 1, "scurve": 2, "trapezoid": 3}[family])
    made = 0
    for _ in range(600):
        feed, accel = 10.0 ** rng.uniform(0.0, 3.0), 10.0 ** rng.uniform(2.0, 4.5)
        jerk, snap = 10.0 ** rng.uniform(3.0, 6.0), 10.0 ** rng.uniform(5.0, 9.0)
        length = 10.0 ** rng.uniform(-4.0, 2.5)
        v0, v1 = (float(x) for x in rng.uniform(0.0, feed, 2) * (rng.random(2) < 0.7))
        args = (family, length, v0, v1, feed, accel, jerk, snap)
        try:
            compiled = plan_profile(*args)
        except P.InfeasibleProfile:
            continue
        with monkeypatch.context() as m:
            m.setattr(P, "kernel", None)
            plain = plan_profile(*args)
        assert compiled.data.tobytes() == plain.data.tobytes(), args
        assert (compiled.case, compiled.peak_feed, compiled.order) == \
            (plain.case, plain.peak_feed, plain.order)
        assert not compiled.data.flags.writeable
        made += 1
    assert made > 150
    # what the check refuses goes through the Python code, which says why
    order = {"smooth": 3, "scurve": 2, "trapezoid": 1}[family]
    n = {3: 15, 2: 7, 1: 3}[order]
    limits = (100.0, 1000.0, 1e5, 1e7)[:order + 1]
    cruise = [0.0] * n
    cruise[n // 2] = 0.01
    back = [-0.1] + cruise[1:]
    back[n // 2] = 0.2
    bad = [(10.0, back, [0.0] * n, "durations=.-0.1"),  # ends right, but one runs backwards
           (0.0, cruise, [0.0] * n, "final state")]  # a cruise at rest: it ends short
    if order >= 2:  # a rise that ends accelerating
        bad.append((0.0, [0.01] + [0.0] * (n - 1), [limits[order]] + [0.0] * (n - 1),
                    "rise ends at a="))
    for v, durations, derivative, why in bad:
        assert K.kernel.integrate(order, v, 1.0, v, durations, derivative, limits) is None
        with pytest.raises(RuntimeError, match=f"failed the profile check: .*{why}"):
            P.build_profile(family, order, "bad", 1.0, v, v, 1.0, durations, derivative,
                            limits)
    back[0] = 0.0  # the same without the backward phase: a cruise it takes
    assert K.kernel.integrate(order, 10.0, 2.0, 10.0, back, [0.0] * n, limits) is not None
    with pytest.raises(TypeError, match="limits is a tuple of order"):
        K.kernel.integrate(3, 0.0, 1.0, 0.0, [0.0] * 15, [0.0] * 15, (1.0, 2.0))
    with pytest.raises(ValueError, match="as many durations as derivatives"):
        K.kernel.integrate(3, 0.0, 1.0, 0.0, [0.0] * 15, [0.0] * 14, (1.0, 2.0, 3.0, 4.0))


@needs_kernel
@pytest.mark.parametrize("seed", range(3))
def test_blend_search_and_check_are_the_python_searchs_over_the_kernels_within(seed,
                                                                              monkeypatch):
    rng = np.random.default_rng(200 + seed)
    found = checked = 0
    for trial in range(300):
        a, b, _, tol = _corner(rng, trial)
        if trial % 5 == 0:  # a line first, and a spiral (radii apart by a fit residual)
            a, b = Line(b.start - rng.uniform(-4.0, 4.0, 3), b.start, 10.0, 3), a
            b = Arc(b.start, b.end, b.center + 1e-4, b.plane, b.sweep, 10.0, 1)
        if trial % 7 == 0:  # an arc in another plane
            centre = a.end + np.r_[0.0, rng.uniform(1.0, 3.0), rng.uniform(1.0, 3.0)]
            r = float(np.linalg.norm((a.end - centre)[1:]))
            angle = math.atan2(*(a.end - centre)[[2, 1]]) + 1.0
            end = centre + np.r_[0.5, r * math.cos(angle), r * math.sin(angle)]
            b = Arc(a.end, end, centre, 19, 1.0, 10.0, 2)
        compiled = B._arc_distance(a, b, tol)
        with monkeypatch.context() as m:  # the Python search over the kernel's within
            m.setattr(B, "_kernel_pair", lambda a, b: None)
            plain = B._arc_distance(a, b, tol)
        assert compiled == plain, (trial, compiled, plain)
        found += compiled > 0.0
        for d in (compiled, 0.37 * min(a.length, b.length)):
            if d <= 0.0:
                continue
            control = B._arc_controls(a, b, d)
            got = B._checked(a, b, control, d, tol)
            with monkeypatch.context() as m:
                m.setattr(B, "_kernel_pair", lambda a, b: None)
                assert got == B._checked(a, b, control, d, tol), (trial, d)
            checked += not got
    assert found > 150 and checked > 20  # fits found, and checks that fail


def _threshold(decides, lo: float, hi: float) -> float:
    """The least value ``decides`` takes between ``lo`` (refused) and ``hi`` (taken), both
    positive: bisection over the floats."""
    lo, hi = (np.array([lo, hi]).view(np.int64)).tolist()
    assert not decides(float(np.int64(lo).view(float))) and decides(
        float(np.int64(hi).view(float)))
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if decides(float(np.int64(mid).view(float))):
            hi = mid
        else:
            lo = mid
    return float(np.int64(hi).view(float))


@needs_kernel
def test_blend_check_measures_the_very_points_and_pieces_of_the_python_check():
    # at the tolerance the check just takes, to the last bit: the kernel's control
    # points, pieces and distances are those of _arc_controls, kernel.piece and within
    rng = np.random.default_rng(77)
    for trial in range(120):
        a, b, d, _ = _corner(rng, trial)
        pieces = ((a, a.length - d, a.length), (b, 0.0, d))
        control = B._plain_arc_controls(a, b, d)
        assert B._arc_controls(a, b, d).tobytes() == control.tobytes()
        points = B._CHECK_BASIS @ control
        kernel_pieces = [K.piece(*p) for p in pieces]
        near = B._deviation(points, pieces)
        tol = _threshold(lambda t: K.kernel.within(points, kernel_pieces, t),
                         near * (1.0 - 1e-9), near * (1.0 + 1e-9))
        pair = (K.segment(a), K.segment(b))
        assert K.kernel.blend_check(*pair, tol, d), trial
        assert not K.kernel.blend_check(*pair, float(np.nextafter(tol, 0.0)), d), trial
    # the kernel's control points are _arc_controls' (its points are the ones measured)
    a, b, d, tol = _corner(rng, 1)
    pair = (K.segment(a), K.segment(b))
    assert K.kernel.blend_check(*pair, 1e9, d) and not K.kernel.blend_check(*pair, 0.0, d)
    with pytest.raises(TypeError, match="a segment is a tuple of 8"):
        K.kernel.blend_distance((0.0, 1.0), pair[1], tol, d)
    with pytest.raises(ValueError, match="an arc's axes are 0, 1 or 2"):
        K.kernel.blend_check(pair[0], (1.0, 3.0) + (0.0,) * 16, tol, d)
    # lines of no length or of auxiliary axes alone are left to numpy
    assert K.segment(Line(np.zeros(3), np.zeros(3), 10.0, 1)) is None


@needs_kernel
@pytest.mark.parametrize("seed", range(2))
def test_blend_check_decides_as_every_point_does_between_the_rows_it_measures_first(seed):
    # blend_check measures every 8th row first and bounds the rows between; a deviation
    # that peaks between two such rows, with the tolerance below the peak but above both,
    # is still refused, and the same just above the peak taken
    rng = np.random.default_rng(300 + seed)
    between = 0
    for trial in range(300):
        a, b, d, _ = _corner(rng, trial)
        pieces = ((a, a.length - d, a.length), (b, 0.0, d))
        points = B._CHECK_BASIS @ B._arc_controls(a, b, d)
        near = np.min([B._distance_to_piece(points, *p) for p in pieces], axis=0)
        peak, measured = float(near.max()), float(near[::8].max())
        pair = (K.segment(a), K.segment(b))
        kernel_pieces = [K.piece(*p) for p in pieces]
        for tol in (0.5 * (peak + measured), peak * (1.0 + 1e-7), peak * (1.0 - 1e-7),
                    peak * 1.01, peak * 0.99, measured * 0.999):
            if tol <= 0.0:
                continue
            want = K.kernel.within(points, kernel_pieces, tol)
            assert K.kernel.blend_check(*pair, tol, d) == want, (trial, tol, peak, measured)
        if peak > measured * (1.0 + 1e-6) and not K.kernel.within(
                points, kernel_pieces, 0.5 * (peak + measured)):
            between += 1
    assert between > 80  # peaks between the measured rows, refused there


@needs_kernel
@pytest.mark.parametrize("seed", range(2))
def test_blend_checks_bounds_hold_at_the_rows_between_those_it_measures(seed):
    # every bound blend_check uses between two measured rows holds at the 7 rows between
    # (lines and circles: the distance the check measures; helices: the refined one, no
    # larger), and most intervals have one, so that few rows are measured
    rng = np.random.default_rng(400 + seed)
    bounded = total = 0
    kinds = set()
    for trial in range(200):
        a, b, d, _ = _corner(rng, trial)
        pieces = ((a, a.length - d, a.length), (b, 0.0, d))
        points = B._CHECK_BASIS @ B._arc_controls(a, b, d)
        bounds = K.kernel.blend_check_bounds(K.segment(a), K.segment(b), d)
        assert bounds is not None and len(bounds) == 128
        for k, piece in enumerate(pieces):
            near = B._distance_to_piece(points, *piece)
            for i, pair in enumerate(bounds):
                inner = near[8 * i + 1:8 * i + 8]
                assert inner.max() <= pair[k] + 1e-12, (trial, k, i, inner.max(), pair[k])
                if math.isfinite(pair[k]):
                    kinds.add((type(piece[0]).__name__, bool(getattr(piece[0], "rise", 0.0))))
        bounded += sum(min(pair) < math.inf for pair in bounds)
        total += len(bounds)
    assert bounded > 0.9 * total
    assert kinds == {("Line", False), ("Arc", False), ("Arc", True)}


@needs_kernel
def test_snap_fits_are_the_numpy_snap_splits_fractions_bit_for_bit(monkeypatch):
    from planner import nurbs as N

    rng = np.random.default_rng(31)
    kinds = set()
    for trial in range(400):
        rows = int(rng.integers(1, 60))
        shape = np.abs(rng.normal(size=(rows, 4))) * 10.0 ** rng.uniform(-3.0, 1.0, 4)
        if trial % 17 == 0:
            shape[rng.integers(rows)] = np.nan  # a NaN row fits nothing
        v = float(10.0 ** rng.uniform(0.0, 2.5))
        accel, jerk = float(10.0 ** rng.uniform(2.0, 4.0)), float(10.0 ** rng.uniform(3.0, 6.0))
        R = float(10.0 ** rng.uniform(4.0, 8.0))
        view = shape[:, ::-1][:, ::-1] if trial % 5 == 0 else shape  # not contiguous
        compiled = N._snap_fractions(view, v, accel, jerk, R)
        with monkeypatch.context() as m:
            m.setattr(N, "kernel", None)
            plain = N._snap_fractions(view, v, accel, jerk, R)
        assert compiled.tobytes() == plain.tobytes(), trial
        kinds |= {"whole" if x == 1.0 else "none" if x == 0.0 else "part" for x in compiled}
    assert kinds == {"whole", "none", "part"}
    # at the snap room where the whole caps just fit, to the last bit: the same terms
    for trial in range(40):
        shape = np.abs(rng.normal(size=(int(rng.integers(1, 30)), 4)))
        v, accel, jerk = 30.0, 2000.0, 5.0e4

        def whole(R, kernel):
            with monkeypatch.context() as m:
                if not kernel:
                    m.setattr(N, "kernel", None)
                return N._snap_fractions(shape, v, accel, jerk, R)[0] == 1.0

        R = _threshold(lambda R: whole(R, False), 1.0, 1e15)
        assert whole(R, True) and not whole(float(np.nextafter(R, 0.0)), True), trial
    with pytest.raises(ValueError, match=r"shape \(m, 4\), out one per offer"):
        K.kernel.snap_fits(np.zeros((2, 4)), 1.0, 1.0, 1.0, 1.0, (0.5,), 4, 24, np.zeros(2))


def _path_limits(rng):
    """Random path limits (no axis limits) and a sampling period between 0.1 and 3 ms."""
    from planner.limits import Limits

    limits = Limits(feed=float(rng.uniform(50.0, 300.0)), accel=float(10.0 ** rng.uniform(2, 4)),
                    jerk=float(10.0 ** rng.uniform(4, 6)), snap=float(10.0 ** rng.uniform(6, 9)))
    return limits, float(10.0 ** rng.uniform(-4.0, -2.5))


def _zigzag(rng, count: int) -> list[Line]:
    """Lines of 0.005 to 2 mm turning by up to 100 degrees, in and out of the XY plane,
    some with another feed, the last now and then with an exact stop."""
    out, point = [], np.zeros(3)
    feed = float(rng.uniform(20.0, 200.0))
    for i in range(count):
        direction = rng.normal(size=3) * np.array([1.0, 1.0, float(rng.choice([0.0, 0.3]))])
        direction /= np.linalg.norm(direction)
        end = point + float(10.0 ** rng.uniform(-2.3, 0.3)) * direction
        if rng.random() < 0.15:
            feed = float(rng.uniform(20.0, 200.0))
        out.append(Line(point, end, feed, i, exact_stop=i == count - 1 and rng.random() < 0.3))
        point = end
    return out


def _watch_line_corners(monkeypatch) -> list:
    """Each line corner's two times from ``line_corner``, the Python code's
    (``_corner_times``: the cut lines made, their pieces run by ``trial_runs``) and the
    Python code's alone, and what the corner has: (a prefix, a cut start, nothing left
    before the blend, a stop tested, an exact stop after)."""
    from planner import lookahead as L

    compiled_of = B._line_corner_times
    seen = []

    def both(prefix, held, held_cut, seg, blend, d, stop, limits, period, family):
        args = (prefix, held, held_cut, seg, blend, d, stop, limits, period, family)
        compiled = compiled_of(*args)
        # the pieces the kernel made of what the blend leaves are the Python code's
        for cut in (B._trimmed(held, held_cut, d), B._trimmed(seg, d, 0.0)):
            if cut is not None and compiled is not None:
                fresh = Line(cut.start, cut.end, cut.feed, cut.line, exact_stop=cut.exact_stop)
                assert cut.length.hex() == fresh.length.hex()
                assert [x.hex() for x in L.kept_piece(cut, limits)] == \
                    [x.hex() for x in L._trial_piece(fresh, limits)]
        plain = B._corner_times(*args)
        with monkeypatch.context() as m:
            m.setattr(L, "kernel", None)
            python = B._corner_times(*args)
        cut = held.length - held_cut - d <= 1e-12 * max(held.length, 1.0)
        seen.append((compiled, plain, python,
                     (bool(prefix), held_cut > 0.0, cut, stop, seg.exact_stop)))
        return compiled

    monkeypatch.setattr(B, "_line_corner_times", both)
    return seen


def _assert_same_times(seen) -> None:
    for compiled, plain, python, _ in seen:
        assert compiled is not None
        assert [x.hex() for x in compiled] == [x.hex() for x in plain] == \
            [x.hex() for x in python]


@needs_kernel
def test_line_corners_are_run_as_the_python_code_runs_them(monkeypatch):
    # bit for bit, on random zigzags under random limits

    rng = np.random.default_rng(1200)
    seen = _watch_line_corners(monkeypatch)
    for trial in range(80):
        limits, period = _path_limits(rng)
        tol = float(10.0 ** rng.uniform(-3.0, -1.0))
        list(B.blend_corners(iter(_zigzag(rng, 30)), limits, period, tol))
    assert len(seen) > 300
    _assert_same_times(seen)
    cases = [flags for *_, flags in seen]
    for k, what in enumerate(("a prefix", "a cut start", "nothing left before the blend",
                              "a stop tested", "an exact stop after")):
        assert any(flags[k] for flags in cases), what
        assert not all(flags[k] for flags in cases), what
    # the trial runs decide: blends taken and left
    assert 0 < sum(c[0] > c[1] for c, *_ in seen) < len(seen)


@needs_kernel
@pytest.mark.parametrize("path", [p for p in _plan_programs() if p.name in (
    "3D_Chips.ngc", "tiger.nc")], ids=lambda p: p.name)
def test_line_corners_of_programs_are_run_as_the_python_code_runs_them(path, monkeypatch):
    machine = api.machine(None)
    seen = _watch_line_corners(monkeypatch)
    for _ in plan_blocks(_segments(path), machine.limits, "smooth", **machine.planning()):
        pass
    assert len(seen) > 20
    _assert_same_times(seen)


@needs_kernel
def test_line_corner_is_left_to_the_python_code_where_the_kernel_cannot_cut():
    from planner import lookahead as L
    from planner.limits import AxisLimits

    limits, period = api.machine(None).limits, 0.001
    a = Line(np.zeros(3), np.array([1.0, 0.0, 0.0]), 100.0, 1)
    b = Line(np.array([1.0, 0.0, 0.0]), np.array([1.0, 1.0, 0.0]), 100.0, 2)
    t_in, t_out = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    blend = B.line_blend(a.end, t_in, t_out, 0.05, 100.0, 2)
    blend.caps(limits)
    found = L.line_corner_times((), a, 0.0, b, blend, 0.05, True, limits, period)
    assert found is not None
    assert [x.hex() for x in found[:2]] == [
        x.hex() for x in B._corner_times((), a, 0.0, b, blend, 0.05, True, limits, period,
                                         "smooth")]
    assert found[2] == L._trial_piece(B._trimmed(a, 0.0, 0.05), limits)
    assert found[3] == L._trial_piece(B._trimmed(b, 0.05, 0.0), limits)
    # where nothing is left of the incoming line (``_trimmed``'s None), its whole
    # length runs in its place, as ``_corner_times`` runs it
    whole = L.line_corner_times((), a, a.length, b, blend, 0.05, True, limits, period)
    assert [x.hex() for x in whole[:2]] == [
        x.hex() for x in B._corner_times((), a, a.length, b, blend, 0.05, True, limits,
                                         period, "smooth")]
    assert whole[1] == found[1] and whole[0] != found[0] and whole[2] is None
    rotary = Line(a.start, a.end, 100.0, 1, rotary=np.array([[0.0, 0.0, 0.0],
                                                             [10.0, 0.0, 0.0]]))
    assert L.line_corner_times((), rotary, 0.0, b, blend, 0.05, True, limits,
                               period) is None
    limited = limits.with_overrides(axes=(AxisLimits(velocity=50.0),) * 3)
    assert L.line_corner_times((), a, 0.0, b, blend, 0.05, True, limited, period) is None
    with pytest.raises(TypeError, match="25 floats"):
        K.kernel.line_corner((), L._trial_pieces([blend], limits)[0], (0.0,) * 24, True,
                             limits.accel, limits.jerk, limits.snap, period)


def _noisy_chain(rng, count: int) -> np.ndarray:
    """Vertices (count + 1, 3) of CAM-like chains: noisy arcs, straight runs with and
    without noise (collinear stretches), sharp corners, lengths from 1 um to 2 mm."""
    kind = int(rng.integers(4))
    t = np.cumsum(10.0 ** rng.uniform(-3.0 if kind == 3 else -2.0, 0.3, count + 1))
    if kind == 0:  # a noisy arc
        r = float(10.0 ** rng.uniform(0.0, 2.0))
        a = t / r
        points = np.stack([r * np.cos(a), r * np.sin(a), 0.01 * t], axis=1)
    elif kind == 1:  # straight, the noise now and then exactly zero
        points = np.outer(t, rng.normal(size=3))
    else:  # a zigzag (kind 2) or a random walk of tiny steps (kind 3)
        steps = rng.normal(size=(count + 1, 3)) * np.diff(t, prepend=0.0)[:, None]
        points = np.cumsum(steps, axis=0)
    noise = float(10.0 ** rng.uniform(-7.0, -3.0)) * rng.normal(size=points.shape)
    noise[rng.random(count + 1) < 0.3] = 0.0
    return np.ascontiguousarray(points + noise)


def _stream(rng, count: int, breaks: float) -> list:
    """CAM-like chains of lines (``_noisy_chain``) broken now and then (``breaks``: the
    share of lines, about) by a feed change, an exact stop, a rapid, a tolerance, a line
    of no length, a gap, an arc."""
    points = _noisy_chain(rng, count)
    out, feed, tol = [], 100.0, None
    for i in range(count):
        start, end = points[i], points[i + 1]
        roll = float(rng.random()) * 0.035 / breaks if breaks > 0.0 else 1.0
        if roll < 0.01:
            feed = float(rng.choice([50.0, 100.0, 150.0]))
        elif roll < 0.015:
            tol = float(rng.choice([0.005, 0.02])) if tol is None else None
        elif roll < 0.02:
            out.append(Line(start, start.copy(), feed, i))  # no length: dropped
        elif roll < 0.022:
            start = start + 1e-4  # a gap
        elif roll < 0.025:
            out.append(Arc(start, start + np.array([0.0, 0.2, 0.0]),
                           start + np.array([0.0, 0.1, 0.0]), 17, math.pi, feed, i))
            start = start + np.array([0.0, 0.2, 0.0])
        out.append(Line(start, end, None if 0.03 < roll <= 0.035 else feed, i,
                        rapid=0.03 < roll <= 0.035, exact_stop=0.025 < roll <= 0.03,
                        blend_tol=tol))
    return out


def _items(pairs) -> list:
    return [(type(seg).__name__, seg.start.tobytes(), seg.end.tobytes(),
             getattr(seg, "feed", None), seg.line, getattr(seg, "rapid", None),
             getattr(seg, "exact_stop", None), getattr(seg, "blend_tol", None),
             float(dev).hex()) for seg, dev in pairs]


@needs_kernel
def test_merged_runs_are_the_merges_of_the_python_loop():
    # the kernel's chains (merge_lines, in batches of _MERGE_BATCH lines) against
    # _merged_plain (over the kernel's chord_deviation): the very segments and
    # deviations, unmerged lines passed on as themselves, on streams of every kind,
    # tolerances from 1 um to 0.1 mm, and runs longer than a batch and than MAX_MERGE
    rng = np.random.default_rng(1300)
    merged_any = long_chain = 0
    for trial in range(150):
        count = int(rng.integers(1, 700))
        stream = _stream(rng, count, float(rng.choice([0.0, 0.002, 0.03])))
        tol = float(10.0 ** rng.uniform(-3.0, -1.0))
        compiled = list(B._merged(iter(stream), tol))
        plain = list(B._merged_plain(iter(stream), tol))
        assert _items(compiled) == _items(plain), trial
        kept = {id(seg) for seg in stream}
        assert [id(a) in kept for a, _ in compiled] == [id(a) in kept for a, _ in plain]
        merged_any += len(compiled) < len(stream)
    assert merged_any > 100
    # one run: the chains' last lines and deviations, and chains as long as MAX_MERGE
    for trial in range(200):
        points = _noisy_chain(rng, int(rng.integers(1, 200)))
        tol = float(10.0 ** rng.uniform(-3.0, -1.0))
        ends, deviations = K.kernel.merge_lines(points[:-1], points[1:], B.MERGE_SHARE * tol,
                                                B._COLLINEAR, B._MIDDLE, B.MAX_SHARE,
                                                B.MAX_MERGE)
        ends = np.frombuffer(ends, dtype=np.int64)
        assert ends[-1] == len(points) - 2 and np.all(np.diff(ends) > 0)
        deviations = np.frombuffer(deviations)
        lone = np.diff(ends, prepend=-1) == 1
        assert len(deviations) == len(ends) and np.all(deviations[lone] == 0.0)
        assert np.all(deviations[~lone] <= B.MERGE_SHARE * tol)
        long_chain += int(np.diff(ends, prepend=-1).max()) == B.MAX_MERGE
        lines = [Line(points[i], points[i + 1], 100.0, i) for i in range(len(points) - 1)]
        vertices = np.array([lines[0].start] + [seg.end for seg, _ in
                                                 B._merged_plain(iter(lines), tol)])
        assert B.merged_vertices(lines, points, tol).tobytes() == vertices.tobytes()
    assert long_chain > 3
    with pytest.raises(ValueError, match=r"\(N, 3\), N >= 1"):
        K.kernel.merge_lines(np.zeros((0, 3)), np.zeros((0, 3)), 0.01, B._COLLINEAR,
                             B._MIDDLE, B.MAX_SHARE, B.MAX_MERGE)


def _openblas_avx512_dot(x: np.ndarray, y: np.ndarray) -> float:
    """A dot of 128 in the order of OpenBLAS's AVX-512 kernel, exactly (fused steps in
    rational arithmetic): four accumulators of eight lanes, halves, the four, the lanes."""
    from fractions import Fraction

    acc = [[0.0] * 8 for _ in range(4)]
    for i in range(0, 128, 32):
        for k in range(4):
            for lane in range(8):
                j = i + 8 * k + lane
                acc[k][lane] = float(Fraction(x[j]) * Fraction(y[j]) + Fraction(acc[k][lane]))
    half = [[acc[k][lane] + acc[k][lane + 4] for lane in range(4)] for k in range(4)]
    s = [half[0][lane] + half[1][lane] + half[2][lane] + half[3][lane] for lane in range(4)]
    return (s[0] + s[2]) + (s[1] + s[3])


@needs_kernel
def test_curve_length_and_line_blends_are_numpys_bit_for_bit():
    # where numpy's dot is OpenBLAS's AVX-512 kernel (as on the CI machine) the very
    # float, elsewhere to an ulp or two of the length
    rng = np.random.default_rng(1400)
    probes = [(rng.random(128), rng.random(128) - 0.3) for _ in range(20)]
    same_dot = all(float(x @ y) == _openblas_avx512_dot(x, y) for x, y in probes)
    exact = 0
    for trial in range(3000):
        control = rng.normal(size=(8, 3)) * 10.0 ** rng.uniform(-4.0, 2.0)
        if trial % 3 == 0:  # a curve going somewhere, not a cloud of points
            control = np.cumsum(control, axis=0)
        compiled = K.kernel.curve_length(control)
        plain = B._curve_length(7.0 * (control[1:] - control[:-1]))
        assert abs(compiled - plain) <= 4e-16 * plain, trial
        exact += compiled == plain
    if same_dot:
        assert exact == 3000
    # a line blend's control points (bit for bit) and length (as curve_length's)
    for trial in range(2000):
        corner = rng.normal(size=3) * 10.0 ** rng.uniform(-1.0, 3.0)
        t_in, t_out = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 3)))
        d = float(10.0 ** rng.uniform(-4.0, 0.0))
        control, length = K.kernel.line_blend(corner, t_in, t_out, d)
        plain = B._line_controls(corner, t_in, t_out, d)
        assert control == plain.tobytes(), trial
        assert length == K.kernel.curve_length(plain)
    blend = B.line_blend(np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]),
                         0.5, 100.0, 1)
    assert blend.length == B._control_length(blend.control)
    with pytest.raises(ValueError, match=r"control \(8, 3\)"):
        K.kernel.curve_length(np.zeros((7, 3)))


@needs_kernel
def test_corner_caps_are_numpys_to_an_ulp(monkeypatch):
    # the estimate arc fitting weighs: numpy's formulas in their order, the sines, roots
    # and powers the C library's (numpy's may round an ulp away)
    from planner.limits import Limits

    rng = np.random.default_rng(1600)
    total = exact = slow = 0
    for trial in range(400):
        count = int(rng.integers(2, 200))
        points = _noisy_chain(rng, count)
        tol, feed = float(10.0 ** rng.uniform(-3.0, -1.0)), float(rng.uniform(10.0, 250.0))
        limits = Limits(accel=float(10.0 ** rng.uniform(2, 4)),
                        jerk=float(10.0 ** rng.uniform(4, 6)),
                        snap=float(10.0 ** rng.uniform(6, 9)))
        compiled = arcfit._corner_caps(points, feed, tol, limits)
        with monkeypatch.context() as m:
            m.setattr(arcfit, "kernel", None)
            plain = arcfit._corner_caps(points, feed, tol, limits)
        assert compiled.shape == plain.shape == (count - 1,)
        assert np.all(np.abs(compiled - plain) <= 4.5e-16 * np.abs(plain)), trial
        assert np.array_equal(compiled < 0.9 * feed, plain < 0.9 * feed)
        total += count - 1
        exact += int(np.sum(compiled == plain))
        slow += int(np.sum(plain < 0.9 * feed))
    assert exact > 0.9 * total and 0 < slow < total
    with pytest.raises(ValueError, match=r"N >= 2"):
        K.kernel.corner_caps(np.zeros((2, 3)), 10.0, 0.01, 1.0, 1.0, 1.0)


@needs_kernel
def test_junctions_of_arcs_and_blends_are_the_python_codes_bit_for_bit(monkeypatch):
    # junction_feed from the kernel's junction (over the trial pieces) against the Python
    # budgets, on the junctions of random chains blended (lines, arcs, pieces of arcs,
    # blends) under random limits and periods
    from planner import junction as Jn

    rng = np.random.default_rng(1700)
    kinds, finite = set(), 0
    for trial in range(60):
        limits, period = _path_limits(rng)
        chain = list(B.blend_corners(iter(_random_chain(rng, 12)), limits, period))
        for before, after in zip(chain, chain[1:]):
            if before.__class__ is Line and after.__class__ is Line:
                continue
            compiled = Jn.junction_feed(before, after, limits, period)
            assert Jn._kernel_junction(before, after, limits, period) is not None
            with monkeypatch.context() as m:
                m.setattr(Jn, "kernel", None)
                plain = Jn.junction_feed(before, after, limits, period)
            assert compiled.hex() == plain.hex(), (trial, before, after)
            kinds.add((type(before).__name__, type(after).__name__))
            finite += math.isfinite(plain)
    assert {("Line", "Arc"), ("Arc", "Line"), ("Blend", "Arc"), ("Line", "Blend")} <= kinds
    assert finite > 50


@needs_kernel
def test_envelopes_next_to_blends_are_the_python_codes_bit_for_bit():
    # _units' test for a segment with other caps next to a blend: the kernel's
    # envelope_merge against turn_and_bend and _envelope, on the blend junctions of
    # random blended chains, with run caps, lengths and excesses around the thresholds
    from planner import lookahead as L
    from planner.caps import Caps
    from planner.junction import turn_and_bend

    rng = np.random.default_rng(1800)
    merged = refused = turned = 0
    for trial in range(40):
        limits, period = _path_limits(rng)
        chain = list(B.blend_corners(iter(_random_chain(rng, 12)), limits, period))
        for tail, seg in zip(chain, chain[1:]):
            if not (isinstance(tail, B.Blend) or isinstance(seg, B.Blend)):
                continue
            caps = L.segment_limits(seg, limits)
            for _ in range(8):
                scale = 1.0 + float(rng.choice([-1.0, 1.0])) * 10.0 ** rng.uniform(-12, -0.5)
                run = Caps(caps.feed * scale, caps.accel * (1.0 + rng.uniform(-0.05, 0.3)),
                           caps.jerk * (1.0 + rng.uniform(-0.05, 0.3)), caps.snap)
                run_length = float(10.0 ** rng.uniform(-3.0, 1.0))
                excess = float(rng.uniform(0.0, run_length))
                length = seg.length
                compiled = L._kernel_envelope(3, tail, seg, run, run_length, excess, caps,
                                              length, limits)
                turn, bend = turn_and_bend(tail, seg)
                plain = None if L._moves(turn, bend) else L._envelope(
                    3, run, run_length, excess, caps, length)
                assert compiled is not False
                if plain is None:
                    assert compiled is None
                    refused += 1
                    turned += L._moves(turn, bend)
                    continue
                assert compiled is not None
                assert [x.hex() for x in (*dataclasses.astuple(compiled[0]), compiled[1])] == \
                    [x.hex() for x in (*dataclasses.astuple(plain[0]), plain[1])]
                merged += 1
    assert merged > 100 and refused > 100 and turned > 10, (merged, refused, turned)
