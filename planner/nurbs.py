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

Snap (smooth family; ``split(..., snap=False)`` for the others, which do not limit it).
With p3, p4 the curve's third and fourth arc-length derivatives (``_local``, from the
u-derivatives through ``planner.caps.arc_length_derivatives``) the fourth time derivative
is p1 q + p2 (4 v j + 3 a^2) + 6 p3 v^2 a + p4 v^4 (``planner.caps``). Its part along the
tangent is q - 6 k^2 v^2 a - 3 k k' v^4 (p1.p3 = -k^2 and p1.p4 = -3 k k', from
p1.p1 = 1 and p1.p2 = 0); the rest, normal to it, is p2 (4 v j + 3 a^2) + 6 p3n v^2 a
+ p4n v^4 with p3n, p4n the normal parts of p3 and p4. The two are orthogonal, so the
resultant is the root of the sum of their squares, each bounded by the triangle
inequality (``_snap_terms``). The limit curve keeps |p4| v^4 within ``LIMIT_SNAP_SHARE``
of the snap limits (point by point). A piece's caps then come from its samples, not its
maxima: ``shape`` holds, for every interval between two consecutive samples, the larger
of its ends' k, 3 k |k'|, |p3n| and |p4n| (every local maximum of each is a sample,
refined), and ``_snap_split`` picks the tangential snap, acceleration and jerk caps so
that the bound holds on every interval, with whichever share of the snap limit makes the
piece's feed changes fastest, and with the acceleration a profile can have while its
jerk is high (|a| <= A - j^2 / (2 Q)).

Knots. Where a cubic is only C2, p3 jumps by D and the jerk by v^3 D, which the fourth
differences of the sampled positions show as up to (2/3) v^3 |D| / T (``planner.junction``;
knots within four periods of each other add up, ``_window_jumps``). A knot whose D would
slow the feed below the limit curve at ``KNOT_SNAP_SHARE`` S becomes a cut between two
pieces, so that only the junction there slows (``junction_feed`` counts the jump). Each
piece keeps shares of the snap limits free (``_reserve``): ``knot_reserve`` on its whole
length for the knots left inside it (what they need at its feed cap, at most
``KNOT_SNAP_SHARE``; the cap keeps (2/3) v^3 |D| / T within it), and ``end_share`` within
four periods of its ends for its junctions (what their kicks need, at most
``END_SNAP_SHARE``): there every profile has zero acceleration and jerk, so the snap is
little more than the tangential snap cap, which is offered only as much as leaves that
share free. A junction may then take all that the snap near both pieces' ends leaves
(``snap_reserve``, which ``planner.junction`` reads), usually more than the kick needs; a
piece with no knot keeps nothing on its length. On the butterfly (rest to rest, the
embedded limits) the smooth family takes 15.48 s (13.63 s with the snap unbounded;
17.52 s with fixed shares of S and the pieces' maxima) and its sampled fourth
differences stay within 0.91 S.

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

from . import transition
from .caps import KINK_SNAP_SHARE, Caps, arc_length_derivatives
from .junction import jump_of_third, kicks, turn_and_bend
from .kernel import kernel
from .limits import INF, Limits

DEFAULT_CHORD_TOL = 0.001
SHARE = 0.5
RATIO = 2.0
# Largest share of every snap limit a piece keeps free for the jerk steps at its knots
# and junctions (``NurbsPiece.snap_reserve``, ``_reserve``).
KNOT_SNAP_SHARE = 0.3
# Largest share of every snap limit kept free near a piece's ends for its junctions'
# kicks (``NurbsPiece.end_share``, ``_reserve``).
END_SNAP_SHARE = 0.3
# Kicks below this share of the snap limits come from jumps of rounding size (``_reserve``).
_ROUNDING_SHARE = 1e-9
# Share of every snap limit the snap at constant feed, |p4| v^4, may take on the limit
# curve (``_snap_admissible``): what is left goes to the profile's feed changes.
LIMIT_SNAP_SHARE = 0.175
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


def _admissible(v, k, kp, kt, pairs, snap=None) -> np.ndarray:
    ok = np.ones(np.shape(v), dtype=bool)
    for A, J in pairs:
        a_t, j_t = _room(v, k, kp, kt, A, J)
        if math.isfinite(A):
            ok &= a_t >= SHARE * A
        if math.isfinite(J):
            ok &= j_t >= SHARE * J
    if snap is not None:
        m4, budgets = snap
        for S in budgets:
            ok &= _snap_admissible(v, m4, S)
    return ok


def _snap_admissible(v, m4, S: float) -> np.ndarray:
    """Where feed ``v`` keeps the snap at constant feed, |p4| v^4 with the local |p4|
    ``m4``, within ``LIMIT_SNAP_SHARE`` of the snap limit ``S`` (arrays); the profile's
    share comes with the piece's caps (``nurbs_caps``)."""
    v2 = v * v
    return m4 * v2 * v2 <= LIMIT_SNAP_SHARE * S


def _highest(vmax, k, kp, kt, pairs, snap=None) -> np.ndarray:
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
    ok = _admissible(vmax, k, kp, kt, pairs, snap)
    if ok.all():
        return vmax
    idx = np.flatnonzero(~ok)
    lo, hi = np.zeros(idx.size), vmax[idx]
    kk, pp, tt = k[idx], kp[idx], kt[idx]
    if snap is not None:
        snap = (np.asarray(snap[0], dtype=float)[idx], snap[1])
    for _ in range(_BISECT):
        mid = 0.5 * (lo + hi)
        good = _admissible(mid, kk, pp, tt, pairs, snap)
        lo = np.where(good, mid, lo)
        hi = np.where(good, hi, mid)
    vmax[idx] = lo
    return vmax


def limit_from_geometry(k, kp, kt, feed: float, limits: Limits, period: float,
                        chord_tol: float = DEFAULT_CHORD_TOL, m4=None) -> np.ndarray:
    """v_lim (mm/s) from curvature ``k`` (1/mm), |dk/ds| ``kp`` and |k tau| ``kt`` (1/mm^2),
    arrays of one shape, for a move programmed at ``feed`` mm/s (module docstring); with
    |p4| ``m4`` (1/mm^3) also the snap's feed test
    (``_snap_admissible``) under the snap limits of the path and every limited
    axis."""
    k, kp, kt = (np.asarray(x, dtype=float) for x in (k, kp, kt))
    pairs, axis_feed, _ = _pairs(limits)
    vmax = np.minimum(min(feed, limits.feed, axis_feed), chord_feed(k, period, chord_tol))
    snap = None
    if m4 is not None:
        snap = (np.asarray(m4, dtype=float), _snap_budgets(limits))
    return _highest(vmax, k, np.abs(kp), kt, pairs, snap)


def _snap_budgets(limits: Limits) -> list[float]:
    """The snap limits of the path and of every limited axis, where finite."""
    return [S for S in [limits.snap] + [axis.snap for axis in limits.axes if axis.limited]
            if math.isfinite(S)]


def _local(curve, u, left):
    """(k, |k'|, |k tau|, |p3|, |p4|) at parameters ``u`` (NaN where dC/du = 0)."""
    d = curve.derivatives(u, 4, left=left)
    g = geometry(d[:4])
    with np.errstate(divide="ignore", invalid="ignore"):
        _, _, p3, p4 = arc_length_derivatives(d[1], d[2], d[3], d[4])
    return (g.curvature, np.abs(g.curvature_rate), g.curvature_torsion,
            np.linalg.norm(p3, axis=-1), np.linalg.norm(p4, axis=-1))


def feed_limit(segment: Nurbs, s, limits: Limits, period: float,
               chord_tol: float = DEFAULT_CHORD_TOL, snap: bool = True) -> np.ndarray:
    """The limit curve v_lim (mm/s) at arc lengths ``s`` (mm) of ``segment`` (``snap``: with
    the snap's feed test, as ``split`` makes it for the smooth family)."""
    curve = segment.curve
    u = curve.param(np.asarray(s, dtype=float).ravel())
    k, kp, kt, m3, m4 = _local(curve, u, u >= curve.knots[-1])
    return limit_from_geometry(k, kp, kt, segment.feed, limits, period, chord_tol,
                               m4 if snap else None).reshape(np.shape(s))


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
    # bounds on |p3| and |p4| (1/mm^2, 1/mm^3) over the piece, and the largest jump of p3
    # at a knot inside it: its length and per axis (see ``nurbs_caps``)
    max_third: float = 0.0
    max_fourth: float = 0.0
    knot_jump: float = 0.0
    knot_jump_axes: np.ndarray = field(default_factory=lambda: np.zeros(3))
    snap_limited: bool = True  # the smooth family: the snap bounds of ``nurbs_caps`` apply
    # per interval between consecutive samples of the piece, the larger of its two ends'
    # (k, 3 k |k'|, |p3 normal|, |p4 normal|), shape (m, 4) (``_snap_split``)
    shape: np.ndarray | None = field(default=None, repr=False)
    # the largest sum of |p3 jump| over the inner knots within four periods of either end
    end_knot_jump: float = 0.0
    # shares of every snap limit (``_reserve``): kept free on the whole piece for the jerk
    # steps at its inner knots; kept free near its ends for the kicks of its junctions
    # (the profile's tangential snap offers are held to it there); and what its junctions
    # may take, read by ``planner.junction``
    knot_reserve: float = KNOT_SNAP_SHARE
    end_share: float = KNOT_SNAP_SHARE
    snap_reserve: float = KNOT_SNAP_SHARE
    kind: str = field(default="nurbs", init=False)
    rapid: bool = field(default=False, init=False)
    _caps: Caps | None = field(default=None, init=False, repr=False)
    # the end geometry (``_end_geometry``) at the start and at the end, once evaluated
    _ends: dict = field(default_factory=dict, init=False, repr=False)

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
        g = self._ends.get(at_end)
        if g is None:
            g = self._ends[at_end] = self._evaluate_end(at_end)
        return g

    def _evaluate_end(self, at_end: bool):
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
        s = np.asarray(s, dtype=float)
        flat = s.ravel()
        k, kp, kt, m3, m4 = _local(self.curve, self._u(flat), flat >= self.length)
        return limit_from_geometry(k, kp, kt, self.feed, limits or self.limits, self.period,
                                   self.chord_tol, m4 if self.snap_limited else None
                                   ).reshape(s.shape)

    def end_tangent(self, at_end: bool) -> np.ndarray:
        """Unit tangent at the piece's end (``at_end``) or start, one-sided at knots."""
        return self._end_geometry(at_end).tangent[0]

    def curvature_vector(self, at_end: bool) -> np.ndarray:
        """k N (1/mm) at the piece's end or start, one-sided at knots."""
        return self._end_geometry(at_end).curvature_vector[0]

    def third_vector(self, at_end: bool) -> np.ndarray:
        """p3 = d^3 C / ds^3 (1/mm^2) at the piece's end or start, one-sided: at a C2 knot
        the pieces on either side differ here (``planner.junction`` bounds the jerk step
        v^3 |p3 jump|)."""
        u = self.u1 if at_end else self.u0
        p3 = _third_fourth(self.curve, np.array([u]), np.array([at_end]))[0]
        if not np.isfinite(p3).all():
            return np.zeros(3)
        return p3[0]

    def caps(self, limits: Limits) -> Caps:
        """``nurbs_caps(self, limits)``, kept for the last limits asked for (under the very
        object asked with: a piece split in the reading process comes with its caps for
        that process's equal limits)."""
        if self._caps is None or self._caps[0] is not limits:
            if self._caps is None or self._caps[0] != limits:
                self._caps = (limits, nurbs_caps(self, limits))
            self._caps = (limits, self._caps[1])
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

    Snap (smooth family): at the piece's inner knots, where p3 jumps by D, the jerk steps
    by v^3 D, and the feed keeps (2/3) v^3 |D| / T within the piece's ``knot_reserve`` of
    every snap limit (``planner.junction``'s snap kick); the snap of the profile on the
    curve, tangential and normal, stays within the rest (``_snap_split``), and near the
    piece's ends within what its ``end_share`` leaves.
    """
    pairs, axis_feed, snap = _pairs(limits)
    vc = _cap_feed(piece, limits, pairs, axis_feed)
    if piece.snap_limited:
        vc = min(vc, _knot_feed(piece, limits))
    accel, jerk = _tangential_room(piece, vc, pairs)
    if not piece.snap_limited:
        return Caps(vc, accel, jerk, snap)
    R = (1.0 - piece.knot_reserve) * snap
    if not math.isfinite(R):
        return Caps(vc, accel, jerk, snap)
    if limits != piece.limits:
        # ``snap_reserve`` was fitted to the caps under the split's limits: under others
        # only the knot reserve is known to be free everywhere on the piece
        piece.snap_reserve = min(piece.snap_reserve, piece.knot_reserve)
    shape = piece.shape if piece.shape is not None else _shape_bound(piece)
    ends = (piece.period, (1.0 - piece.end_share) * snap)
    split = _snap_split(shape, vc, accel, jerk, R, ends)
    if split is None:
        # only with other limits than the piece was split with (the limit curve keeps
        # |p4| v^4 within LIMIT_SNAP_SHARE of S): the highest feed where something fits
        lo, hi = 0.0, vc
        while hi - lo > 1e-12 * hi:
            mid = 0.5 * (lo + hi)
            if _snap_split(shape, mid, *_tangential_room(piece, mid, pairs), R, ends) is None:
                hi = mid
            else:
                lo = mid
        vc = lo
        accel, jerk = _tangential_room(piece, vc, pairs)
        split = _snap_split(shape, vc, accel, jerk, R, ends) or \
            (0.0, 0.0, SNAP_OFFERS[0] * R)
    return Caps(vc, *split)


def _cap_feed(piece: NurbsPiece, limits: Limits, pairs, axis_feed: float) -> float:
    """The piece's feed cap before the snap: programmed and machine feed, chord error at
    its largest curvature, its minimum of the limit curve, and half of A and J left
    (``_highest``)."""
    K, Kp, Kt = piece.max_curvature, piece.max_curvature_rate, piece.max_curvature_torsion
    feed = min(piece.feed, limits.feed, axis_feed,
               float(chord_feed(np.array(K), piece.period, piece.chord_tol)))
    if limits == piece.limits:
        feed = min(feed, piece.min_limit * (1.0 - FEED_MARGIN))
    return float(_highest(_one(feed), _one(K), _one(Kp), _one(Kt), pairs)[0])


def _one(x: float) -> np.ndarray:
    return np.array([x], dtype=float)


def _tangential_room(piece: NurbsPiece, vc: float, pairs) -> tuple[float, float]:
    """Tangential acceleration and jerk left at ``vc`` by the normal parts with the piece's
    largest k, |k'| and |k tau| (``_room``), the smallest over ``pairs``."""
    K, Kp, Kt = piece.max_curvature, piece.max_curvature_rate, piece.max_curvature_torsion
    accel = jerk = INF
    for A, J in pairs:
        a_t, j_t = _room(_one(vc), _one(K), _one(Kp), _one(Kt), A, J)
        accel, jerk = min(accel, float(a_t[0])), min(jerk, float(j_t[0]))
    return accel, jerk


# Shares of the snap room R the tangential snap is offered (``_snap_split``), and the
# feed change (a share of the cap) whose duration chooses among them.
SNAP_OFFERS = (0.2, 0.35, 0.5, 0.65, 0.8, 0.9, 1.0)
CHANGE_SHARE = 0.5
_LAMBDA_ROUNDS = 24
_JERK_BANDS = 4


def _snap_terms(shape: np.ndarray, v: float) -> tuple[np.ndarray, ...]:
    """Per row of ``shape``, the coefficients of the bounds on the two orthogonal parts of
    the snap for a profile with feed <= ``v`` (module docstring)::

        tangential  |q - 6 k^2 v^2 a - 3 k k' v^4|                <= |q| + 6 k^2 v^2 |a| + t4 v^4
        normal      |p2 (4 v j + 3 a^2) + 6 p3n v^2 a + p4n v^4|  <= 4 k v |j| + 3 k a^2
                                                                     + 6 n3 v^2 |a| + n4 v^4

    (t4 = 3 k |k'|, n3 = |p3n|, n4 = |p4n|, the parts of p3 and p4 normal to the tangent):
    (6 k^2 v^2, t4 v^4, 4 k v, 3 k, 6 n3 v^2, n4 v^4), each (1, 1, rows)."""
    k, t4, n3, n4 = shape[:, 0], shape[:, 1], shape[:, 2], shape[:, 3]
    v2 = v * v
    v4 = v2 * v2
    return tuple(x[None, None, :] for x in (6.0 * k * k * v2, t4 * v4, 4.0 * k * v, 3.0 * k,
                                            6.0 * n3 * v2, n4 * v4))


def _snap_split(shape: np.ndarray, v: float, accel: float, jerk: float, R: float,
                ends: tuple[float, float] | None = None) -> tuple[float, float, float] | None:
    """(A, J, Q): the tangential acceleration, jerk and snap caps at feed cap ``v`` that
    keep the resultant snap, sqrt(tangential^2 + normal^2) (``_snap_terms``), within ``R``
    on every row of the piece's ``shape``; None where nothing fits.

    A profile that starts and ends with zero acceleration and jerk, with |q| <= Q, has
    |a| <= A - j^2 / (2 Q) at every instant: its jerk needs |j| / Q to build up from zero
    or to fall back to it, and the acceleration moves by at least j^2 / (2 Q) meanwhile,
    on the side where it must still be within A. So with the jerk in the m-th of
    ``_JERK_BANDS`` equal bands of [0, J], |a| is within A - (J (m - 1) / M)^2 / (2 Q) and
    |j| within J m / M, and the bounds (which grow with |a| and |j|) take those.

    For each offer Q = share R (``SNAP_OFFERS``) A and J are the largest common fraction
    lam <= 1 of ``accel`` and ``jerk`` (what the acceleration and jerk limits leave) that
    fits (bisection; every value kept is one that fits); of these, the caps with the
    fastest feed change by ``CHANGE_SHARE`` v are taken. No share is fixed beforehand: a
    straight stretch gives the snap all of R, a tight bend gives the acceleration and
    jerk what they need there. ``ends`` (period T, room): only offers whose snap near a
    run boundary (``_near_end_snap``) is within room are made, if any is."""
    lam = _snap_fractions(shape, v, accel, jerk, R)
    if ends is not None:
        near = np.array([_near_end_snap(shape, v, share * R, ends[0]) for share in SNAP_OFFERS])
        if (near <= ends[1]).any():
            lam[near > ends[1]] = 0.0
        else:
            lam[1:] = 0.0  # the smallest offer leaves the most
    best = None
    for share, x in zip(SNAP_OFFERS, lam):
        if x <= 0.0:
            continue
        caps = (float(x) * accel, float(x) * jerk, share * R)
        if v <= 0.0:
            return caps
        took = transition.feed_change.__wrapped__(3, *caps).time(CHANGE_SHARE * v)
        if best is None or took < best[0]:
            best = (took, caps)
    return None if best is None else best[1]


def _snap_fractions(shape: np.ndarray, v: float, accel: float, jerk: float,
                    R: float) -> np.ndarray:
    """``_snap_split``'s lam per offer (the bisection of its docstring); the compiled
    kernel's ``snap_fits`` where it is there (the same floats, each offer on its own)."""
    if kernel is not None:
        lam = np.empty(len(SNAP_OFFERS))
        kernel.snap_fits(np.ascontiguousarray(shape, dtype=float), v, accel, jerk, R,
                         SNAP_OFFERS, _JERK_BANDS, _LAMBDA_ROUNDS, lam)
        return lam
    c_ta, t_0, c_nj, c_na2, c_na, n_0 = _snap_terms(shape, v)
    Q = np.array(SNAP_OFFERS)[:, None, None] * R
    bands = np.arange(_JERK_BANDS, dtype=float)[None, :, None]
    low, high = bands / _JERK_BANDS, (bands + 1.0) / _JERK_BANDS

    def fits(lam):
        lam = lam[:, None, None]
        j = lam * jerk * high
        a = np.maximum(lam * accel - (lam * jerk * low) ** 2 / (2.0 * Q), 0.0)
        tangential = Q + c_ta * a + t_0
        normal = c_nj * j + (c_na2 * a + c_na) * a + n_0
        return (tangential * tangential + normal * normal <= R * R).all(axis=(1, 2))

    lo = np.zeros(len(SNAP_OFFERS))
    hi = np.ones_like(lo)
    whole = fits(hi)
    for _ in range(_LAMBDA_ROUNDS):
        mid = 0.5 * (lo + hi)
        good = fits(mid)
        lo = np.where(good, mid, lo)
        hi = np.where(good, hi, mid)
    lam = np.where(whole, 1.0, lo)
    lam[~fits(np.zeros_like(lo))] = 0.0
    return lam


def _near_end_snap(shape: np.ndarray, v: float, Q: float, period: float) -> float:
    """Bound on the snap within four periods of a run boundary of a piece of ``shape``
    (feed <= ``v``, tangential snap <= ``Q``): a profile leaves and reaches a boundary
    with zero acceleration and jerk, so there |j| <= 4 T Q and |a| <= 8 T^2 Q, which the
    bounds of ``_snap_terms`` take (what the fourth differences spanning the boundary
    see besides its kick)."""
    c_ta, t_0, c_nj, c_na2, c_na, n_0 = (x[0, 0] for x in _snap_terms(shape, v))
    j, a = 4.0 * period * Q, 8.0 * period * period * Q
    tangential = Q + c_ta * a + t_0
    normal = c_nj * j + (c_na2 * a + c_na) * a + n_0
    return float(np.sqrt(tangential * tangential + normal * normal).max())


def _shape_bound(piece: NurbsPiece) -> np.ndarray:
    """A one-row ``shape`` from the piece's maxima (|p3|, |p4| bound their normal parts),
    for a piece made without its samples."""
    K = piece.max_curvature
    return np.array([[K, 3.0 * K * piece.max_curvature_rate, piece.max_third,
                      piece.max_fourth]])


def _knot_feed(piece: NurbsPiece, limits: Limits) -> float:
    """Highest feed at which the jerk steps at the piece's inner knots, v^3 D, show in the
    fourth differences as at most the piece's ``knot_reserve`` of the path's and every
    limited axis's snap limit (``_jump_feed``)."""
    return _jump_feed(piece.knot_jump, piece.knot_jump_axes, limits, piece.period,
                      piece.knot_reserve)


def _jump_feed(jump: float, jump_axes, limits: Limits, period: float,
               share: float = KNOT_SNAP_SHARE) -> float:
    """Highest feed v with (2/3) v^3 D / T <= ``share`` S for a jump of p3 of
    length ``jump`` (components ``jump_axes``), against the path's and every limited
    axis's snap limit (``planner.junction``'s snap kick of a jerk step)."""
    feed = INF
    for d, S in [(jump, limits.snap)] + [(float(d_i), axis.snap) for d_i, axis
                                          in zip(jump_axes, limits.axes) if axis.limited]:
        if d > 0.0 and math.isfinite(S):
            feed = min(feed, (share * S * period / (_N3_PEAK * d)) ** (1.0 / 3.0))
    return feed


_N3_PEAK = 2.0 / 3.0  # the cardinal cubic B-spline's peak (planner.junction.N3_PEAK)


def _third_fourth(curve, u: np.ndarray, left) -> tuple[np.ndarray, np.ndarray]:
    """p3 and p4 (arc-length derivatives, (m, 3) each, NaN where dC/du = 0) at ``u``."""
    d = curve.derivatives(u, 4, left=left)
    with np.errstate(divide="ignore", invalid="ignore"):
        _, _, p3, p4 = arc_length_derivatives(d[1], d[2], d[3], d[4])
    return p3, p4


def _knot_jumps(curve, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """The knots strictly inside (a, b) and p3(right) - p3(left) at each, (m,), (m, 3)."""
    breaks = curve.breaks
    inner = breaks[(breaks > a) & (breaks < b)]
    if inner.size == 0:
        return inner, np.zeros((0, 3))
    left, _ = _third_fourth(curve, inner, True)
    right, _ = _third_fourth(curve, inner, False)
    jump = right - left
    jump[~np.isfinite(jump).all(axis=1)] = 0.0
    return inner, jump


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
    m3: np.ndarray  # |p3|, 1/mm^2
    m4: np.ndarray  # |p4|, 1/mm^3


def _evaluate(curve, u, left, limit=None):
    """(k, |k'|, |k tau|, v_lim or None, |p3|, |p4|) at parameters ``u``, and a mask of the points
    where the curve is singular (then the first item is None)."""
    k, kp, kt, m3, m4 = _local(curve, u, left)
    bad = ~np.isfinite(k) | ~np.isfinite(kp) | ~np.isfinite(m4)
    if bad.any():
        return None, bad
    return (k, kp, kt, limit(k, kp, kt, m3, m4) if limit is not None else None, m3, m4), bad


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
    k, kp, kt, m3, m4 = _local(curve, u, left)
    bad = np.flatnonzero(~np.isfinite(k) | ~np.isfinite(kp) | ~np.isfinite(kt)
                         | ~np.isfinite(m3) | ~np.isfinite(m4))
    if bad.size:
        near = np.where(left[bad], bad - 1, bad + 1)
        if not (np.isfinite(k[near]).all() and np.isfinite(kp[near]).all()):
            raise ValueError(f"the curve is singular (dC/du = 0) over more than one sample "
                             f"near u = {u[bad[0]]:.12g}")
        k, kp, kt, m3, m4 = k.copy(), kp.copy(), kt.copy(), m3.copy(), m4.copy()
        for x in (k, kp, kt, m3, m4):
            x[bad] = x[near]
    values = (k, kp, kt, limit(k, kp, kt, m3, m4) if limit is not None else None, m3, m4)
    singular = np.zeros(u.size, dtype=bool)
    singular[bad] = True
    return u, left, span, values, singular


def _refine(curve, lo, hi, column, sign, limit):
    """Local maxima of sign * quantity ``column`` (0 k, 1 |k'|, 2 |k tau|, 3 v_lim, 4 |p3|,
    5 |p4|), one in
    each bracket [lo_i, hi_i] (inside one span), by repeated resampling."""
    m = _REFINE_POINTS
    t = np.linspace(0.0, 1.0, m)
    rows = np.arange(len(lo))
    best = 0.5 * (lo + hi)
    for _ in range(_REFINE_ROUNDS):
        uu = lo[:, None] + (hi - lo)[:, None] * t[None, :]
        k, kp, kt, m3, m4 = _local(curve, uu.ravel(), False)
        bad = ~np.isfinite(k) | ~np.isfinite(kp) | ~np.isfinite(kt) | ~np.isfinite(m4) \
            | ~np.isfinite(m3)
        k, kp, kt, m3, m4 = (np.where(bad, 0.0, x) for x in (k, kp, kt, m3, m4))
        f = limit(k, kp, kt, m3, m4) if column == 3 else (k, kp, kt, None, m3, m4)[column]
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
    for column, sign in ((3, -1.0), (3, 1.0), (0, 1.0), (1, 1.0), (2, 1.0), (4, 1.0),
                         (5, 1.0)):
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
    return _Points(u, left, table[:, 0], table[:, 1], table[:, 2], table[:, 3], table[:, 4],
                   table[:, 5])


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


def _cuts(points: _Points, s: np.ndarray, ratio: float,
          cut_after: np.ndarray | None = None) -> list[tuple[int, int]]:
    """Pieces as (first, last) point indices: stretches between critical points, cut at
    samples where v crosses the levels v_min * ratio^i, then merged while max / min of the
    merged piece stays within ``ratio`` (and pieces shorter than ``MIN_PIECE`` always),
    but never across a knot whose left-side index is in ``cut_after``."""
    keep_cut = np.zeros(len(points.u), dtype=bool)
    if cut_after is not None:
        keep_cut[cut_after] = True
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
        if pieces and not keep_cut[pieces[-1][1]]:
            pa, pb, plo, phi = pieces[-1]
            mlo, mhi = min(plo, lo), max(phi, hi)
            short = s[pb] - s[pa] < MIN_PIECE or s[b] - s[a] < MIN_PIECE
            if short or (mlo > 0.0 and mhi <= ratio * mlo):
                pieces[-1] = [pa, b, mlo, mhi]
                continue
        pieces.append([a, b, lo, hi])
    return [(a, b) for a, b, _, _ in pieces]


def _binding_knots(points: _Points, knots: np.ndarray, jumps: np.ndarray, limits: Limits,
                   period: float) -> np.ndarray:
    """Left-side sample indices of the knots whose p3 jump allows a lower feed
    (``_jump_feed``) than the limit curve there: the curve is cut there, so that only the
    junction slows for it (``planner.junction``), not a whole piece."""
    out = []
    for u, jump in zip(knots, jumps):
        at = np.flatnonzero((points.u == u) & points.left)
        if at.size == 0 or at[0] + 1 >= len(points.u):
            continue
        i = int(at[0])
        here = min(points.v[i], points.v[i + 1])
        if _jump_feed(float(np.linalg.norm(jump)), np.abs(jump), limits, period) < here:
            out.append(i)
    return np.array(out, dtype=int)


def _finite_max(values: np.ndarray) -> float:
    """Largest finite value (0 if none): a sample where dC/du = 0 has none."""
    values = values[np.isfinite(values)]
    return float(values.max()) if values.size else 0.0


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


def _shape_columns(points: _Points) -> np.ndarray:
    """(k, 3 k |k'|, |p3 normal|, |p4 normal|) at every point, (n, 4): the tangential parts
    of p3 and p4 are -k^2 and -3 k k' (differentiating p1.p1 = 1 and p1.p2 = 0), so the
    normal parts have the lengths sqrt(|p3|^2 - k^4) and sqrt(|p4|^2 - 9 k^2 k'^2)."""
    k, t4 = points.k, 3.0 * points.k * points.kp
    n3 = np.sqrt(np.maximum(points.m3 * points.m3 - k ** 4, 0.0))
    n4 = np.sqrt(np.maximum(points.m4 * points.m4 - t4 * t4, 0.0))
    return np.column_stack([k, t4, n3, n4])


def _interval_maxima(shape: np.ndarray, first: int, last: int) -> np.ndarray:
    """Rows of ``shape`` for the intervals between consecutive points first..last, each
    the larger of its two ends (every local maximum of each column is a point, refined:
    ``_section_points``); rows that are not finite (dC/du = 0) are dropped."""
    rows = shape[first:last + 1]
    if len(rows) > 1:
        rows = np.maximum(rows[1:], rows[:-1])
    rows = rows[np.isfinite(rows).all(axis=1)]
    return rows if len(rows) else np.zeros((1, 4))


def _window_jumps(knots: np.ndarray, knot_s: np.ndarray, jumps: np.ndarray, u0: float,
                  u1: float, s0: float, s1: float,
                  window: float) -> tuple[float, np.ndarray, float]:
    """The largest sum of |p3 jump| (and per axis) over the knots of [u0, u1] (its ends
    included) within ``window`` of arc length around one inner knot: two jerk steps that
    close show in one fourth difference together; and the largest sum of |p3 jump| over
    the inner knots within ``window`` of either end (at arc lengths ``s0``, ``s1``)."""
    inside = (knots >= u0) & (knots <= u1)
    inner = np.flatnonzero((knots > u0) & (knots < u1))
    if inner.size == 0:
        return 0.0, np.zeros(3), 0.0
    norms = np.linalg.norm(jumps, axis=1)
    jump, axes = 0.0, np.zeros(3)
    for i in inner:
        near = inside & (np.abs(knot_s - knot_s[i]) <= window)
        jump = max(jump, float(norms[near].sum()))
        axes = np.maximum(axes, np.abs(jumps[near]).sum(axis=0))
    at_ends = max(float(norms[inner][np.abs(knot_s[inner] - end) <= window].sum())
                  for end in (s0, s1))
    return jump, axes, at_ends


def _norm(v: np.ndarray) -> float:
    return math.sqrt(float(v.dot(v)))


def _reserve(pieces: list[NurbsPiece], limits: Limits) -> None:
    """Each piece's ``knot_reserve``, ``end_share`` and ``snap_reserve`` (shares of the snap
    limits, against the smallest of the path's and the limited axes').

    ``knot_reserve``: what the kicks at its inner knots, (2/3) v^3 |D| / T, take at its
    feed cap before the snap bounds (v0), at most ``KNOT_SNAP_SHARE``; ``_knot_feed``
    caps the feed where that is not enough. The profile's snap stays within the rest on
    the whole piece (``_snap_split``).

    ``end_share``: what the kicks of its two junctions (``planner.junction.kicks``) need
    at v0, at most ``END_SNAP_SHARE`` (at least ``planner.caps.KINK_SNAP_SHARE`` at the
    curve's ends, which meet other blocks); the profile's tangential snap is offered only
    as much as leaves it free within four periods of the piece's ends
    (``_near_end_snap``), where every profile has zero acceleration and jerk.

    ``snap_reserve``, what ``planner.junction`` lets a junction of the piece take: all
    that the snap near its ends (``_near_end_snap`` with its caps) and the kicks of inner
    knots within four periods of an end leave, so a junction's kick, within the smaller
    of its two pieces', and the snap on either side stay within S together. Two pieces
    with equal caps may share one run (``planner.lookahead``), crossing the junction at
    speed with any acceleration and jerk: theirs is then at most their knot reserves."""
    pairs, axis_feed, snap = _pairs(limits)
    if not math.isfinite(snap) or not pieces:
        return
    budgets = [limits.snap] + [axis.snap for axis in limits.axes if axis.limited]
    T = pieces[0].period
    # (turn, bend, p3 jump) of the path and of every limited axis, per junction
    junctions = []
    for before, after in zip(pieces[:-1], pieces[1:]):
        turn, bend = turn_and_bend(before, after)
        third = jump_of_third(before, after)
        parts = [(_norm(turn), _norm(bend), _norm(third))]
        parts += [(abs(float(t_i)), abs(float(b_i)), abs(float(d_i))) for t_i, b_i, d_i, axis
                  in zip(turn, bend, third, limits.axes) if axis.limited]
        junctions.append(parts)
    for i, piece in enumerate(pieces):
        v = _cap_feed(piece, limits, pairs, axis_feed)
        jumps = [piece.knot_jump] + [float(d) for d, axis in zip(piece.knot_jump_axes,
                                                                 limits.axes) if axis.limited]
        inner = max(_N3_PEAK * d * v ** 3 / (T * S) for d, S in zip(jumps, budgets))
        ends = KINK_SNAP_SHARE if i == 0 or i == len(pieces) - 1 else 0.0
        for j in (i - 1, i):
            if 0 <= j < len(junctions):
                for (t_n, b_n, d_n), S in zip(junctions[j], budgets):
                    ends = max(ends, kicks(t_n, b_n, v, T, d_n)[2] / S)
        # a hair above the need: the junction's own root finding rounds down
        piece.knot_reserve = min(KNOT_SNAP_SHARE, inner * (1.0 + 1e-6))
        piece.end_share = min(END_SNAP_SHARE, ends * (1.0 + 1e-6))
    caps = [piece.caps(limits) for piece in pieces]
    # Pieces with equal caps may share one run: a real jump between them is then kept free
    # on both pieces' whole length, as for an inner knot.
    for i in range(len(pieces) - 1):
        a, b = pieces[i], pieces[i + 1]
        if caps[i] == caps[i + 1] and min(a.end_share, b.end_share) >= _ROUNDING_SHARE:
            for j, piece in ((i, a), (i + 1, b)):
                if piece.knot_reserve < piece.end_share:
                    piece.knot_reserve = piece.end_share
                    piece._caps = None
                    caps[j] = piece.caps(limits)
    for piece, c in zip(pieces, caps):
        shape = piece.shape if piece.shape is not None else _shape_bound(piece)
        near = min(_near_end_snap(shape, c.feed, c.snap, T), (1.0 - piece.knot_reserve) * snap)
        kick = _N3_PEAK * piece.end_knot_jump * c.feed ** 3 / T
        piece.snap_reserve = max(0.0, 1.0 - (near + kick) / snap) * (1.0 - 1e-9)
    for (a, ca), (b, cb) in zip(zip(pieces, caps), zip(pieces[1:], caps[1:])):
        if ca == cb:
            share = min(a.knot_reserve, b.knot_reserve)
            need = min(a.end_share, b.end_share)
            if need < _ROUNDING_SHARE:
                # a jump of rounding size (a cut inside a knot span): its kick, below
                # 1e-9 S, may come on top of the snap without a stop there
                share = max(share, need)
            a.snap_reserve, b.snap_reserve = min(a.snap_reserve, share), min(b.snap_reserve, share)


def split(segment: Nurbs, limits: Limits, period: float,
          chord_tol: float = DEFAULT_CHORD_TOL, ratio: float = RATIO,
          snap: bool = True) -> list[NurbsPiece]:
    """``segment`` as ``NurbsPiece`` sub-blocks, in order (see the module docstring).

    The first piece starts exactly at ``segment.start``, the last ends exactly at
    ``segment.end``, and each piece starts at the previous one's end (the same array).
    Only the last piece carries the segment's ``exact_stop``.
    """
    curve = segment.curve
    feed = segment.feed

    def limit(k, kp, kt, m3, m4):
        return limit_from_geometry(k, kp, kt, feed, limits, period, chord_tol,
                                   m4 if snap else None)

    pieces: list[NurbsPiece] = []
    previous_end = segment.start
    window = 4.0 * period * min(feed, limits.feed)  # arc length of 4 periods at most
    for a, b in _sections(curve):
        pts = _section_points(curve, a, b, limit)
        m3, m4 = pts.m3, pts.m4
        knots, jumps = _knot_jumps(curve, a, b)
        knot_s = curve.arc_length(knots) if knots.size else knots
        cuts = _cuts(pts, _chord_length(curve, pts.u), ratio,
                     _binding_knots(pts, knots, jumps, limits, period) if snap else None)
        ends = curve.arc_length(np.array([pts.u[last] for _, last in cuts]))
        shape = _shape_columns(pts) if snap else None
        for (first, last), s1 in zip(cuts, ends):
            u0, u1 = float(pts.u[first]), float(pts.u[last])
            if u1 <= u0:
                continue
            sl = slice(first, last + 1)
            end = (segment.end if u1 >= curve.knots[-1]
                   else curve.derivatives(np.array([u1]), 0, left=True)[0, 0])
            s0 = pieces[-1].s1 if pieces else 0.0
            s1 = curve.length if u1 >= curve.knots[-1] else float(s1)
            jump, jump_axes, end_jump = _window_jumps(
                knots, knot_s, jumps, u0, u1, float(curve.arc_length(np.array([u0]))[0]),
                s1, window)
            pieces.append(NurbsPiece(
                segment, u0, u1, s0, s1, previous_end, end,
                float(pts.k[sl].max()), float(pts.kp[sl].max()), float(pts.kt[sl].max()),
                float(pts.v[sl].min()), limits, period, chord_tol,
                max_third=_finite_max(m3[sl]), max_fourth=_finite_max(m4[sl]),
                knot_jump=jump, knot_jump_axes=jump_axes, end_knot_jump=end_jump,
                snap_limited=snap,
                shape=_interval_maxima(shape, first, last) if snap else None))
            previous_end = end
    if snap:
        _reserve(pieces, limits)
    if pieces:
        pieces[-1].exact_stop = segment.exact_stop
    return pieces
