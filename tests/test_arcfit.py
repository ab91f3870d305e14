"""Runs of tessellated G1 chords fitted by arcs and helices (``planner.arcfit``).

Deviations here are measured independently of the fit: the fitted arc is sampled every
0.05 % of its length against every programmed line
(``_arc_to_polyline``), and sampled setpoints against the programmed lines
(``test_blend_arcs.distance_to_program``), within the tolerance + 1e-6 mm. Axis
acceleration and jerk are finite differences of the sampled positions, within 1 % and 2 %
of the limits (rounding, as in tests/test_blend_arcs.py).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from click.testing import CliRunner

import gcode
from cli.main import jounce
from gcode.segments import PLANES, Arc, Line
from planner import arcfit
from planner.arcfit import ArcFit, fit_arcs, fit_window
from planner.blend import Blend
from planner.trajectory import plan
from test_blend_arcs import LIMITS, STIFF, axis_fd, distance_to_program, feed_minima, noisy_program, \
    rows_of

CASES = int(os.environ.get("JOUNCE_ARCFIT_CASES", "300"))
TOL = 0.01
BUDGET = arcfit.FIT_SHARE * TOL


def _lines(points: np.ndarray, feed: float = 50.0, tol: float | None = TOL,
           exact_stop: bool = False) -> list[Line]:
    return [Line(points[i].copy(), points[i + 1].copy(), feed, i + 2, exact_stop=exact_stop,
                 blend_tol=tol) for i in range(len(points) - 1)]


def _tessellated(rng, plane: int, radius: float, chord: float, sweep: float, noise: float,
                 pitch: float = 0.0) -> np.ndarray:
    """Vertices of an arc (helix with ``pitch`` mm/rad) of ``radius`` in ``plane``, a
    vertex every ``chord`` mm of arc, each moved radially and along the normal by up to
    +-``noise`` / sqrt(2) mm (the ends too)."""
    count = max(int(math.ceil(radius * abs(sweep) / chord)), 1)
    theta = np.linspace(0.0, sweep, count + 1) + rng.uniform(0.0, 2.0 * math.pi)
    r = radius + rng.uniform(-1.0, 1.0, count + 1) * noise / math.sqrt(2.0)
    h = pitch * (theta - theta[0]) + rng.uniform(-1.0, 1.0, count + 1) * noise / math.sqrt(2.0)
    p, q, n = PLANES[plane]
    out = np.zeros((count + 1, 3))
    centre = rng.uniform(-100.0, 100.0, 3)
    out[:, p] = centre[p] + r * np.cos(theta)
    out[:, q] = centre[q] + r * np.sin(theta)
    out[:, n] = centre[n] + h
    return out


def _point_to_polyline(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    a, b = vertices[:-1], vertices[1:]
    best = np.full(len(points), np.inf)
    for k in range(0, len(a), 256):
        aa, bb = a[k:k + 256], b[k:k + 256]
        d = bb - aa
        u = np.clip(np.einsum("mij,ij->mi", points[:, None, :] - aa, d)
                    / np.maximum((d * d).sum(-1), 1e-300), 0.0, 1.0)
        near = aa + u[..., None] * d
        best = np.minimum(best, np.linalg.norm(points[:, None, :] - near, axis=-1).min(1))
    return best


def _arc_to_polyline(arc: Arc, vertices: np.ndarray) -> float:
    """Largest distance of 2001 points of ``arc`` from the polyline ``vertices``."""
    s = np.linspace(0.0, arc.length, 2001)
    return float(_point_to_polyline(arc.point(s), vertices).max())


def _vertex_to_arc(arc: Arc, vertices: np.ndarray) -> float:
    s = np.linspace(0.0, arc.length, 4001)
    q = arc.point(s)
    return float(_point_to_polyline(vertices, q).max())


def _pieces(out, vertices):
    """Check that ``out`` (fit_arcs' output for the lines through ``vertices``) runs
    through the vertices in order, each piece starting where the previous one ended, the
    first at the first vertex and the last exactly at the last; return the fitted arcs
    with the vertices they replace."""
    assert np.array_equal(out[0].start, vertices[0])
    assert np.array_equal(out[-1].end, vertices[-1])
    arcs, k = [], 0
    for seg in out:
        assert np.array_equal(seg.start, vertices[k])
        j = k + 1
        while not np.array_equal(vertices[j], seg.end):
            j += 1
        if isinstance(seg, ArcFit):
            arcs.append((seg, vertices[k:j + 1]))
        else:
            assert j == k + 1
        k = j
    assert k == len(vertices) - 1
    return arcs


def _fits_cleanly(radius: float, chord: float, noise: float) -> bool:
    """Whether a run should fit: chord sagitta and noise well inside the budget, and the
    angle per chord well inside ``MAX_TURN``."""
    return (chord * chord / (8.0 * radius) + 2.0 * noise <= 0.7 * BUDGET
            and chord / radius <= 0.7 * arcfit.MAX_TURN)


def _random_arc(rng, noise_scale: float):
    plane = int(rng.choice([17, 18, 19]))
    radius = float(10.0 ** rng.uniform(math.log10(0.5), math.log10(500.0)))
    chord = float(10.0 ** rng.uniform(math.log10(0.005), 0.0))
    count = int(rng.integers(20, 400))
    sweep = float(min(count * chord / radius, 3.0)) * rng.choice([-1.0, 1.0])
    pitch = float(rng.choice([0.0, rng.uniform(-2.0, 2.0)]))
    noise = noise_scale * float(rng.uniform(0.0, 1.0))
    return plane, radius, chord, sweep, noise, pitch


def test_random_tessellated_arcs_and_helices_fit_within_the_budget_and_end_exactly():
    """Random arcs and helices in each plane (radius 0.5-500 mm, chord 0.005-1 mm, noise
    below the budget): the output still runs vertex to vertex and ends exactly at the
    programmed end; every fitted arc lies within its ``fit_deviation`` <= half the
    tolerance of the programmed lines and every vertex within it of the arc; where the
    sagitta of a chord and the noise are well inside the budget (and the arc's own
    sagitta well above the noise) the arcs cover at least 85 % of the chords (a short tail left after the longest arc may be too
    straight to fit)."""
    rng = np.random.default_rng(11)
    fitted_cases = 0
    for _ in range(CASES):
        plane, radius, chord, sweep, noise, pitch = _random_arc(rng, 0.6 * BUDGET)
        vertices = _tessellated(rng, plane, radius, chord, sweep, noise, pitch)
        if len(vertices) < 2:
            continue
        out = list(fit_arcs(_lines(vertices), TOL))
        arcs = _pieces(out, vertices)
        covered = 0
        for arc, run in arcs:
            assert arc.plane == plane and arc.fit_deviation <= BUDGET
            assert _arc_to_polyline(arc, run) <= arc.fit_deviation + 1e-9
            assert _vertex_to_arc(arc, run) <= arc.fit_deviation + 1e-9
            covered += len(run) - 1
        own = radius * (1.0 - math.cos(0.5 * min(abs(sweep), math.pi)))
        if _fits_cleanly(radius, chord, noise) and own >= 10.0 * TOL and len(vertices) > 40:
            fitted_cases += 1
            assert covered >= 0.85 * (len(vertices) - 1), (plane, radius, chord, sweep, noise)
    assert fitted_cases >= CASES // 10


def test_noise_above_the_tolerance_is_not_fitted():
    """Radial and normal noise of 1-3 tolerances on arcs and helices: at most a few short
    runs that happen to lie on a circle are fitted (under 10 % of the chords over all
    cases), and those within the budget of the programmed lines."""
    rng = np.random.default_rng(12)
    chords = covered = 0
    for _ in range(CASES // 3):
        plane, radius, chord, sweep, _, pitch = _random_arc(rng, 0.0)
        noise = float(rng.uniform(2.0, 6.0)) * BUDGET
        vertices = _tessellated(rng, plane, radius, chord, sweep, noise, pitch)
        if len(vertices) < 2:
            continue
        out = list(fit_arcs(_lines(vertices), TOL))
        chords += len(vertices) - 1
        for arc, run in _pieces(out, vertices):
            assert _arc_to_polyline(arc, run) <= arc.fit_deviation + 1e-9 <= BUDGET + 1e-9
            covered += len(run) - 1
    assert covered <= 0.1 * chords


def _zigzag(count: int, step: float, amplitude: float) -> np.ndarray:
    x = np.arange(count + 1) * step
    return np.column_stack([x, amplitude * (np.arange(count + 1) % 2), np.zeros(count + 1)])


def _spiral(t: np.ndarray) -> np.ndarray:
    r = 2.0 + 0.5 * t
    return np.column_stack([r * np.cos(t), r * np.sin(t), 0.0 * t])


@pytest.mark.parametrize("name, vertices", [
    ("zig-zag 0.05 mm", _zigzag(200, 0.1, 0.05)),
    ("zig-zag 0.5 mm", _zigzag(200, 0.5, 0.5)),
    ("straight", _zigzag(200, 0.1, 0.0)),
    ("square", np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0], [0, 0, 0],
                         [10, 0, 0]], dtype=float)),
    ("spiral", _spiral(np.linspace(0.0, 12.0, 49))),
    ("corner of chords", np.concatenate([_zigzag(50, 0.05, 0.0),
                                         np.column_stack([np.full(50, 2.5),
                                                          np.arange(1, 51) * 0.05,
                                                          np.zeros(50)])])),
])
def test_polylines_that_are_not_arcs_are_not_fitted(name, vertices):
    """Zig-zags, straight chords, a square, a spiral whose radius grows 0.5 mm per radian in
    chords of 0.25 rad (4 of them leave every circle by more than the budget) and a corner of
    chords pass through as programmed: the very same segments."""
    lines = _lines(vertices)
    out = list(fit_arcs(lines, TOL))
    assert not any(isinstance(s, ArcFit) for s in out), name
    assert len(out) == len(lines) and all(a is b for a, b in zip(out, lines))


def test_a_curve_that_is_not_one_arc_is_fitted_piecewise_within_the_budget():
    """A sine wave in the XZ plane (curvature 0 to 1/mm), a circle of radius 20 in a
    plane tilted 30 degrees about X and a spiral whose radius grows 0.5 mm per radian in
    chords of 0.1 rad: pieces of them lie on arcs (G18, G17) or helices (G17) within the
    budget, and each fitted piece stays within it."""
    x = np.linspace(0.0, 20.0, 401)
    t = np.linspace(0.0, 2.0, 801)
    tilt = math.radians(30.0)
    for vertices in (np.column_stack([x, np.zeros_like(x), np.sin(x)]),
                     np.column_stack([20.0 * np.cos(t), 20.0 * np.sin(t) * math.cos(tilt),
                                      20.0 * np.sin(t) * math.sin(tilt)]),
                     _spiral(np.linspace(0.0, 12.0, 121))):
        out = list(fit_arcs(_lines(vertices), TOL))
        arcs = _pieces(out, vertices)
        assert arcs
        for arc, run in arcs:
            assert _arc_to_polyline(arc, run) <= arc.fit_deviation + 1e-9 <= BUDGET + 1e-9
            assert _vertex_to_arc(arc, run) <= arc.fit_deviation + 1e-9


def test_exact_stop_rapids_other_feeds_and_rotary_moves_break_the_runs():
    """A clean R 20 arc of 400 chords: G61 lines (exact_stop) are never fitted, and a
    rapid, a feed change or a rotary move in the middle splits the run in two arcs that
    leave that segment as it was."""
    rng = np.random.default_rng(3)
    vertices = _tessellated(rng, 17, 20.0, 0.05, 1.0, 0.0)
    lines = _lines(vertices, exact_stop=True)
    out = list(fit_arcs(lines, TOL))
    assert all(a is b for a, b in zip(out, lines)) and len(out) == len(lines)
    lines = _lines(vertices)
    mid = lines[200]
    for odd in (Line(mid.start, mid.end, None, mid.line, rapid=True, blend_tol=TOL),
                Line(mid.start, mid.end, 20.0, mid.line, blend_tol=TOL),
                Line(mid.start, mid.end, 50.0, mid.line, blend_tol=TOL,
                     rotary=np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))):
        out = list(fit_arcs(lines[:200] + [odd] + lines[201:], TOL))
        assert [type(s) for s in out] == [ArcFit, Line, ArcFit] and out[1] is odd


@pytest.mark.parametrize("plane, words", [
    (17, "G17 G3 X0 Y10 I-10 J0"), (17, "G17 G2 X0 Y-10 I-10 J0 Z2"),
    (18, "G18 G3 X10 Z0 I0 K-10"), (18, "G18 G2 X-10 Z0 I0 K-10"),
    (19, "G19 G3 Y0 Z10 J-10 K0"), (19, "G19 G2 Y0 Z-10 J-10 K0 X3"),
])
def test_a_tessellated_g2_g3_fits_back_to_the_interpreters_arc(plane, words):
    """The interpreter's quarter arcs (and a helix) in each plane, tessellated at 0.02 mm:
    the fitted arc has the interpreter's plane, centre (to 1e-6 mm) and signed sweep (to
    1e-6 rad) and the same points (to 1e-6 mm)."""
    start = {17: "X10 Y0 Z0", 18: "X0 Y0 Z10", 19: "X0 Y10 Z0"}[plane]
    arc = gcode.parse_text(f"G21 G64 F600\nG1 {start}\n{words}\nM2\n").segments[-1]
    assert isinstance(arc, Arc)
    s = np.linspace(0.0, arc.length, int(arc.length / 0.02) + 1)
    vertices = arc.point(s)
    out = list(fit_arcs(_lines(vertices, tol=None), TOL))
    assert len(out) == 1 and isinstance(out[0], ArcFit)
    fitted = out[0]
    assert fitted.plane == arc.plane
    assert np.allclose(fitted.center, arc.center, atol=1e-6)
    assert fitted.sweep == pytest.approx(arc.sweep, abs=1e-6)
    u = np.linspace(0.0, 1.0, 101)
    assert np.allclose(fitted.point(u * fitted.length), arc.point(u * arc.length), atol=1e-6)


def test_the_chord_bound_covers_the_arc_between_two_vertices():
    """|sin f - f sin h / h| <= h^3 / 12 for |f| <= h (the bound's along-chord term), on
    a grid of h up to MAX_TURN / 2 (and beyond); and ``fit_window`` on 5 exact vertices of
    a circle reports at least the true distance of its arc from their chords."""
    for h in np.linspace(1e-3, 0.5, 50):
        f = np.linspace(-h, h, 2001)
        assert np.max(np.abs(np.sin(f) - f * np.sin(h) / h)) <= h**3 / 12.0
    theta = np.linspace(0.0, 4 * 0.25, 5)
    vertices = np.column_stack([3.0 * np.cos(theta), 3.0 * np.sin(theta), np.zeros(5)])
    fit = fit_window(vertices, 17)
    true = 3.0 * (1.0 - math.cos(0.125))
    assert true <= fit.deviation <= true * 1.05


def test_long_runs_stream_in_a_bounded_window():
    """A clean helix of 9000 chords (several MAX_CHORDS windows, 7 turns): the first arc
    comes out before 2 MAX_CHORDS + 1 lines are read, consecutive arcs meet exactly at
    vertices, and together they cover the whole run within the budget."""
    rng = np.random.default_rng(4)
    vertices = _tessellated(rng, 17, 10.0, 0.005, 4.5, 0.0, pitch=0.3)
    lines = _lines(vertices)
    read = 0

    def source():
        nonlocal read
        for seg in lines:
            read += 1
            yield seg

    stream = fit_arcs(source(), TOL)
    first = next(stream)
    assert isinstance(first, ArcFit) and read <= 2 * arcfit.MAX_CHORDS + 1
    out = [first, *stream]
    arcs = _pieces(out, vertices)
    assert sum(len(run) - 1 for _, run in arcs) == len(lines)
    assert all(arc.fit_deviation <= BUDGET for arc, _ in arcs)


def _program(vertices: np.ndarray, mode: str = "G64 P0.01", feed: float = 6000.0) -> str:
    head = f"G21 G90 {mode} F{feed:g}\nG0 X{vertices[0, 0]:.6f} Y{vertices[0, 1]:.6f} " \
           f"Z{vertices[0, 2]:.6f}\n"
    return head + "".join(f"G1 X{x:.6f} Y{y:.6f} Z{z:.6f}\n" for x, y, z in vertices[1:]) \
        + "M2\n"


@pytest.mark.parametrize("plane, radius, chord, noise, pitch", [
    (17, 50.0, 0.05, 0.0, 0.0), (17, 2.0, 0.02, 0.002, 0.0), (18, 20.0, 0.1, 0.002, 0.5),
    (19, 300.0, 0.5, 0.001, 0.0), (19, 0.8, 0.01, 0.0, -0.1),
])
def test_planned_fitted_arcs_stay_within_the_tolerance_and_limits(plane, radius, chord,
                                                                  noise, pitch):
    """Planned through the blends: every setpoint within the tolerance of the programmed
    lines, axis acceleration and jerk within the limits, the end exactly the programmed
    one, and no slower than without the fit."""
    rng = np.random.default_rng(plane)
    vertices = _tessellated(rng, plane, radius, chord, min(300 * chord / radius, 2.0), noise,
                            pitch)
    segments = gcode.parse_text(_program(vertices)).segments
    planned = plan(segments, LIMITS, "smooth")
    rows = rows_of(planned)
    assert np.max(distance_to_program(rows.position, segments)) <= TOL + 1e-6
    acc, jerk = axis_fd(rows.position)
    assert acc <= LIMITS.accel * 1.01 and jerk <= LIMITS.jerk * 1.02
    assert np.array_equal(rows.position[-1], segments[-1].end)
    arcs = [s for b in planned.blocks for s in b.segments if isinstance(s, Arc)]
    assert arcs
    old = arcfit.MIN_CHORDS
    try:
        arcfit.MIN_CHORDS = 10**9
        unfitted = plan(segments, LIMITS, "smooth")
    finally:
        arcfit.MIN_CHORDS = old
    assert planned.duration <= unfitted.duration * (1.0 + 1e-9)


def test_the_r50_chord_arc_runs_like_the_exact_arc():
    """1000 chords of 0.05 mm on radius 50 mm (tests/test_blend_arcs.noisy_program, S =
    1e6): blended corner by corner it took 2.543 s with 13 feed minima; fitted it runs in
    the exact G3 arc's time (0.6906 s, planned here) with no feed minimum, and with
    +-0.002 mm of noise within 15 % of that."""
    exact = plan(gcode.parse_text("G21 G64 P0.01 F6000\nG1 X0 Y0\n"
                                  "G3 X42.073549 Y22.984885 I0 J50\nM2\n").segments,
                 LIMITS, "smooth")
    clean = plan(gcode.parse_text(noisy_program(0.0, 50.0)).segments, LIMITS, "smooth")
    assert clean.duration == pytest.approx(exact.duration, rel=1e-3)
    assert feed_minima(clean) == 0
    noisy = plan(gcode.parse_text(noisy_program(0.002, 50.0)).segments, LIMITS, "smooth")
    assert noisy.duration <= 1.15 * exact.duration


def test_g61_and_exact_stop_plan_the_programmed_lines():
    """The same tessellated arc under G61, or planned with exact_stop: no arc and no blend,
    one block per programmed line."""
    rng = np.random.default_rng(8)
    vertices = _tessellated(rng, 17, 5.0, 0.05, 1.0, 0.0)
    for text, stop in ((_program(vertices, "G61"), False), (_program(vertices), True)):
        segments = gcode.parse_text(text).segments
        planned = plan(segments, LIMITS, "smooth", exact_stop=stop)
        kinds = {type(s) for b in planned.blocks for s in b.segments}
        assert kinds == {Line}
        assert len(planned.blocks) == len(segments)


def test_jounce_check_passes_on_sampled_fitted_arcs(tmp_path):
    """`jounce plan` then `jounce check` on a tessellated helix in G18 with noise: the
    setpoints respect every limit (exit 0)."""
    rng = np.random.default_rng(21)
    vertices = _tessellated(rng, 18, 15.0, 0.05, 2.5, 0.002, pitch=0.4)
    program = tmp_path / "helix.ngc"
    program.write_text(_program(vertices))
    out = tmp_path / "helix.csv"
    runner = CliRunner()
    result = runner.invoke(jounce, ["plan", str(program), "-o", str(out), "-q"],
                           catch_exceptions=False)
    assert result.exit_code == 0, result.output
    result = runner.invoke(jounce, ["check", str(out)], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert "result: ok, every checked quantity within its limit" in result.output


def test_blends_next_to_fitted_arcs_use_the_tolerance_the_fit_leaves():
    """A noisy tessellated arc into a straight line at a 5 degree corner (the stiff
    machine of tests/test_blend_arcs.py, where such corners are blended): the corner gets
    one blend, within the tolerance less the fitted arc's deviation (and using most of
    that), and the setpoints stay within the tolerance of the programmed lines."""
    rng = np.random.default_rng(9)
    vertices = _tessellated(rng, 17, 10.0, 0.05, 1.0, 0.003)
    direction = vertices[-1] - vertices[-2]
    direction /= np.linalg.norm(direction)
    c, s = math.cos(math.radians(5)), math.sin(math.radians(5))
    turned = np.array([c * direction[0] - s * direction[1], s * direction[0] + c * direction[1],
                       0.0])
    vertices = np.vstack([vertices, vertices[-1] + 5.0 * turned])
    segments = gcode.parse_text(_program(vertices)).segments
    fitted = [s for s in fit_arcs(segments, TOL) if isinstance(s, ArcFit)]
    assert len(fitted) == 1 and 0.0 < fitted[0].fit_deviation <= BUDGET
    planned = plan(segments, STIFF, "smooth")
    blends = [s for b in planned.blocks for s in b.segments if isinstance(s, Blend)]
    assert len(blends) == 1
    left = TOL - fitted[0].fit_deviation
    assert 0.9 * left <= blends[0].deviation() <= left + 1e-9
    rows = rows_of(planned)
    assert np.max(distance_to_program(rows.position, segments)) <= TOL + 1e-6
