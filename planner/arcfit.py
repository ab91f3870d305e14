"""Tessellated arcs: runs of short G1 chords on one circle or helix become one ``Arc``.

What lives here: ``fit_arcs``, a streaming pass over the segments (run by
``planner.blend.blend_corners`` in G64 mode, before CAM noise is merged) that finds
maximal runs of consecutive feed lines whose vertices lie on one circle or helix in the
G17, G18 or G19 plane and replaces each by an ``ArcFit`` (a ``gcode.segments.Arc`` that
carries its distance from the programmed lines); ``fit_window`` (the fit and its
deviation bound for one run of vertices). What does not: blending the small tangent kinks
where fitted arcs meet each other and the remaining lines (``planner.blend`` does that,
with the tolerance the fit leaves), or planning the feed (the lookahead, as for a
programmed G2 / G3).

Why. CAM programs write circles and arcs as thousands of chords of a few hundredths of a
mm. Blended corner by corner, each tiny blend turns by the chord angle within half a
chord, its snap term (about turn / d^3, ``planner.caps``) caps the feed low at every
corner, and the feed goes up and down along the curve. The arc through the chords has
constant curvature and runs at its own cap, like the G2 / G3 the CAM system could have
written.

Which lines. Consecutive lines of one run: feed moves (not rapids) in G64 (not
``exact_stop``, not G61), turning no rotary axis, with the same feed and the same
``blend_tol``, each starting where the previous one ended (zero-length lines inside a run
are dropped, as the CAM-noise merge drops them). Under ``--exact-stop`` nothing is fitted
(``blend_corners`` passes the program through).

The fit, in one plane (axes p, q, normal n). The arc starts and ends exactly at the run's
first and last vertex a and b and is a true circle (no spiral: the planner's arc tangent
and curvature assume a constant radius, and a spiral's radius change would show as a
kink where two fitted arcs meet), so its centre lies on the bisector of a and b:
c = m + t u (m the middle of a and b, u the in-plane unit normal of b - a). For every
vertex |x_i - c|^2 = |a - c|^2 is linear in t, 2 t (x_i - m) . u = |x_i - m|^2 - |a - m|^2,
and its least-squares solution is refined by one Gauss-Newton step of the geometric fit
(least squares of |x_i - c| - r(t), r(t)^2 = |a - m|^2 + t^2). The normal coordinate goes
linearly in the angle from a's to b's (a helix, or a plane arc where they are equal). The
sweep is the sum of the vertex angle steps about c, which must all have one sign (the
chords go one way round), each at most ``MAX_TURN`` and together at most ``MAX_SWEEP``;
the radius at most ``MAX_RADIUS``. The centre, plane and sweep follow the interpreter's
G2 / G3 (``gcode.segments.Arc``: centre's normal coordinate that of the start, sweep
signed, positive counter-clockwise in the plane's (first, second) axes).

Deviation (a bound, both ways). Vertex i lies at eps_i = |v_i - H(theta_i)| from the
arc's point H(theta_i) at its own angle (radial and normal residual; 0 at the ends). On
chord i, from v_i to v_(i+1), with angle step D = 2 h, every arc point H(theta) is within

    b_i = r (1 - cos h) + r h^3 / 12 + max(eps_i, eps_(i+1))

of the chord: H(theta) is within r (1 - cos h) radially and r h^3 / 12 along the chord
(|sin f - f sin h / h| <= h^3 / 12 for |f| <= h) of the point of the perfect chord
H(theta_i) -> H(theta_(i+1)) at the same share s of the angle (the normal coordinate is
linear in s on both), and that point is within max(eps_i, eps_(i+1)) of the programmed
chord's point at s. So the arc lies within d_fit = max_i b_i of the programmed polyline,
and every vertex within d_fit of the arc.

Share of the tolerance. A run is fitted when d_fit <= ``FIT_SHARE`` (half) of its
tolerance tol (``blend_tol``, else the machine's default). The arc reports d_fit
(``ArcFit.fit_deviation``); ``blend_corners`` blends the corners next to it within
tol - d_fit of the fitted arc (as for a merged line, ``MERGE_SHARE``), so fit and blend
together stay within tol of the programmed lines. Half, as for merged lines: CAM noise of
up to about a quarter of the tolerance still fits (the arc's ends sit on two noisy
vertices, which can double a residual), and the blends at the arc's ends keep at least
half the tolerance.

Nearly straight runs are left alone: an arc whose own sagitta r (1 - cos(sweep / 2)) is at
most ``STRAIGHT_SHARE`` of the tolerance is as well served by the CAM-noise merge (lines
within that share), and one whose sagitta is at most ``SIGNIFICANCE`` (4) times its largest
vertex residual has not resolved a curvature above the noise: a noisy straight path fits
circles of a few mm radius within the budget here and there, and replacing its merged
lines by those would slow it down. Except where such a run goes on round the circle of
the arc fitted just before it (``_continues``): the short tail a run often ends with.

Finding the runs. The lines are held in a window of at most ``2 MAX_CHORDS`` lines. For
every start vertex and plane a vectorised screen fits all windows of ``MIN_CHORDS`` chords
at once (the Kasa fit in closed form, or the chord line for nearly straight windows): a run
can only go on while each of its windows lies within sqrt(5) d (the least-squares bound
for 5 points) of some circle, so a run is searched only within a stretch of windows that
pass. From a start, windows of 4, 8, 16, ... chords are fitted up to the stretch's end (or
``MAX_CHORDS``) and the longest that fits is found by bisection between the longest
passing and the shortest failing size, then the next ``_BEYOND`` (8) ends are tried too
(the arc goes through its end vertex exactly, so a noisy one can end a run early). A fitted run is replaced by its arc and the search
goes on from its last vertex; a run too straight to fit keeps its lines and the search
goes on after it; elsewhere the next line is passed on. The fitted arc reports the source
line of its first programmed line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Iterator

import numpy as np

from gcode.segments import PLANES, Arc, Line

#: Share of the tolerance the fitted arc may lie from the programmed lines.
FIT_SHARE = 0.5
#: Share of the tolerance below which an arc's own sagitta counts as straight (the
#: CAM-noise merge's share, ``planner.blend.MERGE_SHARE``).
STRAIGHT_SHARE = 0.5
#: An arc's sagitta must exceed its largest vertex residual this many times.
SIGNIFICANCE = 4.0
MIN_CHORDS = 4
MAX_CHORDS = 2048
#: Largest angle (rad) one chord may span about the fitted centre.
MAX_TURN = 0.3
#: Largest sweep (rad) of one fitted arc.
MAX_SWEEP = math.pi
#: Largest radius (mm) fitted; flatter runs are left to the CAM-noise merge.
MAX_RADIUS = 1.0e4
_SCREEN = math.sqrt(MIN_CHORDS + 1.0)  # least-squares residual bound of the screen windows
_HARD = 4.0  # a window this many times over the budget ends the doubling
_BEYOND = 8  # ends tried past the longest run the bisection finds


@dataclass(frozen=True)
class ArcFit(Arc):
    """An arc fitted through a run of programmed lines; ``fit_deviation`` (mm) bounds its
    distance from them (module docstring)."""

    fit_deviation: float = 0.0


@dataclass(frozen=True)
class Fit:
    """One fitted run of vertices: centre (in-plane coordinates set, normal that of the
    first vertex), signed sweep (rad), mean radius (mm), deviation bound d_fit (mm) and
    the largest vertex residual eps (mm)."""

    center: np.ndarray
    sweep: float
    radius: float
    deviation: float
    residual: float

    @property
    def sagitta(self) -> float:
        """Largest distance (mm) of the arc from the chord between its ends."""
        return self.radius * (1.0 - math.cos(0.5 * abs(self.sweep)))


def _eligible(seg) -> bool:
    return (isinstance(seg, Line) and not seg.rapid and not seg.exact_stop
            and seg.rotary is None and seg.feed is not None)


def fit_window(points: np.ndarray, plane: int,
               centre: np.ndarray | None = None) -> Fit | None:
    """The arc (module docstring) through ``points`` (m, 3) mm, m >= 3, in ``plane``
    (17, 18, 19), or None where no arc goes round them one way within the angle and
    radius bounds. ``Fit.deviation`` is the bound d_fit. With ``centre`` (a point, (3,)
    mm) the arc's centre lies on the line through the first point and ``centre``'s
    in-plane position: it leaves the first point along the tangent of a circle about
    ``centre`` (the arc before it)."""
    p, q, n = PLANES[plane]
    a, b = points[0], points[-1]
    mx, my = 0.5 * (a[p] + b[p]), 0.5 * (a[q] + b[q])
    ex, ey = b[p] - a[p], b[q] - a[q]
    half2 = 0.25 * (ex * ex + ey * ey)  # |a - m|^2
    if not half2 > 0.0:
        return None
    ux, uy = -ey / (2.0 * math.sqrt(half2)), ex / (2.0 * math.sqrt(half2))
    x, y = points[:, p] - mx, points[:, q] - my
    if centre is not None:
        # c = m + t u on the line a + s w (w = centre - a): (m - a + t u) x w = 0.
        wx, wy = centre[p] - a[p], centre[q] - a[q]
        cross = ux * wy - uy * wx
        if abs(cross) <= 1e-12 * math.hypot(wx, wy):
            return None
        t = -((mx - a[p]) * wy - (my - a[q]) * wx) / cross
        return _arc_fit(points, plane, mx, my, ux, uy, t, half2)
    # Centre c = t u on the bisector (coordinates from m): |x_i - c|^2 = |a - c|^2 is
    # linear in t, 2 t (x_i . u) = |x_i|^2 - |a - m|^2 (a . u = 0); least squares in t.
    g = 2.0 * (x * ux + y * uy)
    gg = float(g @ g)
    if not gg > 0.0:
        return None
    t = float(g @ (x * x + y * y - half2)) / gg
    # One Gauss-Newton step of the geometric fit: f_i(t) = |x_i - t u| - sqrt(|a - m|^2 + t^2).
    dx, dy = x - t * ux, y - t * uy
    d = np.hypot(dx, dy)
    r = math.sqrt(half2 + t * t)
    if not (np.all(d > 0.0) and r < MAX_RADIUS):
        return None
    df = -(dx * ux + dy * uy) / d - t / r
    dd = float(df @ df)
    if dd > 0.0:
        t -= float(df @ (d - r)) / dd
    return _arc_fit(points, plane, mx, my, ux, uy, t, half2)


def _arc_fit(points: np.ndarray, plane: int, mx: float, my: float, ux: float, uy: float,
             t: float, half2: float) -> Fit | None:
    """The ``Fit`` of ``points`` about the centre m + t u (``fit_window``), or None."""
    p, q, n = PLANES[plane]
    a, b = points[0], points[-1]
    r = math.sqrt(half2 + t * t)
    if not r < MAX_RADIUS:
        return None
    dx, dy = points[:, p] - (mx + t * ux), points[:, q] - (my + t * uy)
    d = np.hypot(dx, dy)
    theta = np.arctan2(dy, dx)
    steps = np.diff(theta)
    steps = (steps + math.pi) % (2.0 * math.pi) - math.pi
    sign = 1.0 if steps[0] > 0.0 else -1.0
    turn = steps * sign
    if not (np.all(turn > 0.0) and np.all(turn <= MAX_TURN)):
        return None
    sweep = float(steps.sum())
    if abs(sweep) > MAX_SWEEP:
        return None
    share = np.concatenate(([0.0], np.cumsum(steps))) / sweep
    normal = points[:, n] - (a[n] * (1.0 - share) + b[n] * share)
    eps = np.hypot(d - r, normal)
    eps[0] = eps[-1] = 0.0  # the ends lie on the arc by construction
    h = 0.5 * turn
    chord = r * (1.0 - np.cos(h)) + r * h**3 / 12.0 + np.maximum(eps[:-1], eps[1:])
    center = np.array(a, dtype=float)
    center[p], center[q] = mx + t * ux, my + t * uy
    return Fit(center, sweep, r, float(chord.max()), float(eps.max()))


def _screen(points: np.ndarray, plane: int, limit: float) -> np.ndarray:
    """For every window of ``MIN_CHORDS`` chords of ``points`` (N, 3), N > MIN_CHORDS:
    whether it lies within ``limit`` of a circle (the Kasa fit, or the line through its end
    points for nearly straight windows) in ``plane``, its normal coordinate within
    ``limit`` of linear along the chords. Shape (N - MIN_CHORDS,)."""
    p, q, n = PLANES[plane]
    w = np.lib.stride_tricks.sliding_window_view(points, MIN_CHORDS + 1, axis=0)  # (k, 3, 5)
    x, y, zn = w[:, p, :], w[:, q, :], w[:, n, :]
    x = x - x.mean(axis=1, keepdims=True)
    y = y - y.mean(axis=1, keepdims=True)
    z = x * x + y * y
    sxx, sxy, syy = (x * x).sum(1), (x * y).sum(1), (y * y).sum(1)
    sxz, syz = (x * z).sum(1), (y * z).sum(1)
    det = sxx * syy - sxy * sxy
    with np.errstate(divide="ignore", invalid="ignore"):
        cx = 0.5 * (sxz * syy - syz * sxy) / det
        cy = 0.5 * (syz * sxx - sxz * sxy) / det
        r = np.sqrt(np.maximum(z.mean(axis=1) + cx * cx + cy * cy, 0.0))
        circle = np.abs(np.hypot(x - cx[:, None], y - cy[:, None]) - r[:, None]).max(axis=1)
        ex, ey = x[:, -1] - x[:, 0], y[:, -1] - y[:, 0]
        length = np.hypot(ex, ey)
        line = (np.abs((x - x[:, :1]) * ey[:, None] - (y - y[:, :1]) * ex[:, None])
                .max(axis=1) / length)
        seg = np.linalg.norm(np.diff(w, axis=2), axis=1)
        along = np.concatenate([np.zeros((len(w), 1)), np.cumsum(seg, axis=1)], axis=1)
        share = along / along[:, -1:]
        normal = np.abs(zn - (zn[:, :1] * (1.0 - share) + zn[:, -1:] * share)).max(axis=1)
    planar = np.nan_to_num(np.fmin(circle, line), nan=np.inf) <= limit
    return planar & (length > 0.0) & (np.nan_to_num(normal, nan=np.inf) <= limit)


class _Runs:
    """The search over one window of vertices (module docstring)."""

    def __init__(self, points: np.ndarray, budget: float):
        self.points, self.budget = points, budget
        count = len(points) - 1  # chords
        self.stretch = {}
        if count < MIN_CHORDS:
            return
        for plane in PLANES:
            ok = _screen(points, plane, _SCREEN * budget)
            # reach[i]: the last vertex a run from vertex i may use in this plane
            fail = np.flatnonzero(~ok)
            nxt = np.searchsorted(fail, np.arange(len(ok)))
            first_fail = np.append(fail, len(ok))[nxt]
            reach = first_fail + MIN_CHORDS - 1
            reach[~ok] = -1
            self.stretch[plane] = reach

    def candidates(self) -> np.ndarray:
        """Start vertices at which some plane's screen passes, ascending."""
        if not self.stretch:
            return np.zeros(0, dtype=int)
        return np.flatnonzero(np.any(np.stack([r >= 0 for r in self.stretch.values()]), 0))

    def _try(self, start: int, chords: int, plane: int, centre) -> Fit | None:
        return fit_window(self.points[start:start + chords + 1], plane, centre)

    def _top(self, start: int, last: int, plane: int) -> int:
        reach = self.stretch.get(plane)
        if reach is None or start >= len(reach) or reach[start] < 0:
            return 0
        return min(int(reach[start]), last, start + MAX_CHORDS) - start

    def longest(self, start: int, last: int,
                prev: tuple[Fit, int] | None = None) -> tuple[int, int, Fit] | None:
        """The longest run from vertex ``start`` (ending at vertex <= ``last``) that fits
        within the budget in some plane: (chords, plane, fit), or None. Where the arc
        ``prev`` (fit, plane) ends at ``start``, an arc leaving along its tangent comes
        first (two fitted arcs of one circle then meet without a kink)."""
        if prev is not None:
            top = self._top(start, last, prev[1])
            if top >= MIN_CHORDS:
                found = self._longest_in(start, top, prev[1], prev[0].center)
                if found is not None:
                    return found[0], prev[1], found[1]
        best = None
        for plane in self.stretch:
            top = self._top(start, last, plane)
            if top < MIN_CHORDS or (best is not None and top <= best[0]):
                continue
            found = self._longest_in(start, top, plane)
            if found is not None and (best is None or found[0] > best[0]):
                best = (found[0], plane, found[1])
        return best

    def _longest_in(self, start: int, top: int, plane: int,
                    centre: np.ndarray | None = None) -> tuple[int, Fit] | None:
        good, bad = None, None
        size = MIN_CHORDS
        while True:
            fit = self._try(start, size, plane, centre)
            if fit is not None and fit.deviation <= self.budget:
                good, bad = (size, fit), None
            else:
                bad = bad or size
                # Clearly off: longer runs will not fit either. (Short windows of noisy
                # vertices fit loose circles, or none going one way round, while a longer
                # one fits the true circle: soft failures go on doubling.)
                if fit is not None and fit.deviation > _HARD * self.budget:
                    break
            if size == top:
                break
            size = min(2 * size, top)
        if good is None:
            return None
        lo = good[0]
        hi = bad if bad is not None and bad > lo else None
        while hi is not None and hi - lo > 1:
            mid = (lo + hi) // 2
            fit = self._try(start, mid, plane, centre)
            if fit is not None and fit.deviation <= self.budget:
                lo, good = mid, (mid, fit)
            else:
                hi = mid
        # The arc passes exactly through its last vertex, so one noisy vertex can end it
        # early: try the next few ends as well.
        for size in range(lo + 2, min(lo + _BEYOND, top) + 1):
            fit = self._try(start, size, plane, centre)
            if fit is not None and fit.deviation <= self.budget:
                good = (size, fit)
        return good


def _arc(lines: list[Line], fit: Fit, plane: int) -> ArcFit:
    first, last = lines[0], lines[-1]
    return ArcFit(first.start, last.end, fit.center, plane, fit.sweep, first.feed,
                  first.line, blend_tol=first.blend_tol, fit_deviation=fit.deviation)


def _continues(fit: Fit, plane: int, prev: tuple[Fit, int] | None) -> bool:
    """Whether ``fit`` goes on round the circle of the arc ``prev`` (fit, plane) that ends
    at its first vertex: same plane and sense, centre and radius within a quarter of the
    radius (a short noisy tail fixes its centre loosely)."""
    if prev is None or prev[1] != plane or (fit.sweep > 0.0) != (prev[0].sweep > 0.0):
        return False
    last = prev[0]
    return (float(np.linalg.norm(fit.center - last.center)) + abs(fit.radius - last.radius)
            <= 0.25 * last.radius)


def _fitted(lines: list[Line], tol: float, final: bool,
            state: list) -> Iterator[Line | ArcFit]:
    """Replace the fitting runs of ``lines`` (one run of eligible, connected lines) and
    yield them; with ``final`` False only as far as a full ``MAX_CHORDS`` run remains
    ahead of every start, and the lines not yet decided stay in ``lines``. ``state[0]``:
    the (fit, plane) of the arc that ends at the first line's start, or None."""
    points = np.array([lines[0].start] + [seg.end for seg in lines])
    budget = FIT_SHARE * tol
    runs = _Runs(points, budget)
    starts = runs.candidates()
    count = len(lines)
    stop = count if final else count - MAX_CHORDS
    i = 0
    while i < stop:
        k = int(np.searchsorted(starts, i))
        nxt = int(starts[k]) if k < len(starts) else count
        if nxt > i:  # no run can start before ``nxt``
            nxt = min(nxt, stop)
            yield from lines[i:nxt]
            i, state[0] = nxt, None
            continue
        found = runs.longest(i, count, state[0])
        if found is None:
            yield lines[i]
            i, state[0] = i + 1, None
            continue
        chords, plane, fit = found
        if fit.sagitta <= max(STRAIGHT_SHARE * tol, SIGNIFICANCE * fit.residual) and \
                not _continues(fit, plane, state[0]):
            yield from lines[i:i + chords]
            state[0] = None
        else:
            yield _arc(lines[i:i + chords], fit, plane)
            state[0] = (fit, plane)
        i += chords
    del lines[:i]


def fit_arcs(segments: Iterable, default_tol: float) -> Iterator:
    """Stream ``segments`` with every run of feed lines that lies on one circle or helix
    within ``FIT_SHARE`` of its tolerance (``blend_tol``, else ``default_tol``) replaced by
    an ``ArcFit`` from the run's first vertex to its last (module docstring). Other
    segments, and the lines of runs that do not fit, pass through unchanged."""
    run: list[Line] = []
    state: list = [None]
    for seg in segments:
        if _eligible(seg) and seg.length >= 1e-9:
            if run and seg.feed == run[0].feed and seg.blend_tol == run[0].blend_tol \
                    and np.array_equal(seg.start, run[-1].end):
                run.append(seg)
                if len(run) >= 2 * MAX_CHORDS:
                    yield from _fitted(run, run[0].blend_tol or default_tol, False, state)
                continue
            if run:
                yield from _fitted(run, run[0].blend_tol or default_tol, True, state)
            run = [seg]
            continue
        if run and _eligible(seg):  # a zero-length line inside a run
            continue
        if run:
            yield from _fitted(run, run[0].blend_tol or default_tol, True, state)
            run = []
        state[0] = None
        yield seg
    if run:
        yield from _fitted(run, run[0].blend_tol or default_tol, True, state)
