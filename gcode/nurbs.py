"""NURBS curves: the record a G06.2 / G5.2 / G6.2 block sequence describes, and its segment.

What lives here:

* ``NurbsCurve``: degree, control points (n, 3) mm, weights (n,) and knots (n + order,),
  validated on construction (``NurbsError`` names the rule and the offending index);
  bulk evaluation of positions and derivatives in the parameter u (scipy's ``BSpline`` on
  homogeneous coordinates), one-sided at knots when asked; arc length ``s(u)`` by adaptive
  Gauss-Legendre quadrature and its inverse ``u(s)`` (a piecewise Chebyshev table fitted
  to a safeguarded Newton solve on the exact integrand).
* ``geometry``: tangent, curvature, its arc-length derivative and the binormal part of the
  third arc-length derivative from the u-derivatives.
* ``Nurbs``: the segment (same interface as ``segments.Line`` and ``segments.Arc``:
  ``start``, ``end``, ``length``, vectorised ``point(s)``, ``tangent(s)``, ``curvature(s)``).

What does not: G-code words or modal state (``interpreter`` collects the blocks and turns a
``NurbsError`` into a diagnostic), or feed limits and splitting into sub-blocks
(``planner.nurbs``).

Conventions: u runs over [knots[0], knots[-1]]; arc length s over [0, length] mm. The knot
vector must be clamped, so the curve starts at the first control point and ends at the
last; ``Nurbs.point`` returns them bit-exactly at s = 0 and s = length.

Arc length: each knot span is integrated with 16-point Gauss-Legendre, halved until the
whole-interval and two-halves values differ by at most ``ARC_TOL`` (1e-13) of the length;
the halves are kept, so the total is good to about 1e-13 relative or better (all reference
lengths agree to 3e-15, the exact circle's 100 pi to 2e-16). ``solve`` inverts it by
Newton on ``s(u) = s_i + GL(u_i, u)`` within the table interval [u_i, u_(i+1)] holding s,
where the 16-point rule has converged, to 2e-16 of the length. ``param``, the fast path
the sampler uses, evaluates a 16-term Chebyshev series of u(s) per piece of that table,
fitted to ``solve`` and checked against it at 15 other points per piece when the curve is
first inverted: the point it gives lies within ``INVERSE_TOL`` (2e-15) of the length along
the curve from the exact one, plus a few ulp of u times |dC/du| (u resolves no better).
That costs about 0.4 us per sample instead of tens of B-spline evaluations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:  # scipy.interpolate takes ~0.6 s to import: only when a curve is evaluated
    from scipy.interpolate import BSpline

MAX_ORDER = 6  # Fanuc accepts rank 2..4; the issue asks for up to 6 (degree 5)
ARC_TOL = 1e-13
# Two control points closer than this (mm) meet: an interior knot of full multiplicity
# (order) is a break of the curve unless the points on both sides of it meet.
GAP_TOL = 1e-9

# u(s): Chebyshev series with this many terms per piece, fitted until its points lie within
# this fraction of the length (along the curve) of the root-finding inverse's
CHEB_NODES = 16
INVERSE_TOL = 2e-15  # of the length, in arc length
_INVERSE_DEPTH = 8

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_MAX_HALVINGS = 60

RULES = {
    "degree": "the degree must be an integer from 1 to 5 (order 2 to 6)",
    "shape": "control points must be (n, 3) and weights (n,)",
    "too_few_points": "at least order control points are needed",
    "control_point": "control point coordinates must be finite",
    "weight": "weights must be finite and greater than 0",
    "knot_count": "the number of knots must be the number of control points plus the order",
    "knot_value": "knots must be finite",
    "knot_order": "knots must not decrease",
    "clamped_start": "the first order knots must be equal",
    "clamped_end": "the last order knots must be equal",
    "multiplicity": "no knot may repeat more than order times",
    "gap": "at an interior knot repeated order times the curve breaks unless the control "
           "points on both sides of it meet",
}
"""Validation rules, by the name ``NurbsError.rule`` carries."""


class NurbsError(ValueError):
    """A NURBS definition that breaks one of ``RULES``, as data.

    Attributes
    ----------
    rule : str
        A key of ``RULES``.
    item : {"knot", "weight", "control point", None}
        What ``index`` counts.
    index : int or None
        0-based index of the offending knot, weight or control point (the first one found).
    message : str
        Lower-case, says what was found and what was expected.
    """

    def __init__(self, rule: str, message: str, item: str | None = None,
                 index: int | None = None):
        super().__init__(message)
        self.rule, self.message, self.item, self.index = rule, message, item, index


def _fmt(x: float) -> str:
    return f"{x:.12g}"


def _validate(degree, points: np.ndarray, weights: np.ndarray, knots: np.ndarray) -> None:
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) \
            or not 1 <= degree <= MAX_ORDER - 1:
        raise NurbsError("degree", f"degree {degree!r} is not supported; expected an integer "
                         f"from 1 to {MAX_ORDER - 1} (order 2 to {MAX_ORDER})")
    order = degree + 1
    if points.ndim != 2 or points.shape[1] != 3:
        raise NurbsError("shape", f"control points must have shape (n, 3), got {points.shape}")
    n = len(points)
    if weights.shape != (n,):
        raise NurbsError("shape", f"{n} control points need {n} weights, got shape "
                         f"{weights.shape}")
    if n < order:
        raise NurbsError("too_few_points", f"{n} control points are too few for order {order}; "
                         f"at least {order} are needed")
    bad = np.flatnonzero(~np.all(np.isfinite(points), axis=1))
    if len(bad):
        raise NurbsError("control_point", f"control point {bad[0]} has a coordinate that is not "
                         "a finite number", "control point", int(bad[0]))
    bad = np.flatnonzero(~(np.isfinite(weights) & (weights > 0.0)))
    if len(bad):
        raise NurbsError("weight", f"weight {bad[0]} is {_fmt(weights[bad[0]])}; weights must be "
                         "finite and greater than 0", "weight", int(bad[0]))
    if knots.ndim != 1 or len(knots) != n + order:
        raise NurbsError("knot_count", f"{n} control points of order {order} need {n + order} "
                         f"knots, got {knots.size}", "knot", min(knots.size, n + order))
    bad = np.flatnonzero(~np.isfinite(knots))
    if len(bad):
        raise NurbsError("knot_value", f"knot {bad[0]} is not a finite number", "knot",
                         int(bad[0]))
    bad = np.flatnonzero(np.diff(knots) < 0.0)
    if len(bad):
        i = int(bad[0]) + 1
        raise NurbsError("knot_order", f"knot {i} ({_fmt(knots[i])}) is smaller than knot {i - 1} "
                         f"({_fmt(knots[i - 1])}); knots must not decrease", "knot", i)
    bad = np.flatnonzero(knots[1:order] != knots[0])
    if len(bad):
        i = int(bad[0]) + 1
        raise NurbsError("clamped_start", f"knot {i} ({_fmt(knots[i])}) differs from knot 0 "
                         f"({_fmt(knots[0])}); the first {order} knots must be equal (clamped)",
                         "knot", i)
    m = len(knots)
    bad = np.flatnonzero(knots[m - order:m - 1] != knots[-1])
    if len(bad):
        i = m - order + int(bad[0])
        raise NurbsError("clamped_end", f"knot {i} ({_fmt(knots[i])}) differs from the last knot "
                         f"({_fmt(knots[-1])}); the last {order} knots must be equal (clamped)",
                         "knot", i)
    values, first, counts = np.unique(knots, return_index=True, return_counts=True)
    bad = np.flatnonzero(counts > order)
    if len(bad):
        j = int(bad[0])
        where = ("the first knot" if j == 0 else "the last knot" if j == len(values) - 1
                 else "interior knot")
        raise NurbsError("multiplicity", f"{where} {_fmt(values[j])} repeats {counts[j]} times "
                         f"(knots {first[j]} to {first[j] + counts[j] - 1}); at most {order} "
                         "are allowed", "knot", int(first[j] + order))
    for j in np.flatnonzero(counts[1:-1] == order) + 1:
        # the curve ends at control point first - 1 and restarts at control point first
        i = int(first[j])
        gap = float(np.linalg.norm(points[i] - points[i - 1]))
        if gap > GAP_TOL:
            raise NurbsError("gap", f"knot {_fmt(values[j])} repeats {order} times, which breaks "
                             f"the curve between control points {i - 1} and {i}, {gap:.6g} mm "
                             "apart; they must coincide", "control point", i)


class Geometry(NamedTuple):
    """Differential geometry at a set of parameters (m points).

    speed : (m,) |dC/du|, mm per unit of u
    tangent : (m, 3) unit tangent T
    curvature : (m,) k, 1/mm
    curvature_vector : (m, 3) k N = d^2 C / ds^2, 1/mm
    curvature_rate : (m,) dk/ds, 1/mm^2 (signed; at an inflection its one-sided magnitude)
    curvature_torsion : (m,) |k * torsion| = |B . d^3 C / ds^3|, 1/mm^2
    """

    speed: np.ndarray
    tangent: np.ndarray
    curvature: np.ndarray
    curvature_vector: np.ndarray
    curvature_rate: np.ndarray
    curvature_torsion: np.ndarray


def geometry(d: np.ndarray) -> Geometry:
    """Frenet quantities from u-derivatives ``d`` of shape (4, m, 3) (C, C', C'', C''').

    With X = C' x C'', sigma = |C'|: k = |X| / sigma^3,
    dk/du = (X . X') / (|X| sigma^3) - 3 |X| (C' . C'') / sigma^5 with X' = C' x C''',
    k tau = (X . C''') / (|X| sigma^3). Where |X| vanishes (an inflection; any point of a
    straight stretch) the binormal is undefined: k tau is taken as 0 and |dk/ds| as
    |X'| / sigma^4. Both are capped by the part of d^3 C / ds^3 normal to T, which bounds
    them (d^3 C / ds^3 = -k^2 T + k' N + k tau B). Points where C' = 0 give NaN.
    """
    d1, d2, d3 = d[1], d[2], d[3]
    sigma = np.linalg.norm(d1, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        T = d1 / sigma[:, None]
        X = np.cross(d1, d2)
        xn = np.linalg.norm(X, axis=-1)
        s3 = sigma ** 3
        k = xn / s3
        d2T = np.sum(d2 * T, axis=-1)
        kvec = (d2 - d2T[:, None] * T) / (sigma ** 2)[:, None]
        Xu = np.cross(d1, d3)
        sigma_u = d2T  # d sigma / du = C' . C'' / sigma
        flat = xn <= 1e-14 * sigma * np.linalg.norm(d2, axis=-1) + 1e-300
        xdot = np.where(flat, np.linalg.norm(Xu, axis=-1),
                        np.sum(X * Xu, axis=-1) / np.where(flat, 1.0, xn))
        k_rate = (xdot / s3 - 3.0 * xn * sigma_u / sigma ** 4) / sigma
        k_tau = np.where(flat, 0.0, np.abs(np.sum(X * d3, axis=-1)) / (np.where(flat, 1.0, xn) * s3))
        # the part of d^3C/ds^3 normal to T: C'''_perp / sigma^3 - 3 C''_perp sigma_u / sigma^4
        d3T = np.sum(d3 * T, axis=-1)
        n3 = (d3 - d3T[:, None] * T) / s3[:, None] - 3.0 * (d2 - d2T[:, None] * T) \
            * (sigma_u / sigma ** 4)[:, None]
        bound = np.linalg.norm(n3, axis=-1)
    k_rate = np.where(np.abs(k_rate) > bound, np.sign(k_rate) * bound, k_rate)
    k_tau = np.minimum(k_tau, bound)
    return Geometry(sigma, T, k, kvec, k_rate, k_tau)


@dataclass(frozen=True, eq=False)
class NurbsCurve:
    """A clamped NURBS curve, validated on construction (raises ``NurbsError``).

    Attributes
    ----------
    degree : int
        1 to 5; the order (Fanuc's rank) is ``degree + 1``.
    control_points : (n, 3) float, mm
    weights : (n,) float, > 0
    knots : (n + order,) float, non-decreasing, clamped
    """

    degree: int
    control_points: np.ndarray
    weights: np.ndarray
    knots: np.ndarray

    def __post_init__(self) -> None:
        points = np.array(self.control_points, dtype=float)
        weights = np.array(self.weights, dtype=float)
        knots = np.array(self.knots, dtype=float)
        _validate(self.degree, points, weights, knots)
        for name, value in (("control_points", points), ("weights", weights), ("knots", knots)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "degree", int(self.degree))

    @property
    def order(self) -> int:
        return self.degree + 1

    @property
    def domain(self) -> tuple[float, float]:
        return float(self.knots[0]), float(self.knots[-1])

    @cached_property
    def breaks(self) -> np.ndarray:
        """Distinct knot values, from the first to the last (the ends of the knot spans)."""
        return np.unique(self.knots)

    @cached_property
    def multiplicities(self) -> np.ndarray:
        """How often each of ``breaks`` occurs in the knot vector."""
        return np.unique(self.knots, return_counts=True)[1]

    @cached_property
    def _splines(self) -> tuple[BSpline, BSpline]:
        """The homogeneous curve (w P, w) as a B-spline in u, and the same reversed (in -u),
        which evaluates left-sided limits at knots."""
        from scipy.interpolate import BSpline

        c = np.column_stack([self.control_points * self.weights[:, None], self.weights])
        p = self.degree
        forward = BSpline.construct_fast(self.knots, c, p)
        backward = BSpline.construct_fast(np.ascontiguousarray(-self.knots[::-1]),
                                          np.ascontiguousarray(c[::-1]), p)
        return forward, backward

    def _homogeneous(self, u: np.ndarray, order: int, left) -> np.ndarray:
        """(order + 1, m, 4) u-derivatives of (w P, w)."""
        forward, backward = self._splines
        h = np.empty((order + 1,) + u.shape + (4,))
        if np.ndim(left) == 0:
            for nu in range(order + 1):
                h[nu] = backward(-u, nu) * (-1.0) ** nu if left else forward(u, nu)
            return h
        left = np.asarray(left, dtype=bool)
        ul, ur = -u[left], u[~left]
        for nu in range(order + 1):
            h[nu][~left] = forward(ur, nu)
            h[nu][left] = backward(ul, nu) * (-1.0) ** nu
        return h

    def derivatives(self, u, order: int = 3, left=False) -> np.ndarray:
        """Position and u-derivatives up to ``order`` (<= 3) at parameters ``u``.

        Parameters
        ----------
        u : (m,) float
            Parameters within ``domain``.
        left : bool or (m,) bool
            Where True, the limit from below (the span that ends at u when u is a knot);
            elsewhere from above (the span that starts at u), except at the last knot.

        Returns
        -------
        (order + 1, m, 3) float
            ``[C, dC/du, d2C/du2, ...]`` in mm per power of u.
        """
        u = np.atleast_1d(np.asarray(u, dtype=float))
        h = self._homogeneous(u, order, left)
        # Leibniz on A = w C: C^(k) = (A^(k) - sum_{i=1..k} binom(k, i) w^(i) C^(k-i)) / w
        w = h[..., 3:]
        inv = 1.0 / w[0]
        out = np.empty((order + 1,) + u.shape + (3,))
        for k in range(order + 1):
            acc = h[k, ..., :3]
            for i in range(1, k + 1):
                acc = acc - math.comb(k, i) * w[i] * out[k - i]
            out[k] = acc * inv
        return out

    def points(self, u) -> np.ndarray:
        """Positions (m, 3) at parameters ``u``."""
        return self.derivatives(u, 0)[0]

    def speed(self, u, left=False) -> np.ndarray:
        """|dC/du| at parameters ``u`` (mm per unit of u): |A' w - w' A| / w^2."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        h = self._homogeneous(u, 1, left)
        w, dw = h[0, :, 3], h[1, :, 3]
        x = h[1, :, :3] * w[:, None]
        x -= h[0, :, :3] * dw[:, None]
        return np.sqrt(np.einsum("ij,ij->i", x, x)) / (w * w)

    # ------------------------------------------------------------------ arc length

    def _gauss(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """16-point Gauss-Legendre integral of |C'| over each [a_i, b_i]."""
        half = 0.5 * (b - a)
        u = (0.5 * (a + b))[:, None] + half[:, None] * _GL_X[None, :]
        return half * (self.speed(u.ravel()).reshape(u.shape) @ _GL_W)

    @cached_property
    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        """Arc-length table: parameters (K + 1,) and arc lengths (K + 1,) at the ends of the
        intervals on which 16-point Gauss-Legendre has converged (see the module docstring)."""
        a, b = self.breaks[:-1], self.breaks[1:]
        whole = self._gauss(a, b)
        tol = ARC_TOL * max(float(whole.sum()), 1e-300)
        done_a, done_len = [], []
        for _ in range(_MAX_HALVINGS):
            mid = 0.5 * (a + b)
            left, right = self._gauss(a, mid), self._gauss(mid, b)
            ok = np.abs(left + right - whole) <= tol
            ok |= (mid <= a) | (mid >= b)  # cannot halve further
            done_a += [a[ok], mid[ok]]
            done_len += [left[ok], right[ok]]
            keep = ~ok
            if not keep.any():
                break
            a = np.concatenate([a[keep], mid[keep]])
            b = np.concatenate([mid[keep], b[keep]])
            whole = np.concatenate([left[keep], right[keep]])
        starts = np.concatenate(done_a)
        lengths = np.concatenate(done_len)
        order = np.argsort(starts, kind="stable")
        u_nodes = np.append(starts[order], self.knots[-1])
        s_nodes = np.concatenate([[0.0], np.cumsum(lengths[order])])
        return u_nodes, s_nodes

    @property
    def length(self) -> float:
        """Arc length, mm."""
        return float(self._table[1][-1])

    def arc_length(self, u) -> np.ndarray:
        """Arc length s(u) from the start (mm) at parameters ``u``."""
        u = np.clip(np.atleast_1d(np.asarray(u, dtype=float)), *self.domain)
        u_nodes, s_nodes = self._table
        i = np.clip(np.searchsorted(u_nodes, u, side="right") - 1, 0, len(u_nodes) - 2)
        return s_nodes[i] + self._gauss(u_nodes[i], u)

    def solve(self, s, tol: float = 2e-16) -> np.ndarray:
        """The parameter u at arc lengths ``s`` by root finding (slow; ``param`` is the fast
        path and falls back to this): s(u) within ``tol`` of the length of s, or u within
        1e-16 of the u range.

        Newton on s_i + GL(u_i, u) - s within the table interval [u_i, u_(i+1)] holding s,
        from linear interpolation in the table; a step that leaves the bracket (or meets
        C' = 0) bisects instead.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        u_nodes, s_nodes = self._table
        s = np.clip(s, 0.0, s_nodes[-1])
        i = np.clip(np.searchsorted(s_nodes, s, side="right") - 1, 0, len(u_nodes) - 2)
        lo, hi = u_nodes[i].copy(), u_nodes[i + 1].copy()
        sa, sb = s_nodes[i], s_nodes[i + 1]
        span = np.where(sb > sa, sb - sa, 1.0)
        u = lo + (hi - lo) * np.clip((s - sa) / span, 0.0, 1.0)
        base = u_nodes[i]
        utol = 1e-16 * (u_nodes[-1] - u_nodes[0])
        ftol = tol * s_nodes[-1]
        active = np.flatnonzero(hi > lo)
        for _ in range(100):
            if active.size == 0:
                break
            ua = u[active]
            f = sa[active] + self._gauss(base[active], ua) - s[active]
            d = self.speed(ua)
            below = f < 0.0
            lo[active] = np.where(below, ua, lo[active])
            hi[active] = np.where(below, hi[active], ua)
            with np.errstate(divide="ignore", invalid="ignore"):
                new = ua - f / d
            bad = ~np.isfinite(new) | (new <= lo[active]) | (new >= hi[active])
            new = np.where(bad, 0.5 * (lo[active] + hi[active]), new)
            hit = np.abs(f) <= ftol
            done = hit | (np.abs(new - ua) <= utol) | (hi[active] - lo[active] <= utol)
            u[active] = np.where(hit, ua, new)
            active = active[~done]
        return u

    @cached_property
    def _inverse(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Piecewise Chebyshev series of u(s): breakpoints in s (J + 1,), u at them (J + 1,),
        coefficients (J, CHEB_NODES) of u minus its chord through the two ends (so that
        rounding scales with that small remainder, not with u), and a flag per piece that is
        True where the series did not reach ``INVERSE_TOL`` (there ``param`` solves instead:
        next to a point where C' = 0, u(s) behaves like a square root)."""
        u_nodes, s_nodes = self._table
        tol = INVERSE_TOL * s_nodes[-1]
        n = CHEB_NODES
        x_fit = np.cos(np.pi * (np.arange(n) + 0.5) / n)          # first-kind nodes
        x_chk = np.cos(np.pi * (np.arange(n - 1) + 0.5) / (n - 1))  # other points inside
        basis_fit = np.cos(np.outer(np.arange(n), np.arccos(x_fit)))  # (n, n): T_j(x_k)
        basis_chk = np.cos(np.outer(np.arccos(x_chk), np.arange(n)))  # (n - 1, n)
        keep = s_nodes[1:] > s_nodes[:-1]
        a, b = s_nodes[:-1][keep], s_nodes[1:][keep]
        ua, ub = u_nodes[:-1][keep], u_nodes[1:][keep]
        pieces = []
        for depth in range(_INVERSE_DEPTH + 1):
            mid, half = 0.5 * (a + b), 0.5 * (b - a)
            chord_mid, chord_half = 0.5 * (ua + ub), 0.5 * (ub - ua)

            def remainder(x):
                u = self.solve((mid[:, None] + half[:, None] * x).ravel()).reshape(len(a), -1)
                return u - (chord_mid[:, None] + chord_half[:, None] * x), u

            coef = remainder(x_fit)[0] @ basis_fit.T * (2.0 / n)
            coef[:, 0] *= 0.5
            r_chk, u_chk = remainder(x_chk)
            speed = self.speed(u_chk.ravel()).reshape(u_chk.shape)
            # u itself resolves only ulp(u) * speed along the curve: allow a few of those
            err = np.abs(coef @ basis_chk.T - r_chk) * speed - 8e-16 * np.abs(u_chk) * speed
            good = np.max(err, axis=1) <= tol
            ok = good | (depth == _INVERSE_DEPTH)
            pieces.append((a[ok], ua[ok], coef[ok], ~good[ok]))
            if ok.all():
                break
            bad = ~ok
            u_mid = self.solve(mid[bad])
            a, b = np.concatenate([a[bad], mid[bad]]), np.concatenate([mid[bad], b[bad]])
            ua, ub = np.concatenate([ua[bad], u_mid]), np.concatenate([u_mid, ub[bad]])
        starts = np.concatenate([p[0] for p in pieces])
        order = np.argsort(starts)
        edges = np.append(starts[order], s_nodes[-1])
        u_edges = np.append(np.concatenate([p[1] for p in pieces])[order], u_nodes[-1])
        coef = np.concatenate([p[2] for p in pieces])[order]
        slow = np.concatenate([p[3] for p in pieces])[order]
        return edges, u_edges, coef, slow

    def param(self, s) -> np.ndarray:
        """The parameter u at arc lengths ``s`` (mm, clipped to [0, length]), the inverse of
        ``arc_length``: the point at u lies within ``INVERSE_TOL`` of the length (along the
        curve) of the one at arc length s.

        Evaluates a piecewise Chebyshev series of u(s) fitted to ``solve`` and checked
        against it at other points when the curve is first used, so sampling costs a
        polynomial evaluation per sample, not a root finding.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        edges, u_edges, coef, slow = self._inverse
        s = np.clip(s, 0.0, edges[-1])
        i = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, len(coef) - 1)
        a, b = edges[i], edges[i + 1]
        x = (2.0 * s - (a + b)) / (b - a)
        c = coef[i]
        # Clenshaw's recurrence, all samples at once
        b1 = np.zeros_like(x)
        b2 = np.zeros_like(x)
        for j in range(coef.shape[1] - 1, 0, -1):
            b1, b2 = 2.0 * x * b1 - b2 + c[:, j], b1
        ua, ub = u_edges[i], u_edges[i + 1]
        u = ua + ((ub - ua) * (0.5 * (x + 1.0)) + (x * b1 - b2 + c[:, 0]))
        u = np.clip(u, *self.domain)
        hard = slow[i]
        if hard.any():
            u[hard] = self.solve(s[hard])
        u[s <= 0.0] = self.knots[0]
        u[s >= edges[-1]] = self.knots[-1]
        return u


@dataclass(frozen=True, eq=False)
class Nurbs:
    """A NURBS move (G06.2 / G5.2 / G6.2 block sequence) along ``curve``.

    Same interface as ``segments.Line``: ``feed`` mm/s, ``line`` the first line of the
    block sequence, ``exact_stop`` (G61), ``blend_tol`` (G64 P). ``start`` and ``end`` are
    the first and last control points. ``max_curvature``, ``max_curvature_rate`` and
    ``torsion`` are estimates from dense sampling (the whole curve as one block);
    ``planner.nurbs.split`` cuts it into sub-blocks with exact bounds instead.
    """

    curve: NurbsCurve
    feed: float | None
    line: int
    exact_stop: bool = False
    blend_tol: float | None = None
    rapid: bool = False
    kind: str = field(default="nurbs", init=False)

    @property
    def start(self) -> np.ndarray:
        return self.curve.control_points[0]

    @property
    def end(self) -> np.ndarray:
        return self.curve.control_points[-1]

    @property
    def length(self) -> float:
        return self.curve.length

    def point(self, s) -> np.ndarray:
        """Positions (n, 3) at arc lengths ``s`` (n,); ``start`` at s <= 0, ``end`` at
        s >= length, exactly."""
        s = np.asarray(s, dtype=float)
        out = self.curve.points(self.curve.param(s.ravel())).reshape(s.shape + (3,))
        out[s <= 0.0] = self.start
        out[s >= self.length] = self.end
        return out

    def _geometry(self, s) -> tuple[Geometry, tuple]:
        s = np.asarray(s, dtype=float)
        u = self.curve.param(s.ravel())
        # at the very end take the last span's limit (matters only at a singular end)
        return geometry(self.curve.derivatives(u, 3, left=u >= self.curve.knots[-1])), s.shape

    def tangent(self, s) -> np.ndarray:
        """Unit tangents (n, 3) at arc lengths ``s``."""
        g, shape = self._geometry(s)
        return g.tangent.reshape(shape + (3,))

    def curvature(self, s) -> np.ndarray:
        """Curvature (n,) at arc lengths ``s``, 1/mm."""
        g, shape = self._geometry(s)
        return g.curvature.reshape(shape)

    @cached_property
    def _extremes(self) -> tuple[float, float, float]:
        u0, u1 = self.curve.domain
        u = np.concatenate([np.linspace(a, b, 257) for a, b in
                            zip(self.curve.breaks[:-1], self.curve.breaks[1:])])
        g = geometry(self.curve.derivatives(u, 3))
        finite = np.isfinite(g.curvature)
        k = float(np.max(g.curvature[finite], initial=0.0))
        kp = float(np.max(np.abs(g.curvature_rate[finite]), initial=0.0))
        kt = float(np.max(g.curvature_torsion[finite], initial=0.0))
        return k, kp, kt

    @property
    def max_curvature(self) -> float:
        return self._extremes[0]

    @property
    def max_curvature_rate(self) -> float:
        return self._extremes[1]

    @property
    def torsion(self) -> float:
        """A torsion t with max_curvature * t >= max |k tau| (what ``planner.caps`` needs)."""
        k, _, kt = self._extremes
        return kt / k if k > 0 else 0.0
