"""Corner blending: each G64 corner between two lines becomes a curve within the tolerance.

What lives here: ``Blend`` (the transition curve, with the segment interface the planner
uses everywhere), ``blend_corners`` (a streaming pass that trims the lines at each corner
and puts a blend between them) and ``curve_caps`` (feed, acceleration and jerk caps for a
curve of varying curvature). What does not: planning the feed through the blends (the
lookahead does that, as for any segment) or blending corners that involve arcs (those
keep the junction limits of ``junction``).

The curve. A corner at C between directions ta (in) and tb (out) is replaced by a Bezier
curve of degree 7 with control points

    P_i = C - d w_i ta,   P_(7-i) = C + d w_i tb,   w = (1, 3/4, 1/2, 1/4),  i = 0..3.

P0..P3 lie on the incoming line and P4..P7 on the outgoing one, so the curve's first
three derivatives at each end point along the line: the tangent, the curvature (zero)
and the derivative of curvature (zero) all match the lines. The curve is therefore
continuous in curvature and in its derivative (G3), so the axes' jerk stays continuous
at speed. Its farthest point from C is the middle, at 25.5/128 d |tb - ta| (the curve is
symmetric), so the tolerance fixes d; d is also bounded by half of each adjacent line's
length, so that the two blends of a line at most meet at its middle and never overlap.
(LinuxCNC takes at most a quarter; half lets tessellated curves, whose segments are
shorter than any useful blend, be blended at all.) A full reversal is not blended: the
tool stops there.

Tolerance (as LinuxCNC reads G64): ``G64 P<tol>`` blends within ``tol`` mm; bare G64 and
G64 P0 use the machine's default blend tolerance (``--blend-tol``, 0.01 mm by default).
G61 and exact stop do not blend.
"""

from __future__ import annotations

import math
from math import comb
from typing import Iterable, Iterator

import numpy as np

from gcode.segments import Arc, Dwell, Line

from . import _ORDER, reach, transition
from .caps import Caps
from .junction import junction_feed
from .limits import INF, Limits

_W = np.array([1.0, 0.75, 0.5, 0.25])
# Distance of the curve's middle from the corner per unit d and unit |tb - ta|.
_MIDDLE = float(sum(comb(7, i) * _W[i] for i in range(4)) / 128.0)
# Never blend over more than this share of an adjacent line.
MAX_SHARE = 0.5
# |tb - ta| above this (a turn of more than 179.99 degrees) is a reversal: no blend.
_REVERSAL = 2.0 * math.sin(0.5 * math.radians(179.99))
DEFAULT_BLEND_TOL = 0.01

_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)
_TABLE = 128  # arc-length table intervals in u (cubic Hermite between them: ~1e-9 relative)


def _bernstein(n: int, u: np.ndarray) -> np.ndarray:
    u = u[:, None]
    i = np.arange(n + 1)
    coef = np.array([comb(n, k) for k in range(n + 1)], dtype=float)
    return coef * u**i * (1.0 - u) ** (n - i)


# Every blend is evaluated at the same parameters while it is built: the Gauss-Legendre
# nodes of its arc-length table and a dense grid for its curvature, so their Bernstein
# bases are computed once here.
_EDGES = np.linspace(0.0, 1.0, _TABLE + 1)
_HALF = 0.5 * (_EDGES[1:] - _EDGES[:-1])
_NODES = ((0.5 * (_EDGES[1:] + _EDGES[:-1]))[:, None] + _HALF[:, None] * _GL_X[None, :]).ravel()
_NODE_BASIS = _bernstein(6, _NODES)
_EDGE_BASIS = _bernstein(6, _EDGES)
_DENSE = np.linspace(0.0, 1.0, 513)
_DENSE_BASES = [_bernstein(n, _DENSE) for n in (6, 5, 4)]


class Blend:
    """The transition curve of one corner (see the module docstring).

    Parameters
    ----------
    corner : (3,) corner point C, mm
    t_in, t_out : (3,) unit directions of the incoming and outgoing lines
    d : distance from C to each end of the blend along the lines, mm
    feed : programmed feed, mm/s (the lower of the two lines'); ``rapid`` for G0 corners
    line : source line reported while the blend runs (the outgoing block's)
    """

    kind = "blend"
    exact_stop = False

    def __init__(self, corner, t_in, t_out, d: float, feed, line: int, rapid: bool = False,
                 blend_tol: float | None = None):
        corner = np.asarray(corner, dtype=float)
        self.control = np.vstack([corner - d * w * t_in for w in _W]
                                 + [corner + d * w * t_out for w in _W[::-1]])
        self.corner, self.d = corner, d
        self._t_in, self._t_out = np.asarray(t_in, dtype=float), np.asarray(t_out, dtype=float)
        self.feed, self.line, self.rapid, self.blend_tol = feed, line, rapid, blend_tol
        self.start = self.control[0].copy()
        self.end = self.control[-1].copy()
        # In-plane basis for the planar curvature formulas.
        e1 = t_in
        e2 = t_out - (t_out @ t_in) * t_in
        self._basis = np.vstack([e1, e2 / np.linalg.norm(e2)])
        self._derivs = self._derivative_controls()
        self._caps = None
        self._build_table()
        self._curvature_extremes()

    # -- geometry in the parameter u ------------------------------------------------------
    def _derivative_controls(self):
        out, q, n = [], self.control, 7
        for _ in range(3):
            q = n * (q[1:] - q[:-1])
            n -= 1
            out.append(q)
        return out

    def _eval(self, u: np.ndarray, order: int = 0) -> np.ndarray:
        ctrl = self.control if order == 0 else self._derivs[order - 1]
        return _bernstein(len(ctrl) - 1, u) @ ctrl

    def _speed(self, u: np.ndarray) -> np.ndarray:
        return np.linalg.norm(self._eval(u, 1), axis=1)

    def _build_table(self) -> None:
        speed = np.linalg.norm(_NODE_BASIS @ self._derivs[0], axis=1)
        pieces = (speed.reshape(_TABLE, -1) * _GL_W).sum(axis=1) * _HALF
        self._s_grid = np.concatenate(([0.0], np.cumsum(pieces)))
        self._ds_du = np.linalg.norm(_EDGE_BASIS @ self._derivs[0], axis=1)
        self.length = float(self._s_grid[-1])

    def parameter(self, s: np.ndarray) -> np.ndarray:
        """u(s): the cubic Hermite interpolant of s(u) through the table (exact arc length
        and ds/du at each of its ``_TABLE`` + 1 edges), inverted by Newton's method."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        k = np.clip(np.searchsorted(self._s_grid, s, side="right") - 1, 0, _TABLE - 1)
        h = 1.0 / _TABLE
        s0, s1 = self._s_grid[k], self._s_grid[k + 1]
        m0, m1 = self._ds_du[k] * h, self._ds_du[k + 1] * h
        # s(x) = s0 + m0 x + c2 x^2 + c3 x^3 for x in [0, 1] across the interval
        c2 = 3.0 * (s1 - s0) - 2.0 * m0 - m1
        c3 = 2.0 * (s0 - s1) + m0 + m1
        width = s1 - s0
        x = np.divide(s - s0, width, out=np.zeros_like(s), where=width > 0)
        for _ in range(4):
            f = s0 + x * (m0 + x * (c2 + x * c3)) - s
            slope = m0 + x * (2.0 * c2 + 3.0 * x * c3)
            x = np.clip(x - np.divide(f, slope, out=np.zeros_like(f), where=slope > 0), 0.0, 1.0)
        return (k + x) * h

    def _planar(self, u: np.ndarray, bases=None):
        b = self._basis.T
        if bases is None:
            d1, d2, d3 = (self._eval(u, k) @ b for k in (1, 2, 3))
        else:
            d1, d2, d3 = (basis @ (ctrl @ b) for basis, ctrl in zip(bases, self._derivs))
        cross12 = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        cross13 = d1[:, 0] * d3[:, 1] - d1[:, 1] * d3[:, 0]
        speed = np.hypot(d1[:, 0], d1[:, 1])
        dot12 = (d1 * d2).sum(axis=1)
        kappa = cross12 / speed**3
        dkappa_du = cross13 / speed**3 - 3.0 * cross12 * dot12 / speed**5
        return kappa, dkappa_du / speed

    def _curvature_extremes(self) -> None:
        kappa, rate = self._planar(_DENSE, _DENSE_BASES)
        # Dense sampling of smooth polynomial ratios; 1 % covers what falls between samples.
        self.max_curvature = 1.01 * float(np.max(np.abs(kappa)))
        self.max_curvature_rate = 1.01 * float(np.max(np.abs(rate)))

    # -- the segment interface -------------------------------------------------------------
    torsion = 0.0

    def point(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        out = self._eval(self.parameter(s.ravel())).reshape(s.shape + (3,))
        out[s >= self.length] = self.end
        out[s <= 0.0] = self.start
        return out

    def tangent(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        d1 = self._eval(self.parameter(s.ravel()), 1)
        return (d1 / np.linalg.norm(d1, axis=1)[:, None]).reshape(s.shape + (3,))

    def curvature(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        return np.abs(self._planar(self.parameter(s.ravel()))[0]).reshape(s.shape)

    def end_tangent(self, at_end: bool) -> np.ndarray:
        """The outgoing line's direction at the end, the incoming one's at the start."""
        return self._t_out if at_end else self._t_in

    def curvature_vector(self, at_end: bool) -> np.ndarray:
        """k N at either end: zero, the curve leaves and joins the lines straight."""
        return np.zeros(3)

    def caps(self, limits: Limits) -> Caps:
        """Caps for the lookahead (``planner.caps.segment_caps`` knows only lines and arcs)."""
        if self._caps is None or self._caps[0] is not limits:
            feed = limits.rapid if self.rapid else min(self.feed, limits.feed)
            caps = curve_caps(feed, self.max_curvature, self.max_curvature_rate, limits)
            self._caps = (limits, caps)
        return self._caps[1]

    def deviation(self) -> float:
        """Distance of the curve's farthest point (its middle) from the corner, mm."""
        return float(np.linalg.norm(self._eval(np.array([0.5]))[0] - self.corner))


def blend_distance(t_in: np.ndarray, t_out: np.ndarray, tol: float, len_in: float,
                   len_out: float) -> float:
    """d for a corner (see the module docstring); 0 where no blend is made."""
    turn = float(np.linalg.norm(t_out - t_in))
    if turn <= 0.0 or turn >= _REVERSAL:
        return 0.0
    return min(tol / (_MIDDLE * turn), MAX_SHARE * len_in, MAX_SHARE * len_out)


def _room(v: float, k: float, k_s: float, A: float, J: float, share_j: float):
    """Tangential acceleration and jerk left at feed v on a planar curve.

    Frenet frame, curvature k(s), path feed v, tangential a and j::

        acceleration = a T + k v^2 N
        jerk         = (j - k^2 v^3) T + (3 k v a + k' v^3) N

    ``share_j`` of J is kept for the tangential jerk; the tangential acceleration gets what
    the centripetal part and the normal jerk leave. Negative values: infeasible at v.
    """
    kv2 = k * v * v
    a_t = math.sqrt(A * A - kv2 * kv2) if A * A > kv2 * kv2 else -1.0
    if not math.isfinite(J):
        return a_t, INF
    reserved = share_j * J + k * k * v**3
    if reserved >= J:
        return -1.0, -1.0
    normal = math.sqrt(J * J - reserved * reserved) - k_s * v**3
    if normal < 0.0:
        return -1.0, -1.0
    if k * v > 0.0:
        a_t = min(a_t, normal / (3.0 * k * v))
    coupling = 3.0 * k * v * max(a_t, 0.0) + k_s * v**3
    return a_t, math.sqrt(max(J * J - coupling * coupling, 0.0)) - k * k * v**3


# A blend is short and usually run at one feed, so its tangential profile keeps little:
# what the caps trade for a higher feed through the corner.
BLEND_SHARE_ACCEL = 0.1
BLEND_SHARE_JERK = 0.25


def curve_caps(feed: float, k: float, k_s: float, limits: Limits,
               share_a: float = BLEND_SHARE_ACCEL, share_j: float = BLEND_SHARE_JERK) -> Caps:
    """Caps for a planar curve with |curvature| <= k (1/mm) and |dk/ds| <= k_s (1/mm^2).

    The highest feed <= ``feed`` at which the tangential profile keeps at least
    ``share_a`` of the path's (and every limited axis's) acceleration and ``share_j`` of
    its jerk; each axis's component of the acceleration and jerk is at most the
    resultant, so the axis limits are applied to the resultant too.
    """
    pairs = [(limits.accel, limits.jerk)]
    snap = limits.snap
    for axis in limits.axes:
        if axis.limited:
            feed = min(feed, axis.velocity)
            snap = min(snap, axis.snap)
            pairs.append((axis.acceleration, axis.jerk))

    def admissible(v: float) -> bool:
        for A, J in pairs:
            a_t, j_t = _room(v, k, k_s, A, J, share_j)
            # j_t equals share_j * J by construction wherever a_t is jerk-bound: compare
            # with a margin for rounding.
            if (math.isfinite(A) and a_t < share_a * A) or \
                    (math.isfinite(J) and j_t < share_j * J * (1.0 - 1e-9)):
                return False
        return True

    lo, hi = 0.0, feed
    if admissible(feed):
        lo = feed
    # Each condition holds from 0 up to its limit feed: bisect to 1e-12 relative.
    while hi - lo > 1e-12 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if admissible(mid) else (lo, mid)
    rooms = [_room(lo, k, k_s, A, J, share_j) for A, J in pairs]
    return Caps(lo, min(r[0] for r in rooms), min(r[1] for r in rooms), snap)


def _direction(line: Line) -> np.ndarray:
    return (line.end - line.start) / line.length


def _trimmed(line: Line, start_cut: float, end_cut: float) -> Line | None:
    """``line`` shortened by the given lengths at each end (None if nothing is left)."""
    if start_cut <= 0.0 and end_cut <= 0.0:
        return line
    L = line.length
    if L - start_cut - end_cut <= 1e-12 * max(L, 1.0):
        return None
    d = _direction(line)
    start = line.start + start_cut * d if start_cut > 0.0 else line.start
    end = line.end - end_cut * d if end_cut > 0.0 else line.end
    return Line(start, end, line.feed, line.line, rapid=line.rapid,
                exact_stop=line.exact_stop, blend_tol=line.blend_tol)


def _worth_blending(family: str, blend: Blend, feed: float, len_in: float, len_out: float,
                    limits: Limits) -> bool:
    """Whether passing the corner through ``blend`` loses less time than stopping there.

    Against passing the corner at F (the lower of the two feeds, or what half of the
    shorter line lets the tool reach from rest), a stop loses T(F), the duration of the
    fastest change 0 -> F (half of it on each side). Passing the blend at its cap vb loses
    T(F - vb) (F - vb) / F on the two changes F -> vb -> F, plus l (1/vb - 1/F) on the
    blend of length l itself.
    """
    A, J, S = limits.accel, limits.jerk, limits.snap
    change = transition.feed_change(_ORDER[family], A, J, S)
    F = min(feed, reach(family, 0.5 * min(len_in, len_out), 0.0, feed, A, J, S))
    vb = min(blend.caps(limits).feed, F)
    if vb <= 0.0:
        return False
    loss_blend = change.time(F - vb) * (F - vb) / F + blend.length * (1.0 / vb - 1.0 / F)
    return loss_blend < change.time(F)


def blend_corners(segments: Iterable[Line | Arc | Dwell], limits: Limits, period: float,
                  default_tol: float = DEFAULT_BLEND_TOL, family: str = "smooth",
                  exact_stop: bool = False) -> Iterator[Line | Arc | Dwell | Blend]:
    """Stream ``segments`` with every blendable corner replaced by a ``Blend``.

    A corner is blended when both sides are lines of the same kind (two feed moves or two
    rapids) that turn no rotary axis, the incoming one is in G64 mode (not G61) and not ``exact_stop``, the turn is
    large enough that passing it unblended would limit the feed below both lines' feeds
    (``junction.junction_feed``) yet not a reversal, and the blend loses less time than
    stopping would (``_worth_blending``): a sharp corner with a tight tolerance gives a
    blend so tightly curved that its feed cap is a few mm/s, and stopping is then faster.
    """
    held: Line | Arc | Dwell | None = None  # the segment waiting for its successor
    held_cut = 0.0  # how much of ``held`` a blend at its start already took
    for seg in segments:
        if isinstance(seg, Line) and seg.length < 1e-9:
            continue
        if held is None:
            held, held_cut = seg, 0.0
            continue
        d = 0.0
        if (not exact_stop and isinstance(held, Line) and isinstance(seg, Line)
                and not held.exact_stop and held.rapid == seg.rapid
                and held.rotary is None and seg.rotary is None):  # rotary: exact corner
            t_in, t_out = _direction(held), _direction(seg)
            feed_in = limits.rapid if held.rapid else min(held.feed, limits.feed)
            feed_out = limits.rapid if seg.rapid else min(seg.feed, limits.feed)
            kink = junction_feed(held, seg, limits, period, family)
            if kink < min(feed_in, feed_out):
                tol = held.blend_tol if held.blend_tol else default_tol
                d = blend_distance(t_in, t_out, tol, held.length, seg.length)
        blend = None
        if d > 0.0:
            feed = None if held.rapid else min(held.feed, seg.feed)
            blend = Blend(held.end, t_in, t_out, d, feed, seg.line, rapid=held.rapid,
                          blend_tol=held.blend_tol)
            if not _worth_blending(family, blend, min(feed_in, feed_out), held.length,
                                   seg.length, limits):
                blend = None
        if blend is not None:
            before = _trimmed(held, held_cut, d)
            if before is not None:
                yield before
            yield blend
            held, held_cut = seg, d
        else:
            rest = _trimmed(held, held_cut, 0.0) if isinstance(held, Line) else held
            if rest is not None:
                yield rest
            held, held_cut = seg, 0.0
    if held is not None:
        rest = _trimmed(held, held_cut, 0.0) if isinstance(held, Line) else held
        if rest is not None:
            yield rest
