"""Corner blending: each G64 corner between lines and arcs becomes a curve within the tolerance.

What lives here: ``Blend`` (the transition curve, with the segment interface the planner
uses everywhere), ``blend_corners`` (a streaming pass that merges CAM noise, trims the
blocks at each corner and puts a blend between them). What does not: planning the feed
through the blends (the lookahead does that, as for any segment; the caps come from
``planner.caps.curve_caps``), or blending NURBS pieces (those keep the junction limits of
``junction``).

The curve. A corner where block a (ending at arc length s = La) meets block b is replaced
by a Bezier curve B(u) of degree 7 from a's point at La - d to b's point at d. At u = 0 it
matches a's position and first three derivatives, at u = 1 b's::

    B(0) = a(La - d),  B'(0) = l a',  B''(0) = l^2 a'',  B'''(0) = l^3 a'''   (l = 7 d / 4)

(and the same for b at u = 1), derivatives in the blocks' own arc length. With
B'(0) = 7 (P1 - P0), B''(0) = 42 (P2 - 2 P1 + P0), B'''(0) = 210 (P3 - 3 P2 + 3 P1 - P0)
this fixes the control points::

    P1 = P0 + l a' / 7,  P2 = 2 P1 - P0 + l^2 a'' / 42,  P3 = 3 P2 - 3 P1 + P0 + l^3 a''' / 210

and P6, P5, P4 from b with -l. So B(u) and a(La - d + l u) agree to third order at u = 0:
tangent, curvature vector and its derivative (curvature rate, and torsion) match, the path
is G3 at both ends of every blend, and the axes' jerk stays continuous at speed. On a line
a' is its direction and a'' = a''' = 0, which puts P0..P3 on the line at d, 3d/4, d/2, d/4
from the corner. On an arc or helix of radius r(theta) (linear in the angle, LinuxCNC's
spiral), angle rate w = sweep / L and rise rate h = rise / L, in the radial and angular unit
vectors e_r, e_t::

    a'   = r' e_r + r w e_t + h n
    a''  = 2 r' w e_t - r w^2 e_r
    a''' = -3 r' w^2 e_r - r w^3 e_t          (r' = (r_end - r_start) / L)

Between two lines the curve is symmetric, its farthest point from the corner is its middle,
at 25.5/128 d |tb - ta|, and its shape depends on the turn alone: its length, largest
curvature (times d) and curvature rate (times d^2) are tabulated once over the turn angle.
Next to an arc, d is the largest (to 1 %) at which every point of the curve is within the
tolerance of the programmed path it replaces (the two removed pieces), measured on 129
points of the curve (the nearest point of an arc piece exactly, by projection, refined by
Newton steps on a helix), and then checked on 1025 points.

Bounds on d: at most ``MAX_SHARE`` (half) of each adjacent block, so the two blends of a
block at most meet at its middle and never overlap (LinuxCNC takes at most a quarter; half
lets tessellated curves, whose segments are shorter than any useful blend, be blended at
all), and on an arc at most ``ARC_TURN`` (0.5 rad) of its angle, where a degree-7 curve
still follows the circle's derivatives closely. Arcs are trimmed to a new ``Arc`` with the
same centre, plane and radius law, so the remaining arc stays on the programmed circle.
Helices are blended like arcs (the curve matches their torsion too); a line that leaves the
arc's plane (a plunge into a helix) is blended in 3-D like any other corner. A full
reversal (a turn of more than 179.99 degrees) is not blended: the tool stops there.

Tangent junctions with a curvature jump (a line into a tangent arc). Passed on the path, the
jump puts a step of k v^2 into the axes' acceleration within one period, which the junction
limit keeps within S T of jerk (``junction``): about 5 mm/s into an arc of radius 25 mm. A
blend replaces the jump by a curvature ramp (within the tolerance: a ramp of length l shifts
the path by about k l^2 / 24), through which the feed may reach the arc's own cap, so such
junctions are blended too, where ``_worth_blending`` finds it faster.

CAM noise. Programs of tiny segments zig-zagging well inside the tolerance would make each
blend short (half a segment) and tightly curved, and the feed would follow the ever
different caps of those blends up and down. Before blending, consecutive lines whose
corners the half-length bound would cut short are merged (``_merged``) while every
intermediate programmed point stays within ``MERGE_SHARE`` (half) of the tolerance of the
chord, as LinuxCNC's naive-CAM detector does (its G64 Q); the merged line lies within that
distance d_m of the programmed path (every point of the chord has a point of the programmed
polyline over it, within d_m), and the blends at its ends get the tolerance less d_m, so
the total stays within the tolerance. A merged line reports the source line of its first
programmed segment.

The extruder axis E. A corner of blocks that move E is blended like any other; the blend
carries E as an eighth-degree-of-freedom of its own (``Blend.extrude``: control values
spaced like the curve's, from the blocks' E rates, ``_extrude_controls``), so E and its
rate match the blocks at both ends and the programmed E is reached where the blend
rejoins a block (``planner.rotary`` has the rest). Lines that move E are not merged.

Tolerance (as LinuxCNC reads G64): ``G64 P<tol>`` blends within ``tol`` mm; bare G64 and
G64 P0 use the machine's default blend tolerance (``--blend-tol``, 0.01 mm by default).
G61 and exact stop neither merge nor blend.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from math import comb
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np

from gcode.segments import Arc, Dwell, Line

from . import _ORDER, _kept, profile_duration, reach, transition
from .arcfit import _CORNER, KeptCaps, fit_arcs
from .caps import Caps, arc_length_derivatives, curve_caps, segment_caps
from .junction import (_TANGENT_CHORD, KINK_SNAP_SHARE, N3_CURVE, SHARES, TANGENT_TOL, ZERO,
                       _plain_lines, curvature_vector, end_tangent, junction_feed)
from .kernel import kernel, piece as kernel_piece, segment as kernel_segment
from .limits import Limits
from .rotary import extrude_bounds, extrude_end_rate, extruder_blend_caps

_W = np.array([1.0, 0.75, 0.5, 0.25])
# Distance of the curve's middle from the corner per unit d and unit |tb - ta| (two lines).
_MIDDLE = float(sum(comb(7, i) * _W[i] for i in range(4)) / 128.0)
# Never blend over more than this share of an adjacent block.
MAX_SHARE = 0.5
# Never blend over more than this angle (rad) of an arc.
ARC_TURN = 0.5
# |tb - ta| above this (a turn of more than 179.99 degrees) is a reversal: no blend.
_REVERSAL = 2.0 * math.sin(0.5 * math.radians(179.99))
DEFAULT_BLEND_TOL = 0.01
_COLLINEAR = 2.0 * math.sin(0.5 * TANGENT_TOL)
# Share of the tolerance that merging CAM noise may take (``_merged``), and the most
# programmed segments merged into one line.
MERGE_SHARE = 0.5
MAX_MERGE = 64

# A blend is short and usually run at one feed, so its tangential profile keeps little:
# what the caps trade for a higher feed through the corner.
BLEND_SHARE_ACCEL = 0.1
BLEND_SHARE_JERK = 0.25
# Of the snap limit: the tangential profile's share, and the most the snap at constant
# feed (|p4| v^4, the curvature's second derivative at speed) may take.
BLEND_SHARE_SNAP = (0.25, 0.5)

_TABLE = 128  # arc-length table intervals in u (quintic Hermite between them, ``hermite_inverse``)
_SEARCH_POINTS = 129  # points of the curve the d search measures
_CHECK_POINTS = 1025  # points of the curve the final deviation check measures


def _bernstein(n: int, u: np.ndarray) -> np.ndarray:
    """Bernstein basis of degree n at parameters ``u`` of any shape: (..., n + 1)."""
    u = u[..., None]
    i = np.arange(n + 1)
    coef = np.array([comb(n, k) for k in range(n + 1)], dtype=float)
    return coef * u**i * (1.0 - u) ** (n - i)


def _gauss_nodes(intervals: int):
    x, w = np.polynomial.legendre.leggauss(4)
    edges = np.linspace(0.0, 1.0, intervals + 1)
    half = 0.5 * (edges[1:] - edges[:-1])
    nodes = ((0.5 * (edges[1:] + edges[:-1]))[:, None] + half[:, None] * x[None, :]).ravel()
    return edges, nodes, (half[:, None] * w[None, :]).ravel()


# Every blend is evaluated at the same parameters, so their Bernstein bases are computed
# once here: Gauss-Legendre nodes for the length (32 intervals) and for the arc-length
# table (``_TABLE`` intervals), and a dense grid for the curvature.
_, _LEN_NODES, _LEN_WEIGHTS = _gauss_nodes(32)
_LEN_BASIS = _bernstein(6, _LEN_NODES)
_EDGES, _NODES, _NODE_WEIGHTS = _gauss_nodes(_TABLE)
_NODE_BASIS = _bernstein(6, _NODES)
_EDGE_BASIS = _bernstein(6, _EDGES)
_EDGE_BASIS_2 = _bernstein(5, _EDGES)
_DENSE = np.linspace(0.0, 1.0, 513)
# The derivatives' bases (degrees 6, 5, 4, 3) on the dense grid, and the finer grid's
# shares of its interval.
_DENSE_BASES = {(6, 5, 4, 3): [_bernstein(n, _DENSE) for n in (6, 5, 4, 3)]}
_FINE = np.linspace(0.0, 1.0, 33)
_SEARCH_BASIS = _bernstein(7, np.linspace(0.0, 1.0, _SEARCH_POINTS))
_CHECK_BASIS = _bernstein(7, np.linspace(0.0, 1.0, _CHECK_POINTS))
if kernel is not None:
    kernel.arc_table_bases(_NODE_BASIS, _NODE_WEIGHTS, _EDGE_BASIS, _EDGE_BASIS_2)
    kernel.blend_bases(_SEARCH_BASIS, _CHECK_BASIS)
    kernel.curve_length_bases(np.ascontiguousarray(_LEN_BASIS), _LEN_WEIGHTS)


def _derivative_controls(control: np.ndarray) -> list[np.ndarray]:
    out, q, n = [], control, 7
    for _ in range(4):
        q = n * (q[..., 1:, :] - q[..., :-1, :])
        n -= 1
        out.append(q)
    return out


def _shape_at(derivs, u: np.ndarray, bases=None) -> tuple[np.ndarray, ...]:
    """Curvature, normal third derivative, |d^3 p / ds^3| and |d^4 p / ds^4| (see
    ``_shape``) at parameters ``u`` (..., m) of the curves whose derivative control points
    are ``derivs`` (each (..., n, 3)); ``bases``: the Bernstein bases of the four degrees at
    ``u`` if known (``_DENSE_BASES``)."""
    if bases is None:
        bases = [_bernstein(c.shape[-2] - 1, u) for c in derivs] if u.ndim == 1 else None
    if u.ndim == 1 and derivs[0].ndim == 2:  # one curve: tensordot's own matrix product
        d1, d2, d3, d4 = (np.dot(b, c) for b, c in zip(bases, derivs))
    elif u.ndim == 1:  # one grid for all curves: one matrix product
        d1, d2, d3, d4 = (np.moveaxis(np.tensordot(b, c, axes=([1], [-2])), 0, -2)
                          for b, c in zip(bases, derivs))
    else:
        d1, d2, d3, d4 = (np.einsum("...mk,...kc->...mc", _bernstein(c.shape[-2] - 1, u), c)
                          for c in derivs)
    p1, p2, p3, p4 = arc_length_derivatives(d1, d2, d3, d4)
    kappa = np.linalg.norm(p2, axis=-1)
    third = p3 - (p3 * p1).sum(axis=-1)[..., None] * p1
    return (kappa, np.linalg.norm(third, axis=-1), np.linalg.norm(p3, axis=-1),
            np.linalg.norm(p4, axis=-1))


def _shape(derivs) -> tuple[np.ndarray, ...]:
    """Largest curvature, largest normal part of d^3 p / ds^3 (k' N + k tau B), largest
    |d^3 p / ds^3| and largest |d^4 p / ds^4| of Bezier curves with derivative control
    points ``derivs`` (each (..., n, 3)); the arc-length derivatives come from
    ``planner.caps.arc_length_derivatives``.

    Sampled on 513 points, then twice on 33 points between the neighbours of the largest
    sample (the rate of a nearly reversing corner peaks sharply); 1 % covers what falls
    between the samples of these smooth polynomial ratios. The four quantities' finer
    grids are evaluated together, side by side (each point's values do not depend on the
    points beside it).
    """
    degrees = tuple(c.shape[-2] - 1 for c in derivs)
    values = np.stack(_shape_at(derivs, _DENSE, _DENSE_BASES.get(degrees)), axis=-2)
    best = values.max(axis=-1)  # (..., 4): the four quantities side by side
    i = values.argmax(axis=-1)
    lo, hi = _DENSE[np.maximum(i - 1, 0)], _DENSE[np.minimum(i + 1, _DENSE.size - 1)]
    for _ in range(2):
        fine = lo[..., None] + (hi - lo)[..., None] * _FINE  # (..., 4, 33)
        together = _shape_at(derivs, fine.reshape(fine.shape[:-2] + (-1,)))
        # quantity q at its own grid: block q of the 4 x 33 points
        blocks = np.stack(together, axis=-2).reshape(fine.shape[:-1] + fine.shape[-2:])
        v = np.moveaxis(np.diagonal(blocks, axis1=-3, axis2=-2), -1, -2)
        best = np.maximum(best, v.max(axis=-1))
        centre = np.take_along_axis(fine, v.argmax(axis=-1)[..., None], -1)[..., 0]
        step = (hi - lo) / 32.0
        lo, hi = np.maximum(centre - step, 0.0), np.minimum(centre + step, 1.0)
    return tuple(1.01 * best[..., q] for q in range(4))


def _curve_shape(control: np.ndarray) -> tuple[float, ...]:
    """``_shape`` of the one degree-7 curve of ``control`` (8, 3), as floats; the compiled
    kernel's ``shape`` where it is there (``planner.kernel``)."""
    if kernel is not None:
        return kernel.shape(np.ascontiguousarray(control, dtype=float))
    return tuple(float(x) for x in _shape(_derivative_controls(control)))


def _curve_length(first: np.ndarray) -> float:
    """The arc length of a degree-7 curve whose first derivative has the Bezier control
    points ``first`` (7, 3): Gauss-Legendre quadrature on 32 intervals."""
    return float(np.linalg.norm(_LEN_BASIS @ first, axis=1) @ _LEN_WEIGHTS)


def _control_length(control: np.ndarray) -> float:
    """``_curve_length`` of the degree-7 curve ``control`` (8, 3) (its first derivative's
    control points as ``_derivative_controls`` makes them); the compiled kernel's
    ``curve_length`` where it is there (numpy's sums in their order: the same float)."""
    if kernel is not None:
        return kernel.curve_length(np.ascontiguousarray(control, dtype=float))
    return _curve_length(7.0 * (control[1:] - control[:-1]))


def _line_controls(corner, t_in, t_out, d: float) -> np.ndarray:
    a = _IN_SHARES * d
    b = _OUT_SHARES * d
    return corner + a * t_in + b * t_out


def _line_blend_parts(corner: np.ndarray, t_in: np.ndarray, t_out: np.ndarray,
                      d: float) -> tuple[np.ndarray, float]:
    """``_line_controls`` and ``_control_length`` of them: the compiled kernel's
    ``line_blend`` where it is there (the very floats; the points read-only)."""
    if kernel is not None:
        control, length = kernel.line_blend(corner, t_in, t_out, d)
        return np.frombuffer(control).reshape(8, 3), length
    control = _line_controls(corner, t_in, t_out, d)
    return control, _control_length(control)


# The control points of a line blend along each leg, in units of d (columns).
_IN_SHARES = np.array([-1.0, -0.75, -0.5, -0.25, 0.0, 0.0, 0.0, 0.0])[:, None]
_OUT_SHARES = np.array([0.0, 0.0, 0.0, 0.0, 0.25, 0.5, 0.75, 1.0])[:, None]


def _compute_line_shape_table(count: int = 1024) -> np.ndarray:
    """Length and the ``_shape`` bounds (largest curvature, curvature rate, |p3|, |p4|) of
    the two-line blend with d = 1, over turn angles from 0 to the reversal limit (planar,
    so the rate is |k'|): rows angle, length and the four bounds, ``count`` columns."""
    angles = np.linspace(0.0, 2.0 * math.asin(0.5 * _REVERSAL), count)
    t_in = np.array([1.0, 0.0, 0.0])
    t_out = np.stack([np.cos(angles), np.sin(angles), np.zeros(count)], axis=1)
    a = np.array([-1.0, -0.75, -0.5, -0.25, 0.0, 0.0, 0.0, 0.0])
    b = np.array([0.0, 0.0, 0.0, 0.0, 0.25, 0.5, 0.75, 1.0])
    control = a[None, :, None] * t_in + b[None, :, None] * t_out[:, None, :]
    derivs = _derivative_controls(control)
    lengths = np.linalg.norm(_LEN_BASIS @ derivs[0], axis=-1) @ _LEN_WEIGHTS
    bounds = _shape([x[1:] for x in derivs])  # the straight line (0) has none
    return np.stack((angles, lengths) + tuple(np.concatenate(([0.0], x)) for x in bounds))


# ``_compute_line_shape_table()`` as computed once and stored (half a second of numpy
# that every run would otherwise spend); tests recompute it and compare (to rounding).
LINE_SHAPE_FILE = Path(__file__).with_name("line_shape_table.npy")


@functools.cache
def _line_shape_table() -> tuple[list[float], ...]:
    """The rows of the line-shape table as lists of floats (``LINE_SHAPE_FILE``, or
    computed where it is missing); built on first use."""
    try:
        table = np.load(LINE_SHAPE_FILE, allow_pickle=False)
    except OSError:
        table = _compute_line_shape_table()
    return tuple(row.tolist() for row in table)


def line_shape(turn: float) -> tuple[float, ...]:
    """(length, largest curvature, curvature rate, |p3|, |p4|) of the two-line blend with
    d = 1 for a turn of ``turn`` radians (scale by d, 1/d, 1/d^2, 1/d^2, 1/d^3); the
    bounds are the larger of the two neighbouring table entries (all grow with the turn;
    the table keeps the 1 % margin of ``_shape``)."""
    angles, lengths, kappa, rate, m3, m4 = _line_shape_table()
    x = turn / angles[1]
    i = min(int(x), len(angles) - 2)
    j = i + 1
    f = x - i
    return (lengths[i] + f * (lengths[j] - lengths[i]), max(kappa[i], kappa[j]),
            max(rate[i], rate[j]), max(m3[i], m3[j]), max(m4[i], m4[j]))


def _scaled_shape(turn: float, d: float) -> tuple[float, tuple[float, ...]]:
    """Length and ``_shape`` bounds of the two-line blend taking ``d`` of each line."""
    length, kappa, rate, m3, m4 = line_shape(turn)
    return length * d, (kappa / d, rate / d**2, m3 / d**2, m4 / d**3)


def hermite_inverse(s: np.ndarray, k: np.ndarray, s0: np.ndarray, s1: np.ndarray,
                    d0: np.ndarray, d1: np.ndarray, table: int, e0: np.ndarray,
                    e1: np.ndarray) -> np.ndarray:
    """u at arc length ``s`` in interval ``k`` of a ``table``-interval arc-length table.

    ``s0, s1`` are the table's s at the interval's edges, ``d0, d1`` its ds/du and
    ``e0, e1`` its d2s/du2 there; s(u) is their quintic Hermite interpolant, inverted by
    four clipped Newton steps. It matches s, ds/du and d2s/du2 at every edge, so u(s) is
    C2 there: the path speed it gives, |dC/du| du/ds, is 1 to O(h^5) and its first two
    derivatives in s are continuous and O(h^4) and O(h^3), where a cubic Hermite's second
    derivative steps at every edge (O(h^2): a jerk of 3 v a d2(du/ds) that showed as
    7e-4 J on a 13 mm blend, 128 intervals, at 160 mm/s). Shared by ``Blend.parameter``
    and the sampler's batched blends, so both give the same floats.
    """
    h = 1.0 / table
    m0, m1 = d0 * h, d1 * h
    n0, n1 = e0 * (h * h), e1 * (h * h)
    width = s1 - s0
    # s(x) = s0 + m0 x + n0 / 2 x^2 + c3 x^3 + c4 x^4 + c5 x^5 for x in [0, 1]
    c2 = 0.5 * n0
    c3 = 10.0 * width - 6.0 * m0 - 4.0 * m1 - 1.5 * n0 + 0.5 * n1
    c4 = -15.0 * width + 8.0 * m0 + 7.0 * m1 + 1.5 * n0 - n1
    c5 = 6.0 * width - 3.0 * m0 - 3.0 * m1 - 0.5 * n0 + 0.5 * n1
    x = np.divide(s - s0, width, out=np.zeros_like(s), where=width > 0)
    for _ in range(4):
        f = s0 + x * (m0 + x * (c2 + x * (c3 + x * (c4 + x * c5)))) - s
        slope = m0 + x * (2.0 * c2 + x * (3.0 * c3 + x * (4.0 * c4 + 5.0 * x * c5)))
        x = np.clip(x - np.divide(f, slope, out=np.zeros_like(f), where=slope > 0), 0.0, 1.0)
    return (k + x) * h


class Blend:
    """The transition curve of one corner (see the module docstring).

    Parameters
    ----------
    control : (8, 3) Bezier control points, mm
    corner : (3,) the programmed corner (where the two blocks meet), mm
    ends : the neighbours' unit tangents and curvature vectors (1/mm) where the blend
        meets them, ``(t_in, t_out, k_in, k_out)``, each shape (3,)
    pieces : the programmed path the blend replaces, ``((segment, s0, s1), ...)``
    feed : programmed feed, mm/s (the lower of the two blocks'); ``None`` for G0 corners
    line : source line reported while the blend runs (the outgoing block's)
    shape : the ``_shape`` bounds (largest curvature, curvature rate, |p3|, |p4|) if
        known, else computed
    extrude : (8,) E's Bezier control values (mm) where the blocks move E, else None;
        ``rates``: the blocks' dE/ds where the blend meets them
    length : the arc length (``_curve_length`` of ``control``) if known, else computed
    """

    kind = "blend"
    exact_stop = False
    torsion = 0.0

    def __init__(self, control, corner, ends, pieces, feed, line: int, rapid: bool = False,
                 blend_tol: float | None = None, shape: tuple[float, float] | None = None,
                 extrude=None, rates: tuple[float, float] = (0.0, 0.0),
                 length: float | None = None):
        self.control = np.asarray(control, dtype=float)
        self.extrude = None if extrude is None else np.asarray(extrude, dtype=float)
        self._rates = rates
        self.corner = np.asarray(corner, dtype=float)
        self._t_in, self._t_out, self._k_in, self._k_out = ends
        self.pieces = pieces
        self.feed, self.line, self.rapid, self.blend_tol = feed, line, rapid, blend_tol
        self.start = self.control[0].copy()
        self.end = self.control[-1].copy()
        self.length = _control_length(self.control) if length is None else length
        if shape is None:
            shape = _shape(self._derivs)
        self.max_curvature, self.max_curvature_rate = float(shape[0]), float(shape[1])
        self.max_third, self.max_fourth = float(shape[2]), float(shape[3])
        self._caps = None
        self._table = self._rows = None

    @functools.cached_property
    def _derivs(self) -> list[np.ndarray]:
        """The Bezier control points of the first four derivatives in u (asked for by the
        numpy arc table and the geometry below, not by the compiled kernel's table)."""
        return _derivative_controls(self.control)

    # -- geometry in the parameter u ------------------------------------------------------
    def _eval(self, u: np.ndarray, order: int = 0) -> np.ndarray:
        ctrl = self.control if order == 0 else self._derivs[order - 1]
        return _bernstein(len(ctrl) - 1, u) @ ctrl

    def _arc_table(self):
        """s at the ``_TABLE`` + 1 edges in u, and ds/du and d2s/du2 there, built when
        first sampled; s scaled (by ~1e-12) so that its last entry is ``length`` (to an ulp).
        The compiled kernel's ``arc_table`` where it is there (the same sums, to rounding)."""
        if self._table is None and kernel is not None:
            out = np.empty((3, _TABLE + 1))
            kernel.arc_table(np.ascontiguousarray(self.control), self.length, out)
            self._table, self._rows = (out[0], out[1], out[2]), out
        if self._table is None:
            speed = np.linalg.norm(_NODE_BASIS @ self._derivs[0], axis=1)
            pieces = (speed * _NODE_WEIGHTS).reshape(_TABLE, -1).sum(axis=1)
            s_grid = np.concatenate(([0.0], np.cumsum(pieces)))
            s_grid *= self.length / s_grid[-1]
            d1, d2 = _EDGE_BASIS @ self._derivs[0], _EDGE_BASIS_2 @ self._derivs[1]
            slope = np.linalg.norm(d1, axis=1)
            # d2s/du2 = (C' . C'') / |C'|
            bend = np.divide((d1 * d2).sum(axis=1), slope, out=np.zeros_like(slope),
                             where=slope > 0)
            self._table = (s_grid, slope, bend)
        return self._table

    def _arc_rows(self) -> np.ndarray:
        """``_arc_table`` as one (3, ``_TABLE`` + 1) array."""
        if self._rows is None:
            self._rows = np.stack(self._arc_table())
        return self._rows

    def parameter(self, s: np.ndarray) -> np.ndarray:
        """u(s): the quintic Hermite interpolant of s(u) through the table (exact arc
        length, ds/du and d2s/du2 at each of its ``_TABLE`` + 1 edges), inverted by
        Newton's method."""
        s_grid, ds_du, d2s = self._arc_table()
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        k = np.clip(np.searchsorted(s_grid, s, side="right") - 1, 0, _TABLE - 1)
        return hermite_inverse(s, k, s_grid[k], s_grid[k + 1], ds_du[k], ds_du[k + 1], _TABLE,
                               d2s[k], d2s[k + 1])

    # -- the segment interface -------------------------------------------------------------
    def point(self, s: np.ndarray) -> np.ndarray:
        """Positions at arc lengths ``s``; the compiled kernel's ``blend_points`` where it
        is there, as the sampler's batched blends take them (the same floats)."""
        s = np.asarray(s, dtype=float)
        if kernel is not None:
            out = np.empty((s.size, 3))
            kernel.blend_points(np.ascontiguousarray(self.control)[None],
                                self._arc_rows()[None],
                                np.array([self.length]), np.zeros(s.size, dtype=np.int64),
                                np.ascontiguousarray(s.ravel()), out)
            return out.reshape(s.shape + (3,))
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
        u = self.parameter(s.ravel())
        d1, d2 = self._eval(u, 1), self._eval(u, 2)
        cross = np.linalg.norm(np.cross(d1, d2), axis=1)
        return (cross / np.linalg.norm(d1, axis=1) ** 3).reshape(s.shape)

    def end_tangent(self, at_end: bool) -> np.ndarray:
        """The outgoing block's tangent at the end, the incoming one's at the start."""
        return self._t_out if at_end else self._t_in

    def curvature_vector(self, at_end: bool) -> np.ndarray:
        """k N at either end: that of the block the curve joins there."""
        return self._k_out if at_end else self._k_in

    def caps(self, limits: Limits) -> Caps:
        """Caps for the lookahead (``planner.caps.curve_caps`` with the blend's shares;
        E's limits where it moves E, ``planner.rotary.extruder_blend_caps``)."""
        if self._caps is None or (self._caps[0] is not limits and self._caps[0] != limits):
            feed = limits.rapid if self.rapid else min(self.feed, limits.feed)
            caps = _blend_caps(feed, (self.max_curvature, self.max_curvature_rate,
                                      self.max_third, self.max_fourth), limits)
            if self.extrude is not None:
                caps = extruder_blend_caps(caps, extrude_bounds(self.control, self.extrude),
                                           limits)
            self._caps = (limits, caps)
        return self._caps[1]

    def extrude_point(self, s: np.ndarray) -> np.ndarray:
        """E (mm), shape (n,), at arc lengths ``s`` (n,) of the blend (with ``extrude``)."""
        s = np.asarray(s, dtype=float)
        out = _bernstein(7, self.parameter(s.ravel())) @ self.extrude
        out[s >= self.length] = self.extrude[-1]
        out[s <= 0.0] = self.extrude[0]
        return out

    def extrude_end_rate(self, at_end: bool) -> float:
        """dE/ds at either end: that of the block the blend joins there."""
        return self._rates[1] if at_end else self._rates[0]

    def deviation(self) -> float:
        """Largest distance of the curve (1025 points) from the path it replaces, mm."""
        return _deviation(_CHECK_BASIS @ self.control, self.pieces)


def line_blend(corner, t_in, t_out, d: float, feed, line: int, rapid: bool = False,
               blend_tol: float | None = None) -> Blend:
    """The blend of a corner at ``corner`` between lines with unit directions ``t_in`` and
    ``t_out``, taking ``d`` mm of each (shape from the per-turn table)."""
    corner = np.asarray(corner, dtype=float)
    t_in, t_out = np.asarray(t_in, dtype=float), np.asarray(t_out, dtype=float)
    turn = float(np.linalg.norm(t_out - t_in))
    _, shape = _scaled_shape(2.0 * math.asin(min(0.5 * turn, 1.0)), d)
    legs = (Line(corner - d * t_in, corner, feed, line),
            Line(corner, corner + d * t_out, feed, line))
    pieces = ((legs[0], 0.0, d), (legs[1], 0.0, d))
    control, length = _line_blend_parts(corner, t_in, t_out, d)
    return Blend(control, corner, (t_in, t_out, ZERO, ZERO), pieces, feed, line, rapid=rapid,
                 blend_tol=blend_tol, shape=shape, length=length)


# ------------------------------------------------------------------ programmed geometry

def _local(seg: Line | Arc, s: float):
    """(position, first, second, third derivative in arc length) of ``seg`` at ``s``, each
    a list of three floats (``Line.point``'s and ``_arc_local``'s operations)."""
    if isinstance(seg, Line):
        L = seg.length
        start, end = seg.start.tolist(), seg.end.tolist()
        if L == 0.0 or seg.pure_rotary:
            position = seg.point(np.array([s]))[0].tolist()
        else:
            u = s / L
            position = [x * (1.0 - u) + y * u for x, y in zip(start, end)]
        return position, [(y - x) / L for x, y in zip(start, end)], [0.0] * 3, [0.0] * 3
    return tuple(x.tolist() for x in _arc_local(seg, s))


def _arc_local(arc: Arc, s: float):
    """Position and its first three derivatives in s (module docstring) at one arc length
    of ``arc``, in floats: the operations of evaluating them on arrays (the frame e_r, e_t
    at theta0 + sweep s / L, the position as ``Arc.point`` has it), element by element,
    without numpy's per-call cost on 1-element arrays."""
    p, q, n = arc.axes
    L, sweep = arc.length, arc.sweep
    w, h = sweep / L, arc.rise / L
    r0, r1 = arc.start_radius, arc.end_radius
    dr = (r1 - r0) / L
    theta0 = math.atan2(arc.start[q] - arc.center[q], arc.start[p] - arc.center[p])
    theta = theta0 + sweep * s / L
    r = r0 + (r1 - r0) * s / L
    cos, sin = float(np.cos(theta)), float(np.sin(theta))
    e_r, e_t, unit = [0.0] * 3, [0.0] * 3, [0.0] * 3
    e_r[p], e_r[q] = cos, sin
    e_t[p], e_t[q] = -sin, cos
    unit[n] = 1.0
    rw, w3 = r * w, w**3
    d1 = np.array([dr * e_r[k] + rw * e_t[k] + h * unit[k] for k in range(3)])
    d2 = np.array([2.0 * dr * w * e_t[k] - rw * w * e_r[k] for k in range(3)])
    d3 = np.array([-3.0 * dr * w * w * e_r[k] - r * w3 * e_t[k] for k in range(3)])
    # the position, as ``Arc.point`` has it
    if s >= L:
        return arc.end.astype(float), d1, d2, d3
    u = s / L if L > 0 else 0.0
    angle = theta0 + sweep * u
    radius = r0 + (r1 - r0) * u
    position = np.empty(3)
    position[p] = arc.center[p] + radius * float(np.cos(angle))
    position[q] = arc.center[q] + radius * float(np.sin(angle))
    position[n] = arc.start[n] * (1.0 - u) + arc.end[n] * u
    return position, d1, d2, d3


def _end_controls(position, d1, d2, d3, lam: float) -> list[list[float]]:
    """Four control points matching position and three derivatives (scaled by ``lam``:
    positive at u = 0, negative at u = 1), from the end inwards; in floats, coordinate by
    coordinate (the operations of the vector formulas)::

        p1 = p0 + lam / 7 d1,  p2 = 2 p1 - p0 + lam^2 / 42 d2,
        p3 = 3 p2 - 3 p1 + p0 + lam^3 / 210 d3
    """
    c1, c2, c3 = lam / 7.0, lam * lam / 42.0, lam**3 / 210.0
    p1 = [x + c1 * y for x, y in zip(position, d1)]
    p2 = [2.0 * a - x + c2 * y for a, x, y in zip(p1, position, d2)]
    p3 = [3.0 * b - 3.0 * a + x + c3 * y for b, a, x, y in zip(p2, p1, position, d3)]
    return [position, p1, p2, p3]


def _distance_to_piece(points: np.ndarray, seg: Line | Arc, s0: float, s1: float) -> np.ndarray:
    """Distance of ``points`` (n, 3) to ``seg`` between arc lengths s0 < s1; an upper
    bound at most as large as the distance to some point of the piece (exact on lines
    and planar arcs). On a helix the smaller (``np.fmin``) of the distances to its point
    at the point's angle and to the one Newton's method refines from there: the kernel
    refines only where the first is not within the tolerance already, which decides the
    same."""
    if isinstance(seg, Line):
        a, b = seg.point(np.array([s0, s1]))
        d = b - a
        u = np.clip(((points - a) @ d) / (d @ d), 0.0, 1.0)
        return np.linalg.norm(points - (a + u[:, None] * d), axis=1)
    p, q, _ = seg.axes
    L = seg.length
    w = seg.sweep / L
    theta0 = math.atan2(seg.start[q] - seg.center[q], seg.start[p] - seg.center[p])
    mid = 0.5 * (s0 + s1)
    alpha = np.arctan2(points[:, q] - seg.center[q], points[:, p] - seg.center[p])
    delta = np.remainder(alpha - (theta0 + w * mid) + math.pi, 2.0 * math.pi) - math.pi
    s = np.clip(mid + delta / w, s0, s1)
    radii = seg.start_radius, seg.end_radius
    near = np.linalg.norm(points - _arc_point(seg, s, theta0, radii), axis=1)
    if seg.rise == 0.0:
        return near
    s = _helix_nearest(points, seg, s, s0, s1, theta0, radii)
    return np.fmin(near, np.linalg.norm(points - _arc_point(seg, s, theta0, radii), axis=1))


def _arc_point(arc: Arc, s: np.ndarray, theta0: float, radii: tuple[float, float]
               ) -> np.ndarray:
    """``arc.point(s)`` (the same operations) given its start angle and its start and
    end radii, which ``Arc.point`` finds again on every call."""
    p, q, n = arc.axes
    L = arc.length
    u = s / L if L > 0 else np.zeros_like(s)
    theta = theta0 + arc.sweep * u
    r = radii[0] + (radii[1] - radii[0]) * u
    out = np.empty(s.shape + (3,))
    out[..., p] = arc.center[p] + r * np.cos(theta)
    out[..., q] = arc.center[q] + r * np.sin(theta)
    out[..., n] = arc.start[n] * (1.0 - u) + arc.end[n] * u
    at_end = s >= L
    if at_end.any():
        out[at_end] = arc.end
    return out


def _helix_nearest(points: np.ndarray, seg: Arc, s: np.ndarray, s0: float, s1: float,
                   theta0: float, radii: tuple[float, float]) -> np.ndarray:
    """Three Newton steps from ``s`` towards the arc lengths of the points of the helix
    ``seg`` nearest to ``points``, clipped to [s0, s1], with the first and second
    derivatives of the module docstring (the helix's constants found once: start angle
    ``theta0``, start and end radii ``radii``)."""
    p, q, n = seg.axes
    L, sweep = seg.length, seg.sweep
    w, h = sweep / L, seg.rise / L
    r0 = radii[0]
    dr_total = radii[1] - r0
    dr = dr_total / L
    normal = np.zeros(3)
    normal[n] = 1.0
    rise = h * normal
    e_r = np.zeros(s.shape + (3,))
    e_t = np.zeros(s.shape + (3,))
    for _ in range(3):
        theta = theta0 + sweep * s / L
        r = (r0 + dr_total * s / L)[..., None]
        cos, sin = np.cos(theta), np.sin(theta)
        e_r[..., p], e_r[..., q] = cos, sin
        e_t[..., p], e_t[..., q] = -sin, cos
        c1 = dr * e_r + r * w * e_t + rise
        c2 = 2.0 * dr * w * e_t - r * w * w * e_r
        off = points - _arc_point(seg, s, theta0, radii)
        slope = -(off * c1).sum(axis=1)
        curve = (c1 * c1).sum(axis=1) - (off * c2).sum(axis=1)
        s = np.clip(s - np.divide(slope, curve, out=np.zeros_like(s), where=curve > 0),
                    s0, s1)
    return s


def _deviation(points: np.ndarray, pieces) -> float:
    near = np.min([_distance_to_piece(points, *piece) for piece in pieces], axis=0)
    return float(np.max(near))


def _within(points: np.ndarray, pieces, tol: float) -> bool:
    """``_deviation(points, pieces) <= tol``, measuring each point against no more pieces
    than it takes: the lines first (exact and cheap), then an arc only at the points that
    no piece before it brought within ``tol``. Each point's distance to a piece is
    computed on its own (the same floats on any subset of the points), so this is the
    very comparison; a NaN fails it, as it fails ``_deviation``'s. The compiled kernel's
    ``within`` where it is there (``planner.kernel``)."""
    if kernel is not None:
        return kernel.within(np.ascontiguousarray(points, dtype=float),
                             [kernel_piece(*p) for p in pieces], tol)
    left = points
    for piece in sorted(pieces, key=lambda piece: not isinstance(piece[0], Line)):
        near = _distance_to_piece(left, *piece)
        if np.isnan(near).any():
            return False
        left = left[near > tol]
        if not len(left):
            return True
    return False


# --------------------------------------------------------------------------- corners

def blend_distance(t_in: np.ndarray, t_out: np.ndarray, tol: float, len_in: float,
                   len_out: float) -> float:
    """d for a corner between two lines (see the module docstring); 0 where no blend is
    made."""
    diff = t_out - t_in
    turn = math.sqrt(float(diff @ diff))
    if turn <= 0.0 or turn >= _REVERSAL:
        return 0.0
    return min(tol / (_MIDDLE * turn), MAX_SHARE * len_in, MAX_SHARE * len_out)


def _arc_controls(a: Line | Arc, b: Line | Arc, d: float) -> np.ndarray:
    """The control points (8, 3) of the blend taking ``d`` of ``a``'s end and ``b``'s start
    (module docstring); the compiled kernel's ``blend_control`` where it is there (the
    same floats)."""
    if kernel is not None:
        pair = _kernel_pair(a, b)
        if pair is not None:
            return np.frombuffer(kernel.blend_control(*pair, d)).reshape(8, 3)
    return _plain_arc_controls(a, b, d)


def _plain_arc_controls(a: Line | Arc, b: Line | Arc, d: float) -> np.ndarray:
    """``_arc_controls`` in Python floats (``_local``, ``_end_controls``)."""
    lam = 1.75 * d
    head = _end_controls(*_local(a, a.length - d), lam)
    tail = _end_controls(*_local(b, d), -lam)
    return np.array(head + tail[::-1])


def _arc_distance(a: Line | Arc, b: Line | Arc, tol: float) -> float:
    """Largest d (to 1 %, within the bounds of the module docstring) at which the curve
    stays within ``tol`` of the two pieces it replaces; 0 if none is found."""
    d_max = MAX_SHARE * min(a.length, b.length)
    for seg in (a, b):
        if isinstance(seg, Arc):
            d_max = min(d_max, ARC_TURN * seg.length / abs(seg.sweep))

    if kernel is not None:  # the search in the kernel: the same fits, the same floats
        pair = _kernel_pair(a, b)
        if pair is not None:
            return kernel.blend_distance(*pair, tol, d_max)

    def fits(d: float) -> bool:
        pieces = ((a, a.length - d, a.length), (b, 0.0, d))
        return _within(_SEARCH_BASIS @ _arc_controls(a, b, d), pieces, tol)

    if fits(d_max):
        return d_max
    # The deviation grows like d at a kink and like d^2 at a tangent curvature jump:
    # bisect log d between a fitting lo and a failing hi.
    hi, lo = d_max, 0.0
    d = d_max
    for _ in range(60):
        d *= 0.25
        if fits(d):
            lo = d
            break
        hi = d
    if lo == 0.0:
        return 0.0
    while hi > 1.01 * lo:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return lo


def _trimmed(seg: Line | Arc, start_cut: float, end_cut: float) -> Line | Arc | None:
    """``seg`` shortened by the given arc lengths at each end (None if nothing is left);
    an arc keeps its centre, plane and radius law.

    The pieces of a corner are asked for again (to run the corner both ways, to emit
    them, at the next corner): the last few are kept, so a repeat is the same object
    (with its length already measured)."""
    if start_cut <= 0.0 and end_cut <= 0.0:
        return seg
    key = (id(seg), start_cut, end_cut)
    kept = _TRIMMED.get(key)
    if kept is not None and kept[0] is seg:
        return kept[1]
    piece = _trim(seg, start_cut, end_cut)
    if len(_TRIMMED) >= 16:
        _TRIMMED.clear()
    _TRIMMED[key] = (seg, piece)
    return piece


# ``_trimmed``'s last pieces by (id(segment), cuts); each entry holds its segment, so a
# reused id is seen.
_TRIMMED: dict[tuple, tuple] = {}


def _trim(seg: Line | Arc, start_cut: float, end_cut: float) -> Line | Arc | None:
    L = seg.length
    if L - start_cut - end_cut <= 1e-12 * max(L, 1.0):
        return None
    extrude = _trimmed_extrude(seg, start_cut, end_cut)
    if isinstance(seg, Line) and seg.rotary is None:
        # Line.point's operations, per coordinate: a * (1 - u) + b * u
        start, end = seg.start, seg.end
        (ax, ay, az), (bx, by, bz) = start.tolist(), end.tolist()
        if start_cut > 0.0:
            u = start_cut / L
            v = 1.0 - u
            start = np.array((ax * v + bx * u, ay * v + by * u, az * v + bz * u))
        if end_cut > 0.0:
            u = (L - end_cut) / L
            v = 1.0 - u
            end = np.array((ax * v + bx * u, ay * v + by * u, az * v + bz * u))
        return Line(start, end, seg.feed, seg.line, seg.rapid, seg.exact_stop, seg.blend_tol,
                    None, extrude)
    if seg.__class__.point is Arc.point and seg.__class__.point_at is Arc.point_at:
        # the points wanted alone, in scalars
        start = seg.start if start_cut <= 0.0 else _arc_point_at(seg, start_cut)
        end = seg.end if end_cut <= 0.0 else _arc_point_at(seg, L - end_cut)
    else:
        start, end = seg.point(np.array([start_cut, L - end_cut]))
        if start_cut <= 0.0:
            start = seg.start
        if end_cut <= 0.0:
            end = seg.end
    if isinstance(seg, Line):
        return Line(start, end, seg.feed, seg.line, rapid=seg.rapid,
                    exact_stop=seg.exact_stop, blend_tol=seg.blend_tol)
    center = seg.center.copy()
    center[seg.axes[2]] = start[seg.axes[2]]
    sweep = seg.sweep * (L - start_cut - end_cut) / L
    return ArcPiece(start, end, center, seg.plane, sweep, seg.feed, seg.line,
                    exact_stop=seg.exact_stop, blend_tol=seg.blend_tol, extrude=extrude)


def _arc_point_at(arc: Arc, s: float) -> np.ndarray:
    """``arc.point_at(s)``: the compiled kernel's ``arc_point_at`` where it is there (the
    very floats)."""
    if kernel is not None:
        found = kernel.arc_point_at(arc, s)
        if found is not None:
            return np.array(found)
    return arc.point_at(s)


@dataclass(frozen=True)
class ArcPiece(KeptCaps, Arc):
    """What a corner's blends leave of an arc: an ``Arc`` that keeps its caps
    (``planner.arcfit.KeptCaps``)."""


def _trimmed_extrude(seg: Line | Arc, start_cut: float, end_cut: float):
    """``seg.extrude`` of ``seg`` shortened as in ``_trim`` (E linear in arc length)."""
    if seg.extrude is None:
        return None
    L = seg.length
    e0, e1 = float(seg.extrude[0]), float(seg.extrude[1])
    u0, u1 = start_cut / L, (L - end_cut) / L
    out = np.array((e0 if start_cut <= 0.0 else e0 * (1.0 - u0) + e1 * u0,
                    e1 if end_cut <= 0.0 else e0 * (1.0 - u1) + e1 * u1))
    out.flags.writeable = False
    return out


def _extrude_controls(held, seg, d: float):
    """E's Bezier control values of the blend taking ``d`` of ``held`` and ``seg`` and
    the blocks' dE/ds there (module docstring), or (None, None) where neither moves E.

    On a line or an arc E is linear in arc length (dE/ds = r, no higher derivatives), so
    the control-point rule of the curve (module docstring, l = 7 d / 4) spaces the
    values r d / 4 apart: E(u) matches the blocks' E to third order at both ends."""
    if held.extrude is None and seg.extrude is None:
        return None, None
    r_in, r_out = extrude_end_rate(held, True), extrude_end_rate(seg, False)
    corner = float(held.extrude[1]) if held.extrude is not None else float(seg.extrude[0])
    a = np.array([-1.0, -0.75, -0.5, -0.25, 0.0, 0.0, 0.0, 0.0]) * d
    b = np.array([0.0, 0.0, 0.0, 0.0, 0.25, 0.5, 0.75, 1.0]) * d
    return corner + r_in * a + r_out * b, (r_in, r_out)


def _blend_caps(feed: float, shape, limits: Limits) -> Caps:
    """``curve_caps`` of a blend with the ``_shape`` bounds ``shape`` and the blend shares."""
    kappa, rate, m3, m4 = shape
    return curve_caps(feed, kappa, rate, limits, BLEND_SHARE_ACCEL, BLEND_SHARE_JERK, m3, m4,
                      BLEND_SHARE_SNAP)


def _segment_caps(seg, limits: Limits) -> Caps:
    """``segment_caps``, kept by the arcs that keep theirs (``KeptCaps``)."""
    return seg.caps(limits) if isinstance(seg, KeptCaps) else segment_caps(seg, limits)


def _feed(seg, limits: Limits) -> float:
    return limits.rapid if _rapid(seg) else min(seg.feed, limits.feed)


def _rapid(seg) -> bool:
    return getattr(seg, "rapid", False)


def _worth_blending(family: str, caps_feed: float, length: float, feed: float, kink: float,
                    len_in: float, len_out: float, limits: Limits) -> bool:
    """Whether passing the corner through a blend (cap ``caps_feed``, ``length`` mm) loses
    no more time than passing it unblended at the junction feed ``kink`` (0: a stop).

    Against passing the corner at F (the lower of the two feeds, or what half of the
    shorter block lets the tool reach from rest), slowing to v and back loses
    T(F - v) (F - v) / F on the two changes F -> v -> F (the duration of the fastest
    change, half of it on each side); the blend loses that for v = its cap, plus
    l (1/v - 1/F) on its length l.
    """
    A, J, S = limits.accel, limits.jerk, limits.snap
    change = transition.feed_change(_ORDER[family], A, J, S)
    F = min(feed, reach(family, 0.5 * min(len_in, len_out), 0.0, feed, A, J, S))
    vb = min(caps_feed, F)
    if vb <= 0.0:
        return False
    vj = min(kink, F)
    loss_blend = change.time(F - vb) * (F - vb) / F + length * (1.0 / vb - 1.0 / F)
    # A tie goes to the blend: a kink passed at speed steps the axes' jerk.
    return loss_blend <= change.time(F - vj) * (F - vj) / F


def _short(family: str, feed: float, len_in: float, len_out: float, limits: Limits) -> bool:
    """Whether either block next to a corner is too short to reach ``feed`` from rest
    within half its length: there ``_worth_blending``'s estimate may be off."""
    A, J, S = limits.accel, limits.jerk, limits.snap
    half = 0.5 * min(len_in, len_out)
    return reach(family, half, 0.0, feed, A, J, S) < feed


def _local_time(segments: list, limits: Limits, period: float, family: str) -> float:
    """Time to run ``segments`` from rest to rest (lookahead and profiles, no blending):
    the sum of ``plan_profile(...).duration`` over the runs, the very float, from their
    phase durations alone (``_duration``); for the smooth family the runs' passes and
    durations in the compiled kernel where it is there (``lookahead.rest_to_rest_time``)."""
    if family == "smooth":
        found = _lookahead.rest_to_rest_time(segments, limits, period)
        if found is not None:
            return found
    total = 0.0
    for unit, v0, v1 in _lookahead.rest_to_rest(segments, limits, family, period):
        total += _duration(family, unit.length, v0, v1, unit.caps)
    return total


def _corner_times(prefix: tuple, held: Line | Arc, held_cut: float, seg: Line | Arc,
                  blend: Blend, d: float, stop: bool, limits: Limits, period: float,
                  family: str) -> tuple[float, float]:
    """``_corner``'s two times (``_local_time``): running the prefix, what ``blend`` (taking
    ``d`` of each) leaves of ``held`` (its start already cut by ``held_cut``), the blend and
    what it leaves of ``seg``, against running the prefix, ``held``'s rest and ``seg``;
    with ``stop``, the latter is the faster of that and stopping between the two."""
    rest = _trimmed(held, held_cut, 0.0) or held
    blended = [x for x in (_trimmed(held, held_cut, d), blend, _trimmed(seg, d, 0.0))
               if x is not None]
    with_blend = _local_time([*prefix, *blended], limits, period, family)
    without = _local_time([*prefix, rest, seg], limits, period, family)
    if stop:
        without = min(without, _local_time([*prefix, rest], limits, period, family)
                      + _local_time([seg], limits, period, family))
    return with_blend, without


def _line_corner_times(prefix: tuple, held: Line, held_cut: float, seg: Line, blend: Blend,
                       d: float, stop: bool, limits: Limits, period: float,
                       family: str) -> tuple[float, float] | None:
    """``_corner_times`` at a corner between two lines from the compiled kernel
    (``lookahead.line_corner_times``), the very floats, its trial runs cutting the lines
    themselves; None where the Python code is to run them."""
    if family != "smooth":
        return None
    found = _lookahead.line_corner_times(prefix, held, held_cut, seg, blend, d, stop, limits,
                                         period)
    if found is None:
        return None
    # What the blend leaves of the two lines is met again (the lookahead's runs, the next
    # corner's trial runs): made here, with the kernel's pieces of them kept.
    for cut, piece in ((_trimmed(held, held_cut, d), found[2]), (_trimmed(seg, d, 0.0),
                                                                 found[3])):
        if cut is not None and piece is not None:
            cut._length = piece[0]
            _lookahead.keep_piece(cut, limits, piece)
    return found[0], found[1]


# ``profile_duration`` (``plan_profile(...).duration`` without the profile) by its
# arguments: the two ways round a corner share the runs before it, and the next corner's
# prefix ran in this one's (about one call in six repeats).
_duration = _kept(profile_duration, 4096)
_DURATIONS = _duration.memo


@dataclass(frozen=True)
class _Candidate:
    """What ``_corner`` decides from the two blocks alone (``_candidate``): the blend of
    the corner between them, before their neighbours and cuts are weighed."""

    kink: float  # the junction feed unblended
    d: float  # the length the blend takes from each block
    lines: bool  # between two lines
    length: float  # the blend's arc length
    shape: tuple  # ``_shape``'s bounds
    cap: Caps  # the blend's caps (E's included)
    lo_feed: float  # the lower of the blocks' feeds (their caps next to an arc)
    control: np.ndarray | None  # the Bezier control points next to an arc
    e_control: np.ndarray | None
    rates: tuple | None

    def __reduce__(self):
        # flat: the floats, the arrays as bytes (read-only again, as the kernel's control
        # points are); numpy's own pickle of the arrays and the dataclasses' own made
        # most of a candidate's pickle and unpickle
        cap = self.cap
        return (_unpickled_candidate, (
            self.kink, self.d, self.lines, self.length, self.shape, cap.feed, cap.accel,
            cap.jerk, cap.snap, self.lo_feed, _array_bytes(self.control),
            _array_bytes(self.e_control), self.rates))


def _array_bytes(a: np.ndarray | None) -> tuple | None:
    return None if a is None else (a.shape, np.ascontiguousarray(a, dtype=float).tobytes())


def _bytes_array(a: tuple | None) -> np.ndarray | None:
    return None if a is None else np.frombuffer(a[1]).reshape(a[0])


def _unpickled_candidate(kink, d, lines, length, shape, feed, accel, jerk, snap, lo_feed,
                         control, e_control, rates) -> _Candidate:
    """A pickled ``_Candidate`` again, made as pickle makes a dataclass (its fields set,
    no ``__init__``: a frozen dataclass's sets them one by one, slowly)."""
    cap = object.__new__(Caps)
    cap.__dict__.update(feed=feed, accel=accel, jerk=jerk, snap=snap)
    out = object.__new__(_Candidate)
    out.__dict__.update(kink=kink, d=d, lines=lines, length=length, shape=shape, cap=cap,
                        lo_feed=lo_feed, control=_bytes_array(control),
                        e_control=_bytes_array(e_control), rates=rates)
    return out


def _candidate(held: Line | Arc, seg: Line | Arc, tol: float, limits: Limits,
               period: float, family: str) -> _Candidate | None:
    """The blend of the corner from ``held`` to ``seg`` (both uncut) within ``tol``, or
    None where the corner is left alone whatever its neighbours: it limits neither feed,
    it is a reversal, no blend fits, or the blend loses against passing it unblended
    (``_worth_blending``); next to an arc, also where the blend leaves the tolerance.
    Depends on the two blocks alone, so it is asked for ahead (``corner_candidates``)."""
    feed_in, feed_out = _feed(held, limits), _feed(seg, limits)
    lines = isinstance(held, Line) and isinstance(seg, Line)
    found = _line_geometry(held, seg, tol, limits, period, family) if lines else None
    if found is not None:  # the compiled kernel's: the very floats of the lines below
        kink, turn, d, length, *bounds = found
        if kink >= min(feed_in, feed_out) or turn >= _REVERSAL or d <= 0.0:
            return None
        shape = tuple(bounds)
    else:
        kink = junction_feed(held, seg, limits, period, family)
        if kink >= min(feed_in, feed_out):
            return None
        t_in, t_out = end_tangent(held, True), end_tangent(seg, False)
        turn = math.sqrt(float((t_out - t_in) @ (t_out - t_in)))
        if turn >= _REVERSAL:
            return None
    rapid = _rapid(held)
    feed = None if rapid else min(held.feed, seg.feed)
    control = None
    if lines:
        if found is None:
            d = blend_distance(t_in, t_out, tol, held.length, seg.length)
            if d <= 0.0:
                return None
            length, shape = _scaled_shape(2.0 * math.asin(min(0.5 * turn, 1.0)), d)
        lo_feed = min(feed_in, feed_out)
    else:
        d = _arc_distance(held, seg, tol)
        if d <= 0.0:
            return None
        control = _arc_controls(held, seg, d)
        shape = _curve_shape(control)
        length = _control_length(control)  # Blend's very float
        lo_feed = min(_segment_caps(held, limits).feed, _segment_caps(seg, limits).feed)
    cap = _blend_caps(limits.rapid if rapid else min(feed, limits.feed), shape, limits)
    if not _worth_blending(family, cap.feed, length, lo_feed, kink, held.length,
                           seg.length, limits):
        return None
    e_control, rates = _extrude_controls(held, seg, d)
    if e_control is not None:  # E's limits only lower the caps: asked where it may matter
        # (lines that move E are not the kernel's: t_in and t_out are there)
        xyz = control if not lines else _line_controls(held.end, t_in, t_out, d)
        e_cap = extruder_blend_caps(cap, extrude_bounds(xyz, e_control), limits)
        if e_cap.feed < cap.feed and not _worth_blending(
                family, e_cap.feed, length, lo_feed, kink, held.length, seg.length, limits):
            return None
        cap = e_cap
    if not lines and not _checked(held, seg, control, d, tol):
        return None
    return _Candidate(kink, d, lines, length, shape, cap, lo_feed, control, e_control, rates)


def _line_geometry(held: Line, seg: Line, tol: float, limits: Limits, period: float,
                   family: str) -> tuple | None:
    """``kernel.line_candidate`` at a corner between two lines that move X, Y, Z alone in
    the smooth family without axis limits: (kink, turn, d, length, and the four bounds of
    ``_scaled_shape``), the floats of ``junction_feed``, ``blend_distance`` and
    ``_scaled_shape``; None where the Python code is to find them."""
    if kernel is None or family != "smooth" or not _plain_lines(held, seg, limits):
        return None
    kernel_line_table()
    share_a, share_j = SHARES[family]
    return kernel.line_candidate(held, seg, tol, limits.accel, limits.jerk, limits.snap,
                                 period, share_a, share_j, KINK_SNAP_SHARE)


def kernel_line_table() -> None:
    """Hand the compiled kernel the line-shape table (``_line_shape_table``) and the
    constants of a corner between two lines, once: ``corner_caps`` (``arcfit``'s estimate)
    and ``line_candidate`` read them."""
    if not _LINE_TABLE:
        angles, lengths, kappa, rate, m3, m4 = (np.array(row) for row in _line_shape_table())
        kernel.line_shape_table(float(angles[1]), lengths, kappa, rate, m3, m4,
                                _TANGENT_CHORD, N3_CURVE, _MIDDLE, _REVERSAL, MAX_SHARE,
                                _CORNER)
        _LINE_TABLE.append(True)


_LINE_TABLE: list = []  # whether the kernel has the line-shape table (set when first asked)


def _checked(held: Line | Arc, seg: Line | Arc, control: np.ndarray, d: float,
             tol: float) -> bool:
    """The final check of the blend ``control`` taking ``d`` of ``held`` and ``seg`` next to
    an arc: within ``tol`` of them on ``_CHECK_POINTS`` points; the compiled kernel's
    ``blend_check`` where it is there (it makes the same control points)."""
    if kernel is not None:
        pair = _kernel_pair(held, seg)
        if pair is not None:
            return kernel.blend_check(*pair, tol, d)
    pieces = ((held, held.length - d, held.length), (seg, 0.0, d))
    return _within(_CHECK_BASIS @ np.asarray(control, dtype=float), pieces, tol)


def _kernel_pair(a: Line | Arc, b: Line | Arc) -> tuple | None:
    """``planner.kernel.segment`` of both, or None where either is left to numpy."""
    first = kernel_segment(a)
    if first is None:
        return None
    second = kernel_segment(b)
    return None if second is None else (first, second)


# ``corner_candidates``' markers: no candidate is asked for (not a corner, or no tolerance
# left), or it is to be asked for by ``blend_corners`` itself. Singletons that stay
# themselves through a pickle (the triples cross processes).
UNASKED = False
LATER = True


def corner_candidates(pairs: Iterable[tuple[object, float]], limits: Limits, period: float,
                      default_tol: float = DEFAULT_BLEND_TOL, family: str = "smooth",
                      now: Callable[[], bool] | None = None) -> Iterator[tuple]:
    """``(segment, deviation, candidate)`` for ``merge_noise``'s pairs: the candidate is
    ``_candidate`` of the corner from the segment before (None: left alone), or
    ``UNASKED`` where ``blend_corners`` asks for none. Depends on the segments alone.
    ``now``: asked at each corner whether to find its candidate here (else ``LATER``:
    ``blend_corners`` finds it), so that two processes can share the work."""
    held = None
    held_dev = 0.0
    for seg, dev in pairs:
        candidate = UNASKED
        if held is not None and _is_corner(held, seg):
            tol = _corner_tol(held, held_dev, dev, default_tol)
            if tol > 0.0:
                candidate = _candidate(held, seg, tol, limits, period, family) \
                    if now is None or now() else LATER
        yield seg, dev, candidate
        held, held_dev = seg, dev


def _corner_tol(held, held_dev: float, dev: float, default_tol: float) -> float:
    """What is left of the corner's tolerance once the merged lines' deviations are taken."""
    return (held.blend_tol or default_tol) - max(held_dev, dev)


def _is_corner(held, seg) -> bool:
    """Whether ``blend_corners`` weighs a blend where ``held`` meets ``seg``."""
    return (isinstance(held, (Line, Arc)) and isinstance(seg, (Line, Arc))
            and not held.exact_stop
            and _rapid(held) == _rapid(seg)
            and held.rotary is None and seg.rotary is None  # rotary: exact corner
            and not held.pure_rotary and not seg.pure_rotary)  # moves of E alone


def _corner(held: Line | Arc, held_cut: float, seg: Line | Arc, candidate: _Candidate | None,
            limits: Limits, period: float, family: str, prefix: tuple = (),
            undone: tuple | None = None) -> tuple[Blend, float] | bool | None:
    """The blend between ``held`` (its start already cut by ``held_cut``) and ``seg``, and
    the length d it takes from each, or None where the corner is better left alone;
    ``candidate`` is ``_candidate(held, seg, ...)``.

    ``prefix``: the blend at the start of ``held`` and the block before it (still to be
    emitted), if any; ``undone``: what replaces ``prefix`` if that blend is undone (the
    block before, its end uncut). Next to a short block or an arc the choice is made by
    running the prefix, ``held`` and ``seg`` from rest to rest (``_local_time``): with
    this blend, without it, and (given ``undone``, next to arcs) without either blend,
    since the two blends of a short arc can lose together what each alone gains. False:
    leave this corner and undo the previous blend."""
    if candidate is None:
        return None
    kink, d, lines, shape, cap = candidate.kink, candidate.d, candidate.lines, \
        candidate.shape, candidate.cap
    lo_feed, e_control, rates = candidate.lo_feed, candidate.e_control, candidate.rates
    rapid = _rapid(held)
    feed = None if rapid else min(held.feed, seg.feed)
    pieces = ((held, held.length - d, held.length), (seg, 0.0, d))
    if lines:
        t_in, t_out = end_tangent(held, True), end_tangent(seg, False)
        ends = (t_in, t_out, ZERO, ZERO)
        control, length = _line_blend_parts(held.end, t_in, t_out, d)
        blend = Blend(control, held.end, ends, pieces, feed, seg.line, rapid=rapid,
                      blend_tol=held.blend_tol, shape=shape, extrude=e_control,
                      rates=rates or (0.0, 0.0), length=length)
    else:
        before = _trimmed(held, held_cut, d)
        if before is not None:
            t0, k0 = end_tangent(before, True), curvature_vector(before, True)
        else:  # the two blends of ``held`` meet: start where the previous one ended
            rest = _trimmed(held, held_cut, 0.0) or held
            t0, k0 = end_tangent(rest, False), curvature_vector(rest, False)
        after = _trimmed(seg, d, 0.0)
        ends = (t0, end_tangent(after, False), k0, curvature_vector(after, False))
        blend = Blend(candidate.control, held.end, ends, pieces, feed, seg.line,
                      blend_tol=held.blend_tol, shape=shape, extrude=e_control,
                      rates=rates or (0.0, 0.0), length=candidate.length)
    blend._caps = (limits, cap)
    # Next to an arc the estimate is not enough: the arc's cap may lie far below the
    # line's feed (the tool then slows on the line, which the estimate, made at the
    # lower feed, does not see), so such corners are always run.
    if not lines or _short(family, lo_feed, held.length - held_cut, seg.length, limits):
        # unblended, it may stop instead
        stop = _stop_tested(kink, _feed(held, limits), _feed(seg, limits))
        with_blend, without = (lines and _line_corner_times(
            prefix, held, held_cut, seg, blend, d, stop, limits, period, family)) or \
            _corner_times(prefix, held, held_cut, seg, blend, d, stop, limits, period, family)
        # Undoing the previous blend too: tried next to arcs (between lines alone the
        # two blends of a short block were never found to lose together).
        if undone is not None and (not lines or isinstance(undone[0], Arc)) and \
                _local_time([*undone, held, seg], limits, period, family) < \
                min(with_blend, without):
            return False
        if with_blend > without:
            return None
    return blend, d


# A corner left unblended but passed below this share of the lower of its two feeds is
# weighed against stopping there (``_stop_is_faster``).
STOP_TEST_SHARE = 0.05


def _stop_is_faster(before: Line | Arc, after: Line | Arc, limits: Limits, period: float,
                    family: str) -> bool:
    """Whether stopping where ``before`` meets ``after`` runs the two faster, from rest to
    rest, than passing the junction at its feed (``_local_time`` both ways).

    A junction passed at speed keeps the snap reserve on both blocks (``caps.reserved``)
    and joins them into one run; a corner passed at a few mm/s or less can lose more
    by that than its feed gains (on random line chains up to 0.4 %), so such corners are
    run both ways and stopped where that is faster. Asked only where the junction feed
    lies below ``STOP_TEST_SHARE`` of the lower feed (and above the lookahead's
    ``PRACTICAL_STOP``, below which the lookahead stops anyway)."""
    kink = junction_feed(before, after, limits, period, family)
    if not _stop_tested(kink, _feed(before, limits), _feed(after, limits)):
        return False
    passing = _local_time([before, after], limits, period, family)
    stopping = _local_time([before], limits, period, family) + \
        _local_time([after], limits, period, family)
    return stopping < passing


def _stop_tested(kink: float, feed_in: float, feed_out: float) -> bool:
    """Whether a junction passed at ``kink`` between blocks of these feeds is weighed
    against stopping there."""
    return _lookahead.PRACTICAL_STOP <= kink < STOP_TEST_SHARE * min(feed_in, feed_out)


def _stopped(seg: Line | Arc) -> Line | Arc:
    """``seg`` with an exact stop at its end."""
    if isinstance(seg, Line):
        return Line(seg.start, seg.end, seg.feed, seg.line, rapid=seg.rapid, exact_stop=True,
                    blend_tol=seg.blend_tol, rotary=seg.rotary, extrude=seg.extrude)
    return replace(seg, exact_stop=True)


# ------------------------------------------------------------------------ CAM noise

def _mergeable(seg) -> bool:
    return isinstance(seg, Line) and not seg.exact_stop and seg.rotary is None and \
        seg.extrude is None


def _chord_deviation(points: np.ndarray, count: int, end: np.ndarray) -> float:
    """The largest distance of ``points[1:count]`` from the chord from ``points[0]`` to
    ``end``; inf for a chain back to its start (a chord of nearly zero length: the loop is
    kept). The compiled kernel's ``chord_deviation`` is its twin (to rounding)."""
    a = points[0]
    chord = end - a
    inner = points[1:count]
    L2 = float(chord @ chord)
    if L2 <= 1e-18:
        return math.inf
    # np.clip's values (a zero's sign aside, which the squares drop)
    u = np.minimum(np.maximum(((inner - a) @ chord) / L2, 0.0), 1.0)
    off = inner - (a + u[:, None] * chord)
    return math.sqrt(float(np.einsum("ij,ij->i", off, off).max()))


def _merged(segments: Iterable, default_tol: float) -> Iterator[tuple[object, float]]:
    """``(segment, deviation)``: consecutive lines merged within ``MERGE_SHARE`` of the
    tolerance (module docstring), each with its largest distance from the programmed
    path (0 for segments passed through). The compiled kernel's ``merge_lines`` merges
    the runs of mergeable lines of one feed, rapid flag and tolerance where it is there
    (``_merged_runs``: the same decisions and deviations)."""
    if kernel is not None:
        return _merged_runs(segments, default_tol)
    return _merged_plain(segments, default_tol)


def _merged_runs(segments: Iterable, default_tol: float) -> Iterator[tuple[object, float]]:
    """``_merged`` with its chains found by the kernel, ``_MERGE_BATCH`` lines at a time."""
    run: list[Line] = []
    for seg in segments:
        if isinstance(seg, Line) and seg.length < 1e-9:
            continue
        if _mergeable(seg):
            if run and (seg.feed != run[0].feed or seg.rapid != run[0].rapid
                        or seg.blend_tol != run[0].blend_tol):
                yield from _merged_run(run, default_tol, True)
            run.append(seg)
            if len(run) >= _MERGE_BATCH:
                yield from _merged_run(run, default_tol, False)
            continue
        if run:
            yield from _merged_run(run, default_tol, True)
        yield seg, getattr(seg, "fit_deviation", 0.0)
    if run:
        yield from _merged_run(run, default_tol, True)


# Lines handed to the kernel's merge at once (``_merged_runs``); more than MAX_MERGE, so
# that a batch always holds a chain that has ended.
_MERGE_BATCH = 256


def _merged_run(run: list[Line], default_tol: float,
                final: bool) -> Iterator[tuple[Line, float]]:
    """The chains ``_merged`` makes of ``run`` (lines of one feed, rapid flag and
    tolerance, all mergeable), which it leaves empty; with ``final`` False the last chain,
    which the next lines may continue, stays in ``run`` (its lines alone decide it)."""
    tol = MERGE_SHARE * (run[0].blend_tol or default_tol)
    ends, deviations = kernel.merge_lines(np.array([seg.start for seg in run], dtype=float),
                                          np.array([seg.end for seg in run], dtype=float),
                                          tol, _COLLINEAR, _MIDDLE, MAX_SHARE, MAX_MERGE)
    ends = np.frombuffer(ends, dtype=np.int64).tolist()
    deviations = np.frombuffer(deviations).tolist()
    if not final:
        ends.pop()
    lo = 0
    for hi, deviation in zip(ends, deviations):
        first = run[lo]
        if hi == lo:
            yield first, 0.0
        else:
            yield Line(first.start.copy(), run[hi].end.copy(), first.feed, first.line,
                       rapid=first.rapid, blend_tol=first.blend_tol), deviation
        lo = hi + 1
    del run[:lo]


def _merged_plain(segments: Iterable, default_tol: float) -> Iterator[tuple[object, float]]:
    """``_merged`` one line after another (the reference, and without the kernel)."""
    points = np.empty((MAX_MERGE + 1, 3))
    count = 0  # points in ``points``: the chain's start and the ends of its lines
    first: Line | None = None
    last: Line | None = None
    deviation = 0.0
    collinear = 0  # collinear junctions in the chain

    def flush():
        if count == 2:
            return last, 0.0
        return Line(points[0].copy(), points[count - 1].copy(), first.feed, first.line,
                    rapid=first.rapid, blend_tol=first.blend_tol), deviation

    last_dir = None
    for seg in segments:
        if not isinstance(seg, Line):
            direction = None
        else:
            length = seg.length
            if length < 1e-9:
                continue
            direction = (seg.end - seg.start) / length
        if count and _mergeable(seg) and count <= MAX_MERGE and seg.feed == first.feed \
                and seg.rapid == first.rapid and seg.blend_tol == first.blend_tol:
            tol = MERGE_SHARE * (seg.blend_tol or default_tol)
            diff = direction - last_dir
            turn = math.sqrt(float(diff @ diff))
            # Only where the half-length bound would cut the blend short. Collinear
            # lines already share a run (``lookahead``) and keep their source lines, so
            # they only continue a chain that has a corner.
            if (_COLLINEAR < turn or count > 2 + collinear) and \
                    turn * _MIDDLE * MAX_SHARE * min(last.length, seg.length) < 2.0 * tol:
                far = _chord_deviation(points, count, seg.end) if kernel is None else \
                    kernel.chord_deviation(points, count, seg.end)
                if far <= tol:
                    points[count] = seg.end
                    count += 1
                    collinear += turn <= _COLLINEAR
                    last, last_dir, deviation = seg, direction, far
                    continue
        if count:
            yield flush()
            count = 0
        if _mergeable(seg):
            points[0], points[1] = seg.start, seg.end
            count, first, last, deviation, collinear = 2, seg, seg, 0.0, 0
            last_dir = direction
        else:
            yield seg, getattr(seg, "fit_deviation", 0.0)
    if count:
        yield flush()


def merged_vertices(lines: list[Line], points: np.ndarray, default_tol: float) -> np.ndarray:
    """The vertices of ``points`` (N + 1, 3), those of ``lines`` (a chain of feed lines of
    one feed and tolerance that move X, Y, Z alone, each at least 1e-9 mm long:
    ``arcfit``'s runs), that the lines ``_merged`` makes of them start and end at; the
    compiled kernel's ``merge_lines`` where it is there (the same decisions)."""
    if kernel is not None:
        tol = MERGE_SHARE * (lines[0].blend_tol or default_tol)
        points = np.ascontiguousarray(points, dtype=float)
        ends, _ = kernel.merge_lines(points[:-1], points[1:], tol, _COLLINEAR, _MIDDLE,
                                     MAX_SHARE, MAX_MERGE)
        return points[np.concatenate(([0], np.frombuffer(ends, dtype=np.int64) + 1))]
    merged = [seg for seg, _ in _merged(lines, default_tol)]
    return np.array([merged[0].start] + [seg.end for seg in merged])


def merge_noise(segments: Iterable, limits: Limits,
                default_tol: float = DEFAULT_BLEND_TOL) -> Iterator[tuple[object, float]]:
    """``(segment, deviation)``: ``segments`` with runs of lines on one arc fitted
    (``arcfit.fit_arcs``) and CAM noise merged (``_merged``), each with its largest
    distance from the programmed path: the stages of ``blend_corners`` that depend on the
    segments alone."""
    return _merged(fit_arcs(segments, default_tol, limits), default_tol)


def blend_corners(segments: Iterable[Line | Arc | Dwell], limits: Limits, period: float,
                  default_tol: float = DEFAULT_BLEND_TOL, family: str = "smooth",
                  exact_stop: bool = False,
                  merged: bool = False) -> Iterator[Line | Arc | Dwell | Blend]:
    """Stream ``segments`` with CAM noise merged and every blendable corner replaced by a
    ``Blend``. ``merged``: ``segments`` are already ``corner_candidates``' triples.

    A corner is blended when both sides are lines or arcs of the same kind (feed moves or
    two rapids) that turn no rotary axis, the incoming one is in G64 mode (not G61) and not ``exact_stop``, the
    junction would limit the feed below both blocks' feeds (``junction.junction_feed``:
    a kink, or a tangent curvature jump) yet is not a reversal, and the blend loses less
    time than the unblended junction (``_worth_blending``): a sharp corner with a tight
    tolerance gives a blend so tightly curved that its feed cap is a few mm/s, and
    stopping is then faster.
    """
    if exact_stop:
        yield from segments
        return
    held = None  # the segment waiting for its successor
    held_cut = 0.0  # how much of ``held`` a blend at its start already took
    # The blend at the start of ``held`` and the piece of the block before it, held back
    # until the next corner is decided (which may undo that blend), and what replaces
    # them if it does (that block with its end uncut).
    prefix: tuple = ()
    undone: tuple | None = None
    if not merged:
        segments = corner_candidates(merge_noise(segments, limits, default_tol), limits,
                                     period, default_tol, family)
    held_dev = 0.0  # how far ``held`` lies from the programmed path (merged lines)
    for seg, dev, candidate in segments:
        if held is None:
            held, held_cut, held_dev = seg, 0.0, dev
            continue
        made = None
        corner = _is_corner(held, seg)
        if candidate is LATER:
            candidate = _candidate(held, seg, _corner_tol(held, held_dev, dev, default_tol),
                                   limits, period, family)
        if candidate is not UNASKED:
            made = _corner(held, held_cut, seg, candidate, limits, period, family, prefix,
                           undone)
        if made is False:  # the previous blend is undone, this corner left alone
            yield from undone
            held_cut, made = 0.0, None
        else:
            yield from prefix
        rest = _trimmed(held, held_cut, 0.0) if isinstance(held, (Line, Arc)) else held
        if made is not None:
            blend, d = made
            before = _trimmed(held, held_cut, d)
            prefix = (before, blend) if before is not None else (blend,)
            undone = (rest,) if rest is not None else None
        else:
            if rest is not None:
                if corner and _stop_is_faster(rest, seg, limits, period, family):
                    rest = _stopped(rest)
                yield rest
            prefix, undone = (), None
        held, held_cut, held_dev = seg, (d if made is not None else 0.0), dev
    yield from prefix
    if held is not None:
        rest = _trimmed(held, held_cut, 0.0) if isinstance(held, (Line, Arc)) else held
        if rest is not None:
            yield rest


# The lookahead blends through this module, which asks it for trial runs: imported last,
# and read as ``_lookahead.name`` when called (an import inside a hot function cost 1 us).
from . import lookahead as _lookahead
