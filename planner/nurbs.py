"""NURBS moves for the planner: the feed-limit curve along the curve and its split into pieces.

What lives here: ``feed_limit`` (the limit curve v_lim(s)), ``split`` (a ``gcode.nurbs.Nurbs``
cut into ``NurbsPiece`` sub-blocks between the critical points of the limit curve) and
``nurbs_caps`` (the ``Caps`` of one piece, which the lookahead takes through
``NurbsPiece.caps``). What does not: the curve's evaluation and arc length
(``gcode.nurbs``), the profiles and the lookahead.

Frenet frame T, N, B along the curve, curvature k(s), its arc-length derivative k', torsion
tau, path feed v, tangential acceleration a and jerk j::

    acceleration = a T + k v^2 N
    jerk         = (j - k^2 v^3) T + (3 k v a + k' v^3) N + k tau v^3 B

(the k' v^3 term is what constant-curvature arcs do not have). So on a piece where
k <= K, |k'| <= K', |k tau| <= Kt, and a profile with v <= vc, |a| <= At, |j| <= Jt::

    |acceleration|^2 <= At^2 + K^2 vc^4
    |jerk|^2         <= (Jt + K^2 vc^3)^2 + (3 K vc At + K' vc^3)^2 + (Kt vc^3)^2

``nurbs_caps`` picks At and Jt as what is left of A and J at vc after those normal parts,
exactly as ``planner.caps`` does for arcs (``_room``), so both bounds equal A and J at
v = vc and are smaller below it: the resultant acceleration and jerk stay within A and J
on the whole piece. The per-axis limits are applied to the resultant too (each axis's
component is at most the resultant), as ``planner.caps`` does for curves other than arcs.

The limit curve. At each point, v_lim(s) is the smallest of

* the programmed feed (clamped to the machine's, and to every limited axis's velocity);
* the chord-error feed: a step v T on a circle of curvature k has sagitta
  delta = 1/k - sqrt(1/k^2 - (v T / 2)^2), so delta <= chord_tol needs
  v <= (2 / T) sqrt(2 chord_tol / k - chord_tol^2) (and v <= 2 / (k T), a chord no longer
  than the diameter, where k chord_tol >= 1);
* the highest feed at which, with the local k, |k'| and |k tau| held constant, the
  tangential profile keeps at least half of A and of J (``planner.caps``'s rule, which
  covers the centripetal acceleration k v^2 <= (sqrt(3)/2) A and the normal jerk).

Splitting (``split``). The curve is cut first where it is not C2 in u (knots of multiplicity
>= degree - 1): there the curvature may jump, so the lookahead must see a junction (and
the tangent too where the multiplicity reaches the degree: a corner). Each such section is
sampled densely (every knot span, at least 64 points, and more so that consecutive samples
are at most 0.05 mm and 0.01 rad of turning apart), at both sides of every knot. The
critical points are the local minima and maxima of the sampled limit curve, refined by six
rounds of 33-point resampling of the bracket around each (the first and last interval of
every span are searched as well, since an extremum just inside a knot shows in no triplet
of samples), and the knots, where k' and with it v_lim may jump. Between two consecutive
critical points v_lim is monotone, so its minimum over any run of such stretches is at one
of the stretch ends, all of which are evaluated: the minimum over a piece is exact (to the
refinement, far below FEED_MARGIN). Stretches where v_lim changes by more than ``RATIO``
(2) are cut further at samples where it crosses the levels v_min * RATIO^i, and then
neighbours are merged back while the merged piece's max / min stays within ``RATIO``, so
wiggles of the limit curve make no pieces (butterfly: 151 pieces). Every piece's caps keep
``caps.feed <= min v_lim over the piece`` (``nurbs_caps`` takes that minimum, less
``FEED_MARGIN`` of it), so the planned feed never exceeds the limit curve between critical
points, by construction. The piece maxima of k, |k'| and |k tau| come from the same
samples and their refined local maxima.

The price is a piecewise-constant cap: a piece runs at most at its own minimum (within a
factor ``RATIO`` of the limit there), and the profile families end every piece at zero
acceleration and jerk. A smaller ratio follows v_lim more closely but gives more, shorter
pieces, each a separate acceleration; for the smooth family on the butterfly 2 was the best
of 1.1 to 5 (1.25 for the trapezoid).

A point where dC/du = 0 (a repeated control point at a curve end, as LinuxCNC's G5.2
example writes) has unbounded curvature, so v_lim tends to 0 there (like s^(1/4) for a
doubled end point of a cubic). Such a sample takes the values of its neighbour, so the
limit curve is not enforced within one sample spacing of that point. ``end_tangent`` and
``curvature_vector`` take their values ``_SINGULAR_NUDGE`` of the piece inside it, where
the curvature is huge, so the junction there comes out as a practical stop; a profile
that starts from (nearly) rest rises like s^(4/5) or slower, below the true limit, and the
normal acceleration and jerk (k v^2, k^2 v^3, k' v^3) tend to 0 with it. An interior
point where dC/du = 0 (a cusp) is not treated specially.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcode.nurbs import Nurbs, geometry

from .caps import Caps
from .limits import INF, Limits

DEFAULT_CHORD_TOL = 0.001
SHARE = 0.5
RATIO = 2.0
# Sampling of each knot span (see the module docstring).
MIN_SAMPLES = 64
MAX_SAMPLES = 20_000
SAMPLE_LENGTH = 0.05
SAMPLE_TURN = 0.01
# Pieces shorter than this (mm) are merged into a neighbour whatever their limits.
MIN_PIECE = 1e-6
# caps.feed stays this fraction below the piece's minimum of the limit curve.
FEED_MARGIN = 1e-9
_REFINE_ROUNDS = 6
_REFINE_POINTS = 33
_SINGULAR_NUDGE = 1e-9
_BISECT = 44


# ------------------------------------------------------------------------ limit curve

def chord_feed(k: np.ndarray, period: float, chord_tol: float) -> np.ndarray:
    """Highest feed (mm/s) whose step per ``period`` keeps the chord error on a circle of
    curvature ``k`` (1/mm) within ``chord_tol`` (mm); ``inf`` on straight stretches."""
    k = np.asarray(k, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = 1.0 / k
        room = 2.0 * chord_tol * radius - chord_tol * chord_tol
        v = np.where(k * chord_tol >= 1.0, 2.0 * radius / period,
                     2.0 / period * np.sqrt(np.maximum(room, 0.0)))
    return np.where(k > 0.0, v, INF)


def _room(v, k, kp, kt, A: float, J: float, share: float = SHARE):
    """Tangential acceleration and jerk left at feed ``v`` with curvature ``k``, |k'| ``kp``
    and |k tau| ``kt`` under resultant limits A and J (negative: infeasible). Arrays.

    As ``planner.caps._tangential``, with the k' v^3 term: the tangential acceleration is
    also capped so that its normal-jerk coupling 3 k v a stays within ``share`` * J."""
    kv = k * v
    kv2 = kv * v
    a_room = A * A - kv2 * kv2
    a_t = np.sqrt(np.maximum(a_room, 0.0))
    a_t[a_room <= 0.0] = -1.0
    if not math.isfinite(J):
        return a_t, np.full(np.shape(a_t), INF)
    curved = kv > 0.0
    a_t[curved] = np.minimum(a_t[curved], share * J / (3.0 * kv[curved]))
    v3 = v * v * v
    coupling = 3.0 * kv * np.maximum(a_t, 0.0) + kp * v3
    coupling[~curved] = kp[~curved] * v3[~curved]
    kt3 = kt * v3
    j_room = J * J - coupling * coupling - kt3 * kt3
    j_t = np.sqrt(np.maximum(j_room, 0.0)) - k * k * v3
    j_t[j_room <= 0.0] = -1.0
    return a_t, j_t


def _pairs(limits: Limits) -> tuple[list[tuple[float, float]], float, float]:
    """(A, J) pairs that bound the resultant (path and every limited axis), the highest
    feed the axes allow, and the snap limit."""
    pairs = [(limits.accel, limits.jerk)]
    feed, snap = INF, limits.snap
    for axis in limits.axes:
        if axis.limited:
            feed = min(feed, axis.velocity)
            snap = min(snap, axis.snap)
            pairs.append((axis.acceleration, axis.jerk))
    return pairs, feed, snap


def _admissible(v, k, kp, kt, pairs) -> np.ndarray:
    ok = np.ones(np.shape(v), dtype=bool)
    for A, J in pairs:
        a_t, j_t = _room(v, k, kp, kt, A, J)
        if math.isfinite(A):
            ok &= a_t >= SHARE * A
        if math.isfinite(J):
            ok &= j_t >= SHARE * J
    return ok


def _highest(vmax, k, kp, kt, pairs) -> np.ndarray:
    """Highest v <= vmax admissible at each point (bisection, all points at once).

    The acceleration conditions alone give k v^2 <= sqrt(1 - SHARE^2) A and
    v <= J / (3 k A) in closed form; the bisection then only finds the jerk
    condition's bound below that, to 2^-44 of it."""
    k = np.asarray(k, dtype=float)
    kp, kt = np.asarray(kp, dtype=float), np.asarray(kt, dtype=float)
    vmax = np.broadcast_to(np.asarray(vmax, dtype=float), k.shape).copy()
    with np.errstate(divide="ignore"):
        for A, J in pairs:
            if math.isfinite(A):
                vmax = np.minimum(vmax, np.sqrt(math.sqrt(1.0 - SHARE * SHARE) * A / k))
                if math.isfinite(J):
                    vmax = np.minimum(vmax, J / (3.0 * k * A))
    ok = _admissible(vmax, k, kp, kt, pairs)
    if ok.all():
        return vmax
    idx = np.flatnonzero(~ok)
    lo, hi = np.zeros(idx.size), vmax[idx]
    kk, pp, tt = k[idx], kp[idx], kt[idx]
    for _ in range(_BISECT):
        mid = 0.5 * (lo + hi)
        good = _admissible(mid, kk, pp, tt, pairs)
        lo = np.where(good, mid, lo)
        hi = np.where(good, hi, mid)
    vmax[idx] = lo
    return vmax


def limit_from_geometry(k, kp, kt, feed: float, limits: Limits, period: float,
                        chord_tol: float = DEFAULT_CHORD_TOL) -> np.ndarray:
    """v_lim (mm/s) from curvature ``k`` (1/mm), |dk/ds| ``kp`` and |k tau| ``kt`` (1/mm^2),
    arrays of one shape, for a move programmed at ``feed`` mm/s (module docstring)."""
    k, kp, kt = (np.asarray(x, dtype=float) for x in (k, kp, kt))
    pairs, axis_feed, _ = _pairs(limits)
    vmax = np.minimum(min(feed, limits.feed, axis_feed), chord_feed(k, period, chord_tol))
    return _highest(vmax, k, np.abs(kp), kt, pairs)


def feed_limit(segment: Nurbs, s, limits: Limits, period: float,
               chord_tol: float = DEFAULT_CHORD_TOL) -> np.ndarray:
    """The limit curve v_lim (mm/s) at arc lengths ``s`` (mm) of ``segment``."""
    curve = segment.curve
    u = curve.param(np.asarray(s, dtype=float).ravel())
    g = geometry(curve.derivatives(u, 3, left=u >= curve.knots[-1]))
    return limit_from_geometry(g.curvature, g.curvature_rate, g.curvature_torsion,
                               segment.feed, limits, period, chord_tol).reshape(np.shape(s))


# ------------------------------------------------------------------------ pieces

@dataclass(eq=False)
class NurbsPiece:
    """One sub-block of a NURBS move: the curve between parameters ``u0`` and ``u1``.

    The segment interface of ``gcode.segments.Line`` (``start``, ``end``, ``length``,
    ``point``, ``tangent``, ``curvature``, ``feed``, ``line``, ``exact_stop``,
    ``blend_tol``, ``rapid``, ``kind``) plus what the lookahead and the caps use:
    ``end_tangent``, ``curvature_vector`` (at either end), ``caps(limits)`` and the piece's
    bounds ``max_curvature`` (1/mm), ``max_curvature_rate`` (max |dk/ds|, 1/mm^2),
    ``max_curvature_torsion`` (max |k tau|, 1/mm^2) and ``min_limit`` (the minimum of the
    limit curve over the piece for the limits it was split with, mm/s). ``s0`` and ``s1``
    are its arc lengths along the whole curve.
    """

    segment: Nurbs
    u0: float
    u1: float
    s0: float
    s1: float
    start: np.ndarray
    end: np.ndarray
    max_curvature: float
    max_curvature_rate: float
    max_curvature_torsion: float
    min_limit: float
    limits: Limits
    period: float
    chord_tol: float
    exact_stop: bool = False
    kind: str = field(default="nurbs", init=False)
    rapid: bool = field(default=False, init=False)
    _caps: Caps | None = field(default=None, init=False, repr=False)

    @property
    def feed(self) -> float | None:
        return self.segment.feed

    @property
    def line(self) -> int:
        return self.segment.line

    @property
    def blend_tol(self) -> float | None:
        return self.segment.blend_tol

    @property
    def curve(self):
        return self.segment.curve

    @property
    def length(self) -> float:
        return self.s1 - self.s0

    @property
    def torsion(self) -> float:
        """A torsion t with max_curvature * t = max |k tau| (what ``planner.caps`` reads)."""
        k = self.max_curvature
        return self.max_curvature_torsion / k if k > 0.0 else 0.0

    def _u(self, s: np.ndarray) -> np.ndarray:
        u = self.curve.param(self.s0 + np.clip(s, 0.0, self.length))
        return np.clip(u, self.u0, self.u1)

    def point(self, s) -> np.ndarray:
        """Positions (n, 3) at arc lengths ``s`` (n,) from the piece's start; ``start`` and
        ``end`` exactly at s <= 0 and s >= length."""
        s = np.asarray(s, dtype=float)
        flat = s.ravel()
        out = self.curve.points(self._u(flat))
        out[flat <= 0.0] = self.start
        out[flat >= self.length] = self.end
        return out.reshape(s.shape + (3,))

    def _geometry(self, s):
        s = np.asarray(s, dtype=float)
        flat = s.ravel()
        u = self._u(flat)
        return geometry(self.curve.derivatives(u, 3, left=flat >= self.length)), s.shape

    def tangent(self, s) -> np.ndarray:
        g, shape = self._geometry(s)
        return g.tangent.reshape(shape + (3,))

    def curvature(self, s) -> np.ndarray:
        g, shape = self._geometry(s)
        return g.curvature.reshape(shape)

    def _end_geometry(self, at_end: bool):
        u = self.u1 if at_end else self.u0
        # Where the curve is C2 in u (inside a knot span, or at a knot of multiplicity at
        # most degree - 2) both pieces meeting at u take the right-hand value, so that
        # they agree bit for bit: their junction then has no turn and no bend to round to.
        left = at_end and not _c2_at(self.curve, u)
        g = geometry(self.curve.derivatives(np.array([u]), 3, left=left))
        if not np.isfinite(g.curvature[0]):
            # dC/du = 0 here: take the limit a little inside the piece
            u += (-1.0 if at_end else 1.0) * _SINGULAR_NUDGE * (self.u1 - self.u0)
            g = geometry(self.curve.derivatives(np.array([u]), 3, left=at_end))
        return g

    def feed_limit(self, s, limits: Limits | None = None) -> np.ndarray:
        """The limit curve (mm/s) at arc lengths ``s`` from the piece's start, evaluated on
        the piece's own side of the knots at its ends (``limits`` default: those it was
        split with)."""
        g, shape = self._geometry(s)
        return limit_from_geometry(g.curvature, g.curvature_rate, g.curvature_torsion,
                                   self.feed, limits or self.limits, self.period,
                                   self.chord_tol).reshape(shape)

    def end_tangent(self, at_end: bool) -> np.ndarray:
        """Unit tangent at the piece's end (``at_end``) or start, one-sided at knots."""
        return self._end_geometry(at_end).tangent[0]

    def curvature_vector(self, at_end: bool) -> np.ndarray:
        """k N (1/mm) at the piece's end or start, one-sided at knots."""
        return self._end_geometry(at_end).curvature_vector[0]

    def caps(self, limits: Limits) -> Caps:
        """``nurbs_caps(self, limits)``, kept for the last limits asked for."""
        if self._caps is None or self._caps[0] is not limits:
            self._caps = (limits, nurbs_caps(self, limits))
        return self._caps[1]


def nurbs_caps(piece: NurbsPiece, limits: Limits) -> Caps:
    """Caps for one piece (see the module docstring).

    ``feed`` is the highest feed at which the tangential profile keeps at least half of A
    and J with the piece's maximum curvature, |k'| and |k tau| (for the path and every
    limited axis), capped by the chord-error feed at the maximum curvature and by the
    piece's minimum of the limit curve (less ``FEED_MARGIN``); ``accel`` and ``jerk`` are
    what is left at that feed, so the resultant stays within A and J on the whole piece.
    When ``limits`` differ from those the piece was split with, the minimum of the limit
    curve is not known exactly and only the maxima bound the feed.
    """
    pairs, axis_feed, snap = _pairs(limits)
    K, Kp, Kt = piece.max_curvature, piece.max_curvature_rate, piece.max_curvature_torsion
    feed = min(piece.feed, limits.feed, axis_feed,
               float(chord_feed(np.array(K), piece.period, piece.chord_tol)))
    if limits == piece.limits:
        feed = min(feed, piece.min_limit * (1.0 - FEED_MARGIN))
    arr = lambda x: np.array([x], dtype=float)  # noqa: E731
    vc = float(_highest(arr(feed), arr(K), arr(Kp), arr(Kt), pairs)[0])
    accel = jerk = INF
    for A, J in pairs:
        a_t, j_t = _room(arr(vc), arr(K), arr(Kp), arr(Kt), A, J)
        accel, jerk = min(accel, float(a_t[0])), min(jerk, float(j_t[0]))
    return Caps(vc, accel, jerk, snap)


# ------------------------------------------------------------------------ splitting

@dataclass
class _Points:
    """Evaluated points of one section, sorted by (u, side): left-sided limits before
    right-sided ones at the same u (knots appear twice)."""

    u: np.ndarray
    left: np.ndarray
    k: np.ndarray
    kp: np.ndarray
    kt: np.ndarray
    v: np.ndarray


def _evaluate(curve, u, left, limit=None):
    """(k, |k'|, |k tau|, v_lim or None) at parameters ``u``, and a mask of the points
    where the curve is singular (then the first item is None)."""
    g = geometry(curve.derivatives(u, 3, left=left))
    bad = ~np.isfinite(g.curvature) | ~np.isfinite(g.curvature_rate)
    if bad.any():
        return None, bad
    k, kp, kt = g.curvature, np.abs(g.curvature_rate), g.curvature_torsion
    return (k, kp, kt, limit(k, kp, kt) if limit is not None else None), bad


def _sample_spans(curve, a: np.ndarray, b: np.ndarray, n: np.ndarray, limit=None):
    """``n[i]`` samples of each span [a_i, b_i] (a_i right-sided, b_i left-sided); returns
    u, left, span index and the values. A sample where dC/du = 0 takes the values of its
    neighbour inside the span (see the module docstring)."""
    span = np.repeat(np.arange(len(a)), n)
    first = np.concatenate([[0], np.cumsum(n)[:-1]])
    t = (np.arange(span.size) - first[span]) / (n[span] - 1.0)
    u = a[span] + (b[span] - a[span]) * t
    left = np.zeros(u.size, dtype=bool)
    left[first + n - 1] = True
    u[left] = b  # exactly the knot
    g = geometry(curve.derivatives(u, 3, left=left))
    k, kp, kt = g.curvature, np.abs(g.curvature_rate), g.curvature_torsion
    bad = np.flatnonzero(~np.isfinite(k) | ~np.isfinite(kp) | ~np.isfinite(kt))
    if bad.size:
        near = np.where(left[bad], bad - 1, bad + 1)
        if not (np.isfinite(k[near]).all() and np.isfinite(kp[near]).all()):
            raise ValueError(f"the curve is singular (dC/du = 0) over more than one sample "
                             f"near u = {u[bad[0]]:.12g}")
        k, kp, kt = k.copy(), kp.copy(), kt.copy()
        k[bad], kp[bad], kt[bad] = k[near], kp[near], kt[near]
    values = (k, kp, kt, limit(k, kp, kt) if limit is not None else None)
    singular = np.zeros(u.size, dtype=bool)
    singular[bad] = True
    return u, left, span, values, singular


def _refine(curve, lo, hi, column, sign, limit):
    """Local maxima of sign * quantity ``column`` (0 k, 1 |k'|, 2 |k tau|, 3 v_lim), one in
    each bracket [lo_i, hi_i] (inside one span), by repeated resampling."""
    m = _REFINE_POINTS
    t = np.linspace(0.0, 1.0, m)
    rows = np.arange(len(lo))
    best = 0.5 * (lo + hi)
    for _ in range(_REFINE_ROUNDS):
        uu = lo[:, None] + (hi - lo)[:, None] * t[None, :]
        g = geometry(curve.derivatives(uu.ravel(), 3))
        k, kp, kt = g.curvature, np.abs(g.curvature_rate), g.curvature_torsion
        bad = ~np.isfinite(k) | ~np.isfinite(kp) | ~np.isfinite(kt)
        k, kp, kt = (np.where(bad, 0.0, x) for x in (k, kp, kt))
        f = (k, kp, kt)[column] if column < 3 else limit(k, kp, kt)
        # a point where dC/du = 0 is never the extremum found (module docstring)
        f = np.where(bad, -np.inf, f * sign).reshape(-1, m)
        j = np.argmax(f, axis=1)
        best = uu[rows, j]
        lo, hi = uu[rows, np.maximum(j - 1, 0)], uu[rows, np.minimum(j + 1, m - 1)]
    return best


def _chord_length(curve, u: np.ndarray) -> np.ndarray:
    """Cumulative chord length through the points at ``u`` (an estimate of arc length)."""
    p = curve.points(u)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def _section_points(curve, a: float, b: float, limit) -> _Points:
    """Samples of the section [a, b] and the refined local extrema (module docstring)."""
    breaks = curve.breaks
    spans = breaks[(breaks >= a) & (breaks <= b)]
    sa, sb = spans[:-1], spans[1:]
    n0 = np.full(sa.size, MIN_SAMPLES)
    u, _, span, values, _ = _sample_spans(curve, sa, sb, n0)
    s = _chord_length(curve, u)  # estimates are enough to choose the sampling
    k = values[0]
    same = span[1:] == span[:-1]
    ds = np.diff(s)
    turn = np.bincount(span[1:][same], (0.5 * (k[1:] + k[:-1]) * ds)[same], sa.size)
    length = np.bincount(span[1:][same], ds[same], sa.size)
    n = np.clip(np.maximum(np.ceil(length / SAMPLE_LENGTH), np.ceil(turn / SAMPLE_TURN)),
                MIN_SAMPLES, MAX_SAMPLES).astype(int)
    u, left, span, values, singular = _sample_spans(curve, sa, sb, n, limit)
    table = np.column_stack(values)
    inner = np.flatnonzero((span[2:] == span[:-2])) + 1  # triplets inside one span
    # The first and last two intervals of each span are searched too: an extremum just
    # inside a knot (where the values jump) shows in no triplet of samples.
    first = np.flatnonzero(np.r_[True, span[1:] != span[:-1]])
    ends = np.concatenate([first + 1, np.r_[first[1:], span.size] - 2])
    extra = []
    for column, sign in ((3, -1.0), (3, 1.0), (0, 1.0), (1, 1.0), (2, 1.0)):
        f = table[:, column] * sign
        noise = 1e-12 * float(np.max(np.abs(f), initial=0.0))
        mid, before, after = f[inner], f[inner - 1], f[inner + 1]
        # a peak rising above rounding noise (a circle's curvature wiggles in the last bits)
        peak = inner[(mid >= before) & (mid >= after)
                     & ((mid > before + noise) | (mid > after + noise))]
        peak = np.union1d(peak, ends)
        # no search next to a point where dC/du = 0 (module docstring)
        peak = peak[~singular[peak - 1] & ~singular[peak + 1]]
        extra.append(_refine(curve, u[peak - 1], u[peak + 1], column, sign, limit))
    ue = np.setdiff1d(np.concatenate(extra), spans)  # knots are sampled on both sides
    if ue.size:
        more, _ = _evaluate(curve, ue, False, limit)
        if more is not None:
            u = np.concatenate([u, ue])
            left = np.concatenate([left, np.zeros(ue.size, dtype=bool)])
            table = np.concatenate([table, np.column_stack(more)])
    # sort by u, the left-sided limit first at a knot; drop repeats
    order = np.lexsort((~left, u))
    u, left, table = u[order], left[order], table[order]
    keep = np.ones(u.size, dtype=bool)
    keep[1:] = (u[1:] != u[:-1]) | (left[1:] != left[:-1])
    u, left, table = u[keep], left[keep], table[keep]
    return _Points(u, left, table[:, 0], table[:, 1], table[:, 2], table[:, 3])


def _critical(points: _Points) -> np.ndarray:
    """Indices of the stretch ends: both sides of every knot and every local extremum of
    v (the refined ones included), plus the section's two ends."""
    v, n = points.v, len(points.u)
    crit = np.zeros(n, dtype=bool)
    crit[0] = crit[-1] = True
    knot = np.zeros(n, dtype=bool)
    knot[1:] = points.u[1:] == points.u[:-1]
    crit |= knot
    crit[:-1] |= knot[1:]
    inner = np.arange(1, n - 1)
    same_side = ~knot[inner] & ~knot[inner + 1]
    d1, d2 = v[inner] - v[inner - 1], v[inner + 1] - v[inner]
    crit[inner[same_side & (d1 * d2 <= 0.0) & ((d1 != 0.0) | (d2 != 0.0))]] = True
    return np.flatnonzero(crit)


def _cuts(points: _Points, s: np.ndarray, ratio: float) -> list[tuple[int, int]]:
    """Pieces as (first, last) point indices: stretches between critical points, cut at
    samples where v crosses the levels v_min * ratio^i, then merged while max / min of the
    merged piece stays within ``ratio`` (and pieces shorter than ``MIN_PIECE`` always)."""
    u, v = points.u, points.v
    crit = _critical(points)
    stretches: list[tuple[int, int]] = []
    for a, b in zip(crit[:-1], crit[1:]):
        if b == a + 1 and u[b] == u[a]:
            continue  # the two sides of a knot
        seg_v = v[a:b + 1]
        lo, hi = float(seg_v.min()), float(seg_v.max())
        edges = [a, b]
        if lo > 0.0 and hi / lo > ratio:
            band = np.floor(np.log(seg_v / lo) / math.log(ratio) + 1e-12)
            change = np.flatnonzero(band[1:] != band[:-1]) + 1
            edges = [a] + [a + int(c) for c in change if 0 < c < b - a] + [b]
        stretches += [(x, y) for x, y in zip(edges[:-1], edges[1:]) if y > x]
    pieces: list[list] = []
    for a, b in stretches:
        lo, hi = float(v[a:b + 1].min()), float(v[a:b + 1].max())
        if pieces:
            pa, pb, plo, phi = pieces[-1]
            mlo, mhi = min(plo, lo), max(phi, hi)
            short = s[pb] - s[pa] < MIN_PIECE or s[b] - s[a] < MIN_PIECE
            if short or (mlo > 0.0 and mhi <= ratio * mlo):
                pieces[-1] = [pa, b, mlo, mhi]
                continue
        pieces.append([a, b, lo, hi])
    return [(a, b) for a, b, _, _ in pieces]


def _c2_at(curve, u: float) -> bool:
    """Whether the curve is C2 in u at ``u`` (an end of the domain counts as not)."""
    breaks, mult = curve.breaks, curve.multiplicities
    i = int(np.searchsorted(breaks, u))
    if i < len(breaks) and breaks[i] == u:
        return 0 < i < len(breaks) - 1 and mult[i] <= curve.degree - 2
    return breaks[0] < u < breaks[-1]


def _sections(curve) -> list[tuple[float, float]]:
    """Parameter ranges between knots where the curve is less than C2 in u."""
    p = curve.degree
    breaks, mult = curve.breaks, curve.multiplicities
    cut = [breaks[0]] + [b for b, m in zip(breaks[1:-1], mult[1:-1]) if m >= p - 1] \
        + [breaks[-1]]
    return list(zip(cut[:-1], cut[1:]))


def split(segment: Nurbs, limits: Limits, period: float,
          chord_tol: float = DEFAULT_CHORD_TOL, ratio: float = RATIO) -> list[NurbsPiece]:
    """``segment`` as ``NurbsPiece`` sub-blocks, in order (see the module docstring).

    The first piece starts exactly at ``segment.start``, the last ends exactly at
    ``segment.end``, and each piece starts at the previous one's end (the same array).
    Only the last piece carries the segment's ``exact_stop``.
    """
    curve = segment.curve
    feed = segment.feed

    def limit(k, kp, kt):
        return limit_from_geometry(k, kp, kt, feed, limits, period, chord_tol)

    pieces: list[NurbsPiece] = []
    previous_end = segment.start
    for a, b in _sections(curve):
        pts = _section_points(curve, a, b, limit)
        cuts = _cuts(pts, _chord_length(curve, pts.u), ratio)
        ends = curve.arc_length(np.array([pts.u[last] for _, last in cuts]))
        for (first, last), s1 in zip(cuts, ends):
            u0, u1 = float(pts.u[first]), float(pts.u[last])
            if u1 <= u0:
                continue
            sl = slice(first, last + 1)
            end = (segment.end if u1 >= curve.knots[-1]
                   else curve.derivatives(np.array([u1]), 0, left=True)[0, 0])
            s0 = pieces[-1].s1 if pieces else 0.0
            s1 = curve.length if u1 >= curve.knots[-1] else float(s1)
            pieces.append(NurbsPiece(
                segment, u0, u1, s0, s1, previous_end, end,
                float(pts.k[sl].max()), float(pts.kp[sl].max()), float(pts.kt[sl].max()),
                float(pts.v[sl].min()), limits, period, chord_tol))
            previous_end = end
    if pieces:
        pieces[-1].exact_stop = segment.exact_stop
    return pieces
