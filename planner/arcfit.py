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
``exact_stop``, not G61), turning no rotary axis and not moving E, with the same feed and
the same ``blend_tol``, each starting where the previous one ended (zero-length lines inside a run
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
``MAX_CHORDS``); past a fitting size, two failing sizes or one clearly off (``_HARD``
times the budget) end the doubling (before one, short windows of noisy vertices may fit
no arc going one way round while longer ones do). Between the longest fitting size and
the next failing one the longest fitting size is found 16 sizes at a time, then on runs of
at least ``_LONG`` (32) chords the next ``_BEYOND`` (8) ends are tried too (the arc goes
through its end vertex exactly, so a noisy one can end a run early). The windows of 4, 8,
16 and 32 chords, and those of 5-7 (between the first two), are fitted for the searched
starts of ``_BLOCK`` (256) vertices at once, the others for one start and all its candidate
ends at once (``_Fits``: the compiled kernel's ``fit_windows`` where it is built, else
numpy). With numpy a window's numbers do not depend on the starts fitted beside it, only
on the sizes fitted with it (the sums along a window run over the longest's width), so
each table holds the sizes of one call of the search; the kernel fits each window over its
own vertices alone, so there they depend on nothing else. The two agree to rounding.
Where the arc before ends at the start, an arc leaving along its tangent is searched first
(arcs of one circle then meet without a kink). A fitted run is replaced by its arc and the
search goes on from its last vertex; a run too straight or not worth fitting keeps its
lines and the search goes on after it; elsewhere the next line is passed on. The fitted
arc reports the source line of its first programmed line.

Worth it. With the machine's limits, a run is searched only near a corner whose two-line
blend (estimated from ``planner.blend``'s shape table, ``_corner_caps``) would hold the
feed below 90 % of the programmed one, and an arc is kept only where the blends of its
lines, as the CAM-noise merge leaves them, would hold the feed below 90 % of the arc's own
cap (``_worth``): elsewhere the arc gains nothing, and the blends at its ends (next to an
arc they cost the planner several times a line's) cost planning time.
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass
from typing import Iterable, Iterator

import numpy as np

from gcode.segments import PLANES, Arc, Line

from .kernel import kernel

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
_BEYOND = 8  # ends tried past the longest run the bisection finds ...
_LONG = 32  # ... if it has at least this many chords
_TABLED = (4, 8, 16, 32)  # window sizes fitted for _BLOCK starts at once (``_Runs``)
# ... and the sizes between the first two that one search fits together (``_longest_in``;
# longer runs of sizes cost more to table than the searches that need them)
_BETWEEN = {(5, 6, 7)}
_BLOCK = 256
_CORNER = 1.0


class KeptCaps:
    """An arc whose ``planner.caps.segment_caps`` are kept per limits, as its own ``caps``
    (which ``planner.lookahead.segment_limits`` takes): the planner asks for them at every
    run it tries (``planner.blend`` runs a corner next to an arc both ways, and the next
    corner again) and in its lookahead, and they are a pure function of the arc and the
    limits, so a repeat is the very same ``Caps``."""

    def caps(self, limits):
        kept = self.__dict__.get("_kept_caps")
        if kept is None or kept[0] is not limits:
            if kept is None or not _same_limits(kept[0], limits):
                from .caps import segment_caps  # caps imports the blend, which imports this

                kept = (limits, segment_caps(self, limits))
            # kept under the limits asked with: an arc fitted in the reading process
            # (``cli.stages``) comes with its caps for that process's equal limits
            kept = self.__dict__["_kept_caps"] = (limits, kept[1])
        return kept[1]


def _same_limits(kept, limits) -> bool:
    """``kept == limits``, the last pair found equal remembered: the arcs of one message
    from the reading process share one copy of its limits (one pickle), which the main
    process's limits then equal without comparing every field again."""
    if _EQUAL_LIMITS[0] is kept and _EQUAL_LIMITS[1] is limits:
        return True
    if kept != limits:
        return False
    _EQUAL_LIMITS[:] = kept, limits
    return True


_EQUAL_LIMITS: list = [None, None]


@dataclass(frozen=True)
class ArcFit(KeptCaps, Arc):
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
            and seg.rotary is None and seg.extrude is None and seg.feed is not None)


def fit_window(points: np.ndarray, plane: int,
               centre: np.ndarray | None = None) -> Fit | None:
    """The arc (module docstring) through ``points`` (m, 3) mm, m >= 3, in ``plane``
    (17, 18, 19), or None where no arc goes round them one way within the angle and
    radius bounds. ``Fit.deviation`` is the bound d_fit. With ``centre`` (a point, (3,)
    mm) the arc's centre lies on the line through the first point and ``centre``'s
    in-plane position: it leaves the first point along the tangent of a circle about
    ``centre`` (the arc before it)."""
    fits = _Fits(points, np.array([0]), np.array([len(points) - 1]), plane, centre)
    return fits.fit(0)


class _Fits:
    """``fit_window`` for the windows ``points[i:i + k + 1]`` of every (i, k) in
    ``starts`` and ``sizes`` (K,) at once: ``deviation`` (K,) is d_fit (inf where there is
    no arc), ``residual`` the largest vertex residual eps, ``sweep``, ``radius``, ``cx``
    and ``cy`` the centre's in-plane coordinates, ``start`` (K, 3) the first vertices.

    The compiled kernel's ``fit_windows`` where it is there (``planner.kernel``): each
    window on its own, its sums along its own vertices. Else numpy: each quantity a
    (K, W + 1) array over the longest window, masked beyond each window's end, its sums
    over that width (which they depend on to rounding). The two agree to rounding."""

    def __init__(self, points: np.ndarray, starts: np.ndarray, sizes: np.ndarray, plane: int,
                 centre: np.ndarray | None):
        p, q, n = PLANES[plane]
        self.plane = plane
        self.start = points[starts]
        if kernel is not None:
            fitted = np.empty((6, len(sizes)))
            kernel.fit_windows(np.ascontiguousarray(points, dtype=float),
                               np.ascontiguousarray(starts, dtype=np.int64),
                               np.ascontiguousarray(sizes, dtype=np.int64), p, q, n,
                               None if centre is None else (float(centre[p]), float(centre[q])),
                               MAX_TURN, MAX_SWEEP, MAX_RADIUS, fitted)
            self.deviation, self.residual, self.sweep, self.radius, self.cx, self.cy = fitted
            return
        rows = np.arange(len(sizes))
        j = np.arange(int(sizes.max()) + 1)
        inside = j <= sizes[:, None]
        steps_in = inside[:, 1:]
        index = np.minimum(starts[:, None] + j, len(points) - 1)
        px, py, pn = points[index, p], points[index, q], points[index, n]  # (K, W + 1)
        ap, aq, an = px[:, 0], py[:, 0], pn[:, 0]
        bp, bq, bn = px[rows, sizes], py[rows, sizes], pn[rows, sizes]
        with np.errstate(all="ignore"):
            mx, my = 0.5 * (ap + bp), 0.5 * (aq + bq)
            ex, ey = bp - ap, bq - aq
            half2 = 0.25 * (ex * ex + ey * ey)  # |a - m|^2
            span = np.sqrt(4.0 * half2)  # |b - a|
            ux, uy = -ey / span, ex / span
            if centre is not None:
                # c = m + t u on the line a + s w (w = centre - a): (m - a + t u) x w = 0.
                wx, wy = centre[p] - ap, centre[q] - aq
                cross = ux * wy - uy * wx
                t = -((mx - ap) * wy - (my - aq) * wx) / cross
                t = np.where(np.abs(cross) > 1e-12 * np.hypot(wx, wy), t, np.nan)
            else:
                # Centre c = m + t u on the bisector: |x_i - c|^2 = |a - c|^2 is linear in
                # t, 2 t (x_i - m) . u = |x_i - m|^2 - |a - m|^2 ((a - m) . u = 0);
                # least squares in t.
                x, y = px - mx[:, None], py - my[:, None]
                g = np.where(inside, 2.0 * (x * ux[:, None] + y * uy[:, None]), 0.0)
                t = (g * (x * x + y * y - half2[:, None])).sum(1) / (g * g).sum(1)
                # One Gauss-Newton step of the geometric fit:
                # f_i(t) = |x_i - m - t u| - sqrt(|a - m|^2 + t^2).
                dx, dy = x - (t * ux)[:, None], y - (t * uy)[:, None]
                d = np.hypot(dx, dy)
                r = np.sqrt(half2 + t * t)
                df = np.where(inside, -(dx * ux[:, None] + dy * uy[:, None]) / d
                              - (t / r)[:, None], 0.0)
                dd = (df * df).sum(1)
                t = t - np.where(dd > 0.0, (df * np.where(inside, d - r[:, None], 0.0)).sum(1)
                                 / dd, 0.0)
            r = np.sqrt(half2 + t * t)
            cx, cy = mx + t * ux, my + t * uy
            dx, dy = px - cx[:, None], py - cy[:, None]
            d = np.hypot(dx, dy)
            steps = np.diff(np.arctan2(dy, dx), axis=1)
            steps = np.where(steps_in, (steps + math.pi) % (2.0 * math.pi) - math.pi, 0.0)
            sign = np.where(steps[:, 0] > 0.0, 1.0, -1.0)
            turn = steps * sign[:, None]
            one_way = np.where(steps_in, (turn > 0.0) & (turn <= MAX_TURN), True).all(1)
            sweep = steps.sum(1)
            share = np.concatenate([np.zeros((len(sizes), 1)), np.cumsum(steps, 1)], 1) \
                / sweep[:, None]
            normal = pn - (an[:, None] * (1.0 - share) + bn[:, None] * share)
            eps = np.where(inside, np.hypot(d - r[:, None], normal), 0.0)
            eps[:, 0] = 0.0  # the ends lie on the arc by construction
            eps[rows, sizes] = 0.0
            h = 0.5 * turn
            chord = np.where(steps_in, r[:, None] * (1.0 - np.cos(h)) + r[:, None] * h**3 / 12.0
                             + np.maximum(eps[:, :-1], eps[:, 1:]), 0.0)
            deviation = chord.max(1)
            ok = (half2 > 0.0) & np.isfinite(t) & (r < MAX_RADIUS) & one_way \
                & (np.abs(sweep) <= MAX_SWEEP) & np.isfinite(deviation)
        self.deviation = np.where(ok, deviation, np.inf)
        self.residual = eps.max(1)
        self.sweep, self.radius, self.cx, self.cy = sweep, r, cx, cy

    def fit(self, k: int) -> Fit | None:
        """The ``Fit`` of window k, or None."""
        if not np.isfinite(self.deviation[k]):
            return None
        p, q, _ = PLANES[self.plane]
        center = np.array(self.start[k], dtype=float)
        center[p], center[q] = self.cx[k], self.cy[k]
        return Fit(center, float(self.sweep[k]), float(self.radius[k]),
                   float(self.deviation[k]), float(self.residual[k]))


def _screen(points: np.ndarray, plane: int, limit: float) -> np.ndarray:
    """For every window of ``MIN_CHORDS`` chords of ``points`` (N, 3), N > MIN_CHORDS:
    whether it lies within ``limit`` of a circle (the Kasa fit, or the line through its end
    points for nearly straight windows) in ``plane``, its normal coordinate within
    ``limit`` of linear along the chords. Shape (N - MIN_CHORDS,). The compiled kernel's
    ``screen`` where it is there (the same formulas in their order: the same floats)."""
    p, q, n = PLANES[plane]
    if kernel is not None:
        return np.frombuffer(kernel.screen(np.ascontiguousarray(points, dtype=float), p, q, n,
                                           limit), dtype=bool)
    planar, length, normal = _screen_values(points, plane)
    return (planar <= limit) & (length > 0.0) & (normal <= limit)


def _screen_values(points: np.ndarray, plane: int) -> tuple[np.ndarray, ...]:
    """``_screen``'s numbers per window: the distance from the nearer of the circle and the
    line (inf where neither is a number), the length between its ends and the normal
    coordinate's distance from linear (inf where it is no number)."""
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
    return (np.nan_to_num(np.fmin(circle, line), nan=np.inf), length,
            np.nan_to_num(normal, nan=np.inf))


class _Runs:
    """The search over one window of vertices (module docstring)."""

    def __init__(self, points: np.ndarray, budget: float):
        self.points, self.budget = points, budget
        self.contiguous = np.ascontiguousarray(points, dtype=float)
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
        self.count = count
        self.table: dict = {}  # (plane, sizes, block) -> (starts, their _Fits)
        self.wanted: np.ndarray | None = None  # the starts searched, once known

    def candidates(self, slow: np.ndarray | None = None) -> np.ndarray:
        """Start vertices at which some plane's screen passes, ascending; with ``slow``
        (ascending vertex indices) only those whose stretch has one of them inside."""
        if not self.stretch:
            return np.zeros(0, dtype=int)
        ok = np.zeros(len(next(iter(self.stretch.values()))), dtype=bool)
        for reach in self.stretch.values():
            if slow is None:
                ok |= reach >= 0
            else:
                start = np.arange(len(reach))
                after = np.searchsorted(slow, start, side="right")
                first = np.append(slow, np.iinfo(np.int64).max)[after]
                ok |= (reach >= 0) & (first < reach)
        self.wanted = np.flatnonzero(ok)
        return self.wanted

    def _batch(self, start: int, sizes, plane: int, centre):
        """Deviations (K,) of the windows of ``sizes`` chords from ``start``, and a
        function of k giving window k's ``Fit``."""
        if centre is None and all(size in _TABLED for size in sizes):
            found = [self._tabled(plane, (size,), start) for size in sizes]
            return (np.array([fits.deviation[row] for fits, row in found]),
                    lambda k: found[k][0].fit(found[k][1]))
        key = tuple(int(size) for size in sizes)
        if centre is None and key in _BETWEEN:
            fits, row = self._tabled(plane, key, start)
            rows = row + len(fits.deviation) // len(key) * np.arange(len(key))
            return fits.deviation[rows], lambda k: fits.fit(int(rows[k]))
        sizes = np.asarray(sizes, dtype=int)
        fits = _Fits(self.points, np.full(len(sizes), start), sizes, plane, centre)
        return fits.deviation, fits.fit

    def _tabled(self, plane: int, sizes: tuple, start: int) -> tuple[_Fits, int]:
        """The windows of each of ``sizes`` chords from the search's starts in the
        ``_BLOCK`` vertices around ``start`` (``candidates``, where the plane's stretch
        holds the longest), fitted at once (the short windows of the doubling, where most
        searches end, and the sizes between them), and the row of ``start``'s first: row
        k * n + i is size k from the table's start i (n starts). With numpy the windows of
        one call share its width (that of its longest), which the sums along a window
        depend on to rounding, so a table holds the sizes one search fits together and
        gives each window the very floats of fitting them from its start alone (as a start
        the table does not hold is). The kernel's floats for a window are its own, whatever
        is fitted beside it: there the tables give them too."""
        block = start // _BLOCK
        key = (plane, sizes, block)
        kept = self.table.get(key)
        if kept is None:
            lo, hi = block * _BLOCK, min((block + 1) * _BLOCK, self.count - min(sizes) + 1)
            if self.wanted is None:
                starts = np.arange(lo, hi)
            else:
                starts = self.wanted[np.searchsorted(self.wanted, lo):
                                     np.searchsorted(self.wanted, hi)]
                reach = self.stretch[plane][starts]
                top = np.minimum(np.minimum(reach, self.count), starts + MAX_CHORDS) - starts
                starts = starts[(reach >= 0) & (top >= max(sizes))]
            fits = _Fits(self.points, np.tile(starts, len(sizes)),
                         np.repeat(np.array(sizes, dtype=int), len(starts)), plane, None)
            kept = self.table[key] = (starts, fits)
        starts, fits = kept
        i = int(np.searchsorted(starts, start))
        if i == len(starts) or starts[i] != start:
            return _Fits(self.points, np.full(len(sizes), start), np.array(sizes, dtype=int),
                         plane, None), 0
        return fits, i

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
        """The longest run of at most ``top`` chords from ``start`` that fits in ``plane``
        (with ``centre``: leaving along the tangent of a circle about it): the doubling,
        then the sizes between, then a few ends beyond. The compiled kernel's
        ``longest_in`` where it is there: the same search, fitting only the windows it
        reads (each window's fit there is its own)."""
        if kernel is not None:
            p, q, n = PLANES[plane]
            found = kernel.longest_in(
                self.contiguous, start, top, p, q, n,
                None if centre is None else (float(centre[p]), float(centre[q])), self.budget,
                MAX_TURN, MAX_SWEEP, MAX_RADIUS, MIN_CHORDS, _HARD, _LONG, _BEYOND)
            if found is None:
                return None
            chords, deviation, residual, sweep, radius, cx, cy = found
            center = np.array(self.points[start], dtype=float)
            center[p], center[q] = cx, cy
            return chords, Fit(center, sweep, radius, deviation, residual)
        return self._search(start, top, plane, centre)

    def _search(self, start: int, top: int, plane: int,
                centre: np.ndarray | None = None) -> tuple[int, Fit] | None:
        """``_longest_in`` in Python, its windows fitted in batches (``_batch``)."""
        budget = self.budget
        sizes = [MIN_CHORDS]
        while sizes[-1] < top:
            sizes.append(min(2 * sizes[-1], top))
        good, bad, misses = None, None, 0
        # Doubling, the short windows first (most searches end there).
        for batch in (sizes[:4], sizes[4:]):
            if not batch:
                break
            deviation, fit = self._batch(start, batch, plane, centre)
            stop = False
            for k, size in enumerate(batch):
                dev = deviation[k]
                if dev <= budget:
                    good, bad, misses = (size, fit(k)), None, 0
                    continue
                bad, misses = bad or size, misses + 1
                # Clearly off, or twice past a fit: longer runs will not fit either.
                # (Short windows of noisy vertices fit loose circles, or none going one
                # way round, while a longer one fits the true circle: other failures go
                # on doubling.)
                if (np.isfinite(dev) and dev > _HARD * budget) or \
                        (good is not None and misses >= 2):
                    stop = True
                    break
            if stop:
                break
        if good is None:
            return None
        # Between the longest fitting size and the next failing one: the longest that
        # fits among up to 16 sizes at a time.
        lo, hi = good[0], bad if bad is not None and bad > good[0] else None
        while hi is not None and hi - lo > 1:
            if hi - lo - 1 <= 16:  # np.linspace's values here: the integers themselves
                between = np.arange(lo + 1, hi)
            else:
                between = np.unique(np.linspace(lo + 1, hi - 1, 16).astype(int))
            deviation, fit = self._batch(start, between, plane, centre)
            passing = np.flatnonzero(deviation <= budget)
            if len(passing) == 0:
                hi = int(between[0])
                continue
            k = int(passing[-1])
            lo, good = int(between[k]), (int(between[k]), fit(k))
            hi = int(between[k + 1]) if k + 1 < len(between) else hi
        # The arc passes exactly through its last vertex, so one noisy vertex can end a
        # long run early: try the next few ends as well.
        if lo >= _LONG and lo + 2 <= top:
            beyond = np.arange(lo + 2, min(lo + _BEYOND, top) + 1)
            deviation, fit = self._batch(start, beyond, plane, centre)
            passing = np.flatnonzero(deviation <= budget)
            if len(passing):
                k = int(passing[-1])
                good = (int(beyond[k]), fit(k))
        return good


@functools.cache
def _shape_table() -> np.ndarray:
    """``planner.blend``'s line-shape table as one array (rows: angle, length, curvature,
    rate, |p3|, |p4|)."""
    from .blend import _line_shape_table

    return np.array(_line_shape_table())


def _corner_caps(points: np.ndarray, feed: float, tol: float, limits) -> np.ndarray:
    """Estimated feed caps (mm/s) of the two-line blends (``planner.blend``, within
    ``tol``) at the inner vertices of the polyline ``points`` (N + 1, 3): shape (N - 1,).
    The blend's curvature, |p3| and |p4| come from the blend's shape table at its turn and
    distance d; its cap is the lowest of sqrt(A / k), (0.75 J / |p3|)^(1/3) and
    (0.5 S / |p4|)^(1/4) (the shares ``planner.blend`` leaves the normal parts), ``feed``
    at most; 0 where no blend is made (a stop), and ``feed`` at corners of more than
    ``_CORNER`` (1 rad), which no fitted arc has inside, and where the circle through the
    corner and its neighbours would not be faster. An estimate: the path limits only.
    The compiled kernel's ``corner_caps`` where it is there: the same formulas in their
    order, with the C library's sines, roots and powers (numpy's own may round an ulp
    away, so a cap can differ by that)."""
    from .blend import _MIDDLE, _REVERSAL, MAX_SHARE, kernel_line_table  # blend runs this

    if kernel is not None:
        kernel_line_table()
        return np.frombuffer(kernel.corner_caps(
            np.ascontiguousarray(points, dtype=float), feed, tol, limits.accel, limits.jerk,
            limits.snap))

    chords = np.diff(points, axis=0)
    length = np.linalg.norm(chords, axis=1)
    unit = chords / length[:, None]
    diff = np.linalg.norm(unit[1:] - unit[:-1], axis=1)
    turn = 2.0 * np.arcsin(np.minimum(0.5 * diff, 1.0))
    angles, _, kappa, _, m3, m4 = _shape_table()
    x = turn / angles[1]
    i = np.minimum(x.astype(int), len(angles) - 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.minimum(tol / (_MIDDLE * diff), MAX_SHARE * np.minimum(length[:-1], length[1:]))
        k = np.maximum(kappa[i], kappa[i + 1]) / d
        p3 = np.maximum(m3[i], m3[i + 1]) / d**2
        p4 = np.maximum(m4[i], m4[i + 1]) / d**3
        cap = np.minimum.reduce([np.sqrt(limits.accel / k), np.cbrt(0.75 * limits.jerk / p3),
                                 (0.5 * limits.snap / p4) ** 0.25, np.full(len(k), feed)])
    cap = np.where(diff > 0.0, cap, feed)
    cap = np.where((diff >= _REVERSAL) | ~np.isfinite(cap), 0.0, cap)
    # A corner of more than a radian is no chord of an arc (``MAX_TURN``, even with
    # noise), and one the circle through it and its neighbours would pass no faster
    # (sqrt(A / k), cbrt(J / k^2)) gains nothing: neither counts as slow.
    with np.errstate(divide="ignore", invalid="ignore"):
        k = 2.0 * np.sin(turn) / np.linalg.norm(points[2:] - points[:-2], axis=1)
        local = np.minimum(np.sqrt(limits.accel / k), np.cbrt(limits.jerk / (k * k)))
    return np.where((turn > _CORNER) | (cap >= 0.9 * local), feed, cap)



def _worth(lines: list[Line], points: np.ndarray, arc: ArcFit, tol: float, limits) -> bool:
    """Whether the corner blends of ``lines`` (through the vertices ``points``) would hold
    the feed below 90 % of the arc's (the lower of the programmed feed and the arc's own
    cap, ``planner.caps``), estimated by ``_corner_caps`` on the lines as the CAM-noise
    merge leaves them (``planner.blend.merged_vertices``). Where they would not, the arc
    gains nothing and its blends (next to an arc they cost the planner several times a
    line's) cost planning time."""
    from .blend import merged_vertices  # blend runs this module

    points = merged_vertices(lines, points, tol)
    if len(points) < 3:
        return False
    feed = min(arc.feed, limits.feed)
    goal = 0.9 * min(feed, arc.caps(limits).feed)
    return float(_corner_caps(points, feed, tol, limits).min()) < goal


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


def _fitted(lines: list[Line], tol: float, final: bool, state: list,
            limits) -> Iterator[Line | ArcFit]:
    """Replace the fitting runs of ``lines`` (one run of eligible, connected lines) and
    yield them; with ``final`` False only as far as a full ``MAX_CHORDS`` run remains
    ahead of every start, and the lines not yet decided stay in ``lines``. ``state[0]``:
    the (fit, plane) of the arc that ends at the first line's start, or None. ``limits``:
    see ``fit_arcs``."""
    points = np.array([lines[0].start] + [seg.end for seg in lines])
    count = len(lines)
    stop = count if final else count - MAX_CHORDS
    caps = None
    if limits is not None and count > 1:
        feed = min(lines[0].feed, limits.feed)
        caps = _corner_caps(points, feed, tol, limits)
        if not np.any(caps < 0.9 * feed):  # no corner inside an arc slows the feed
            yield from lines[:max(stop, 0)]
            del lines[:max(stop, 0)]
            state[0] = None
            return
    budget = FIT_SHARE * tol
    runs = _Runs(points, budget)
    # Only arcs with a slow corner inside are worth it (``_worth``).
    # a list: bisect on it costs a fraction of np.searchsorted's call on every vertex
    starts = runs.candidates(None if caps is None else
                             1 + np.flatnonzero(caps < 0.9 * feed)).tolist()
    i = 0
    while i < stop:
        k = bisect.bisect_left(starts, i)  # np.searchsorted's side="left"
        nxt = starts[k] if k < len(starts) else count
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
        arc = None
        if fit.sagitta > max(STRAIGHT_SHARE * tol, SIGNIFICANCE * fit.residual) or \
                _continues(fit, plane, state[0]):
            arc = _arc(lines[i:i + chords], fit, plane)
            if caps is not None and not _worth(lines[i:i + chords], points[i:i + chords + 1],
                                               arc, tol, limits):
                arc = None
        if arc is None:
            yield from lines[i:i + chords]
            state[0] = None
        else:
            yield arc
            state[0] = (fit, plane)
        i += chords
    del lines[:i]


def _joined(end: np.ndarray, start: np.ndarray) -> bool:
    # three float compares: cheaper than np.array_equal on every line of a program
    return end[0] == start[0] and end[1] == start[1] and end[2] == start[2]


def fit_arcs(segments: Iterable, default_tol: float, limits=None) -> Iterator:
    """Stream ``segments`` with every run of feed lines that lies on one circle or helix
    within ``FIT_SHARE`` of its tolerance (``blend_tol``, else ``default_tol``) replaced by
    an ``ArcFit`` from the run's first vertex to its last (module docstring). Other
    segments, and the lines of runs that do not fit, pass through unchanged. With
    ``limits`` (``planner.limits.Limits``) a run is fitted only where a corner blend
    inside it would be slower than the arc (``_corner_caps``, ``_worth``), and only the
    starts within reach of such a corner are searched."""
    run: list[Line] = []
    state: list = [None]
    for seg in segments:
        if _eligible(seg) and seg.length >= 1e-9:
            if run and seg.feed == run[0].feed and seg.blend_tol == run[0].blend_tol \
                    and _joined(run[-1].end, seg.start):
                run.append(seg)
                if len(run) >= 2 * MAX_CHORDS:
                    yield from _fitted(run, run[0].blend_tol or default_tol, False, state, limits)
                continue
            if run:
                yield from _fitted(run, run[0].blend_tol or default_tol, True, state, limits)
            run = [seg]
            continue
        if run and _eligible(seg):  # a zero-length line inside a run
            continue
        if run:
            yield from _fitted(run, run[0].blend_tol or default_tol, True, state, limits)
            run = []
        state[0] = None
        yield seg
    if run:
        yield from _fitted(run, run[0].blend_tol or default_tol, True, state, limits)
