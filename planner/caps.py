"""Feed, acceleration, jerk and snap caps for one segment from its geometry and the limits.

What lives here: ``segment_caps``, which turns the machine's path limits and per-axis limits
into the limits the tangential profile of one segment may use, so that the tool's
*resultant* acceleration, jerk and snap (tangential and normal together) stay within the
path limits and every axis's velocity, acceleration, jerk and snap within its own;
``path_caps`` (the path limits alone) is its building block. What does not: the profile
itself, or how blocks meet.

Path limits (Frenet frame T, N, B of a curve with constant curvature k and torsion t, path
feed v, tangential acceleration a and jerk j)::

    acceleration = a T + k v^2 N
    jerk         = (j - k^2 v^3) T + 3 k v a N + k t v^3 B

so with v <= vc, |a| <= At and |j| <= Jt everywhere on the segment

    |acceleration|^2 <= At^2 + k^2 vc^4
    |jerk|^2         <= (Jt + k^2 vc^3)^2 + 9 k^2 vc^2 At^2 + k^2 t^2 vc^6

The cap vc is the highest feed (up to the programmed one) at which the tangential
profile still keeps at least half of every acceleration and jerk limit that applies; At
and Jt are then what is left after the normal components at vc, which is the full limit
on straight lines and nearly so on gentle arcs. A helix has k = r / (r^2 + c^2) and
t = c / (r^2 + c^2) with c its rise per radian.

Per-axis limits (V_i, A_i, J_i, S_i of axis i):

* Lines, exact: axis i moves by d_i s(t), d the unit direction, so its velocity,
  acceleration, jerk and snap are d_i times the path's. The path limit is
  min over axes of axis_limit / |d_i| (G0 moves use the axes' rapid velocities).
* Arcs and helices, safe: with theta the angle in the plane, w = sweep / length and
  rho = r |w| (the in-plane share of the unit tangent), an in-plane axis moves as
  ``-rho v sin(theta)``; differentiating ``r cos(theta(s(t)))`` gives::

      acceleration_i = -(k v^2 cos(theta) + rho a sin(theta))
      jerk_i         = rho (w^2 v^3 - j) sin(theta) - 3 k v a cos(theta)

  (up to the sign of sin/cos for the other in-plane axis). Taken at the worst angle,
  ``|acceleration_i| <= sqrt(k^2 v^4 + rho^2 a^2)`` and
  ``|jerk_i| <= sqrt(rho^2 (|j| + w^2 v^3)^2 + 9 k^2 v^2 a^2)``, which bounds a, j and v
  just like the resultant above; the normal axis moves by (rise / length) s(t), exactly
  like a line. The worst angle is taken whether or not the arc passes it, so short arcs are
  capped a little more than they need.
* Slight spirals (an arc whose end radius r1 differs from its start radius r0, as the
  interpreter accepts within LinuxCNC's tolerance, e.g. every arc of a program rounded to
  four decimals) are sampled at radius R(s) = r0 + (r1 - r0) s / L. The n-th arc-length
  derivative of an in-plane coordinate R cos(theta) is R w^n cos^(n) + n (dr / L)
  w^(n-1) cos^(n-1) (R is linear in s): at most (r_max + n |dr| / |sweep|) w^n, against
  the r w^n the circle's bounds use, and the extra term only trades between the cos and
  sin parts. So every derivative of the sampled motion is at most
  ``spiral_margin`` = (1 + |dr| / r_min) (1 + 8 |dr| / (r_min |sweep|)) times the
  circle's bound (n <= 4, with a factor 2 to spare for that trade), and the caps are
  those of the circle under every X, Y, Z limit and the programmed feed divided by it.
  An inch-rounded half circle of R 2 in gains 0.05 %; without it the trapezoid's
  positions accelerated at 1000.01 mm/s^2 against 1000 (``tests/test_spiral_arcs.py``).
* Other curves (NURBS): every axis's component is at most the resultant, so the resultant
  bound above is applied with each axis's limits as well.

Rotary axes A, B, C move linearly in the path parameter of every segment that turns them,
so their limits (snap included) project exactly, as for a line (``planner.rotary``).

Snap. With p(s) the path in arc length, pn its n-th derivative (p1 = T, |p2| = k) and the
profile's v, a, j and snap q, Faa di Bruno's formula gives::

    d^4 p / dt^4 = p1 q + p2 (4 v j + 3 a^2) + 6 p3 v^2 a + p4 v^4

In the Frenet frame (k' = dk/ds, tau the torsion)::

    p3 = -k^2 T + k' N + k tau B
    p4 = -3 k k' T + (k'' - k^3 - k tau^2) N + (2 k' tau + k tau') B

so the snap is (q - 6 k^2 v^2 a - 3 k k' v^4) T + (4 k v j + 3 k a^2 + 6 k' v^2 a
+ (k'' - k^3 - k tau^2) v^4) N + (6 k tau v^2 a + (2 k' tau + k tau') v^4) B: at constant
feed a circle still needs k^3 v^4, and a curvature ramp k'' v^4. With bounds k, m3 >= |p3|
and m4 >= |p4| over the segment::

    |snap| <= |q| + k (4 v |j| + 3 a^2) + 6 m3 v^2 |a| + m4 v^4

``_snap_room`` keeps the tangential snap within a share (``SNAP_SHARE``, a half; blends a
quarter) of S and the rest within what is left: the feed cap keeps m4 v^4 within
``SNAP_FEED_SHARE`` of S (a quarter; blends a half) and leaves the tangential acceleration
at least ``_SNAP_REST`` of what 3 k a^2 may take at rest; at that feed the acceleration
terms get half of what m4 v^4 leaves (which caps a) and 4 k v j the rest (which caps j).
Each axis's snap is at most the resultant's, so the same room is applied with every
limited axis's snap (on arcs the in-plane axes' tangential snap is rho q, as above). A
helix has m3 = k sqrt(k^2 + tau^2) and m4 = k (k^2 + tau^2); blends compute p3 and p4 from
their Bezier derivatives (``arc_length_derivatives``). On lines the per-axis
snap is projected exactly.

Junction reserve. Every snap limit above is applied as (1 - ``KINK_SNAP_SHARE``) S
(``reserved``): a junction passed at speed adds to the fourth differences of the sampled
positions a term of its own (``planner.junction``, up to ``KINK_SNAP_SHARE`` S), on top of
the profile's snap, which is at its cap right at a run boundary. Rotary axes keep their
full snap (a limited rotary axis whose rate steps stops at the junction).

Not covered here: other curves (``_other_curve_caps``) are treated as a helix of their
largest curvature and torsion; NURBS pieces bound their own p3 and p4 (``planner.nurbs``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from .kernel import kernel
from .limits import INF, Limits
from .rotary import own_limits, rotary_caps

_TANGENTIAL_SHARE = 0.5
# Share of every snap limit kept free for junctions passed at speed (module docstring).
KINK_SNAP = KINK_SNAP_SHARE = 0.1
# Shares of every snap limit on a curve (``_snap_room``): what the tangential profile keeps,
# and at most what the snap at constant feed (|p4| v^4) may take; the rest of the normal
# parts of the snap get what is left.
SNAP_SHARE = 0.5
SNAP_FEED_SHARE = 0.25
# The feed cap keeps at least this share of the tangential acceleration the snap allows
# at rest (or the room's own threshold, if lower).
_SNAP_REST = 0.25
# direction components below this (of a unit vector) do not move the axis measurably
_NEGLIGIBLE = 1e-12


@dataclass(frozen=True)
class Caps:
    """Limits for the tangential profile of one segment (mm/s, mm/s^2, mm/s^3, mm/s^4)."""

    feed: float
    accel: float
    jerk: float
    snap: float


def _tangential(v: float, k: float, t: float, A: float, J: float) -> tuple[float, float]:
    """Tangential acceleration and jerk left at feed ``v`` (may be negative: infeasible).

    ``A`` or ``J`` may be infinite (an axis that limits only one of them).
    """
    kv2 = k * v * v
    a_room = A * A - kv2 * kv2
    a_t = math.sqrt(a_room) if a_room > 0.0 else -1.0
    if k * v > 0.0 and math.isfinite(J):
        a_t = min(a_t, J * _TANGENTIAL_SHARE / (3.0 * k * v))
    if not math.isfinite(J):
        return a_t, INF
    coupling = 3.0 * k * v * max(a_t, 0.0) if k * v > 0.0 else 0.0
    j_room = J * J - coupling ** 2 - (k * t * v ** 3) ** 2
    j_t = (math.sqrt(j_room) if j_room > 0.0 else -1.0) - k * k * v ** 3
    return a_t, j_t


def arc_length_derivatives(d1, d2, d3, d4):
    """Derivatives p1..p4 in arc length from the derivatives ``d1``..``d4`` (..., 3) in
    any parameter u.

    With s1 = |d1| = ds/du and sn its u-derivatives, Faa di Bruno's formula for
    d(u) = p(s(u)) gives::

        d1 = p1 s1
        d2 = p2 s1^2 + p1 s2
        d3 = p3 s1^3 + 3 p2 s1 s2 + p1 s3
        d4 = p4 s1^4 + 6 p3 s1^2 s2 + p2 (4 s1 s3 + 3 s2^2) + p1 s4

    solved from the top; s2 = d1.d2 / s1, s3 = (d2.d2 + d1.d3 - s2^2) / s1 and
    s4 = (3 d2.d3 + d1.d4 - 3 s2 s3) / s1 (differentiating s1^2 = d1.d1).
    """
    def dot(x, y):
        return (x * y).sum(axis=-1)[..., None]

    s1 = np.sqrt(dot(d1, d1))
    s2 = dot(d1, d2) / s1
    s3 = (dot(d2, d2) + dot(d1, d3) - s2 * s2) / s1
    s4 = (3.0 * dot(d2, d3) + dot(d1, d4) - 3.0 * s2 * s3) / s1
    p1 = d1 / s1
    p2 = (d2 - p1 * s2) / s1**2
    p3 = (d3 - 3.0 * p2 * s1 * s2 - p1 * s3) / s1**3
    p4 = (d4 - 6.0 * p3 * s1**2 * s2 - p2 * (4.0 * s1 * s3 + 3.0 * s2 * s2) - p1 * s4) / s1**4
    return p1, p2, p3, p4


def _helix_shape(k: float, t: float) -> tuple[float, float, float]:
    """(k, |p3|, |p4|) of a helix (constant k and t): p3 = -k^2 T + k t B and
    p4 = -k (k^2 + t^2) N (pn: the n-th derivative in arc length)."""
    return k, k * math.hypot(k, t), k * (k * k + t * t)


def _snap_room(shape: tuple[float, float, float], S: float, need_a: float,
               shares: tuple[float, float] = (SNAP_SHARE, SNAP_FEED_SHARE)):
    """The normal parts of the snap under the limit ``S`` (see the module docstring).

    ``shape`` is (k, m3, m4): bounds on |p2|, |p3| and |p4| (arc-length derivatives);
    ``shares`` (tangential, feed): the share of S the tangential snap keeps, and the most
    of S that m4 v^4 may take. Returns ``(limit(v, a) -> (a_s, j_s), ok(v) -> bool)``:
    the tangential acceleration and jerk that keep k (4 v |j| + 3 a^2) + 6 m3 v^2 |a|
    + m4 v^4 within R = (1 - tangential) S at feed ``v`` (the acceleration terms half of
    what m4 v^4 leaves, the jerk term the rest, with |a| <= min(a, a_s)), and whether v
    keeps m4 v^4 within ``feed`` S and a_s at least the smaller of ``need_a`` and
    ``_SNAP_REST`` of a_s at rest; None where S is infinite or the segment is straight.
    """
    k, m3, m4 = shape
    if not math.isfinite(S) or k <= 0.0 and m3 <= 0.0 and m4 <= 0.0:
        return None
    tangential, at_feed = shares
    R = (1.0 - tangential) * S
    rest = math.sqrt(R / (6.0 * k)) if k > 0.0 else INF
    need = min(need_a, _SNAP_REST * rest)

    def limit(v: float, a_t: float = INF) -> tuple[float, float]:
        R1 = R - m4 * v ** 4
        if R1 <= 0.0:
            return -1.0, -1.0
        b = 6.0 * m3 * v * v
        root = b + math.sqrt(b * b + 6.0 * k * R1)
        a_s = R1 / root if root > 0.0 else INF
        a = max(min(a_t, a_s), 0.0)
        used = 3.0 * k * a * a + b * a
        j_s = (R1 - used) / (4.0 * k * v) if k * v > 0.0 else INF
        return a_s, j_s

    def ok(v: float) -> bool:
        return m4 * v ** 4 <= at_feed * S and limit(v)[0] >= need

    return limit, ok


def path_caps(feed: float, curvature: float, torsion: float, limits: Limits) -> Caps:
    """Caps for a segment programmed at ``feed`` (mm/s) with the given curvature (1/mm).

    Straight segments (``curvature == 0``) get the machine limits unchanged.
    """
    return _path_caps(feed, curvature, torsion, limits.accel, limits.jerk, limits.snap)


def _path_caps(feed: float, curvature: float, torsion: float, A: float, J: float,
               S: float) -> Caps:
    """``path_caps`` for the path limits A, J, S; the compiled kernel's ``helix_caps``
    where it is there (``planner.kernel``)."""
    if curvature <= 0.0:
        return Caps(feed, A, J, S)
    shape = _helix_shape(curvature, torsion)
    if kernel is not None:  # the same bisection and caps, the very floats
        return Caps(*kernel.helix_caps(feed, curvature, torsion, shape[1], shape[2], A, J, S,
                                       _TANGENTIAL_SHARE, SNAP_SHARE, SNAP_FEED_SHARE,
                                       _SNAP_REST), SNAP_SHARE * S)
    return _curve_caps(feed, [_with_snap(_resultant(curvature, torsion, A, J), shape, S)],
                       SNAP_SHARE * S)


def _with_snap(room, shape, S: float, shares=(SNAP_SHARE, SNAP_FEED_SHARE)):
    """A room ``(room, need_a, need_j)`` with the snap room of ``shape`` under ``S``."""
    return room + (_snap_room(shape, S, room[1], shares),)


def _line_caps(feed: float, direction: np.ndarray, rapid: bool, limits: Limits) -> Caps:
    """Path limits and every axis's limits projected on a straight move (exact)."""
    accel, jerk, snap = limits.accel, limits.jerk, limits.snap
    for d, axis in zip(np.abs(direction), limits.axes):
        if d <= _NEGLIGIBLE:
            continue
        feed = min(feed, (axis.rapid_velocity if rapid else axis.velocity) / d)
        accel = min(accel, axis.acceleration / d)
        jerk = min(jerk, axis.jerk / d)
        snap = min(snap, axis.snap / d)
    return Caps(feed, accel, jerk, snap)


def _in_plane(k: float, w2: float, rho: float, A: float, J: float):
    """Tangential room for an in-plane axis of an arc (see the module docstring).

    Returns ``room(v) -> (a_t, j_t)`` and the thresholds (half of the room at rest) that the
    feed cap keeps; an infinite limit reserves nothing.
    """

    def room(v: float) -> tuple[float, float]:
        kv2 = k * v * v
        a_t = math.sqrt(A * A - kv2 * kv2) / rho if A * A > kv2 * kv2 else -1.0
        if k * v > 0.0 and math.isfinite(J):
            a_t = min(a_t, J * _TANGENTIAL_SHARE / (3.0 * k * v))
        if not math.isfinite(J):
            return a_t, INF
        coupling = 3.0 * k * v * max(a_t, 0.0) if k * v > 0.0 else 0.0
        j_room = J * J - coupling * coupling
        j_t = (math.sqrt(j_room) / rho if j_room > 0.0 else -1.0) - w2 * v ** 3
        return a_t, j_t

    return room, _TANGENTIAL_SHARE * A / rho, _TANGENTIAL_SHARE * J / rho


def _resultant(k: float, t: float, A: float, J: float):
    """Tangential room under a bound on the resultant acceleration and jerk."""
    return (lambda v: _tangential(v, k, t, A, J)), _TANGENTIAL_SHARE * A, _TANGENTIAL_SHARE * J


def _curve_caps(feed: float, rooms: list, snap: float) -> Caps:
    """The highest feed <= ``feed`` at which every room keeps its thresholds, and the
    tangential acceleration and jerk left there (the smallest over the rooms).

    A room is ``(room, need_a, need_j)`` or ``(room, need_a, need_j, snap_room)`` with
    ``snap_room`` from ``_snap_room`` (or None)."""

    def admissible(v: float) -> bool:
        for room, need_a, need_j, *extra in rooms:
            a_t, j_t = room(v)
            if (math.isfinite(need_a) and a_t < need_a) or (math.isfinite(need_j) and j_t < need_j):
                return False
            if extra and extra[0] is not None and not extra[0][1](v):
                return False
        return True

    if admissible(feed):
        vc = feed
    else:
        lo, hi = 0.0, feed
        # Each condition holds from 0 up to its limit feed: bisect to a relative width of 1e-12.
        while hi - lo > 1e-12 * hi:
            mid = 0.5 * (lo + hi)
            if admissible(mid):
                lo = mid
            else:
                hi = mid
        vc = lo
    accel = jerk = INF
    for room, _, _, *extra in rooms:
        a_t, j_t = room(vc)
        accel, jerk = min(accel, a_t), min(jerk, j_t)
    for room, _, _, *extra in rooms:
        if extra and extra[0] is not None:
            a_s, j_s = extra[0][0](vc, accel)
            accel, jerk = min(accel, a_s), min(jerk, j_s)
    return Caps(vc, accel, jerk, snap)


def _arc_caps(feed: float, arc, limits: Limits) -> Caps:
    p, q, n = arc.axes
    L = arc.length
    w = arc.sweep / L
    rho = max(arc.start_radius, arc.end_radius) * abs(w)
    h = abs(arc.rise) / L
    k, t = arc.max_curvature, arc.torsion
    shape = _helix_shape(k, t)
    accel, jerk = limits.accel, limits.jerk
    snap = SNAP_SHARE * limits.snap
    rooms = [_with_snap(_resultant(k, t, limits.accel, limits.jerk), shape, limits.snap)]
    for i in (p, q):
        axis = limits.axes[i]
        if rho > _NEGLIGIBLE and axis.limited:
            feed = min(feed, axis.velocity / rho)
            snap = min(snap, SNAP_SHARE * axis.snap / rho)
            rooms.append(_with_snap(_in_plane(k, w * w, rho, axis.acceleration, axis.jerk),
                                    shape, axis.snap))
    normal = limits.axes[n]
    if h > _NEGLIGIBLE:
        feed = min(feed, normal.velocity / h)
        accel, jerk, snap = min(accel, normal.acceleration / h), min(jerk, normal.jerk / h), \
            min(snap, normal.snap / h)
        rooms.append(((lambda v, a=accel, j=jerk: (a, j)), INF, INF))
    return _curve_caps(feed, rooms, snap)


@functools.lru_cache(maxsize=8)
def _limited_axes(limits: Limits) -> tuple:
    return tuple(axis for axis in limits.axes if axis.limited)


def _every_resultant(feed: float, limits: Limits, room, shape,
                     shares=(SNAP_SHARE, SNAP_FEED_SHARE)) -> Caps:
    """``_curve_caps`` with ``room(A, J)`` for the path's and every limited axis's limits
    (each axis's component of the acceleration, jerk and snap is at most the resultant),
    each with the snap room of ``shape`` (k, m3, m4) under its snap limit (``shares``
    as in ``_snap_room``)."""
    rooms = [_with_snap(room(limits.accel, limits.jerk), shape, limits.snap, shares)]
    snap = limits.snap
    for axis in _limited_axes(limits):
        feed = min(feed, axis.velocity)
        snap = min(snap, axis.snap)
        rooms.append(_with_snap(room(axis.acceleration, axis.jerk), shape, axis.snap, shares))
    return _curve_caps(feed, rooms, shares[0] * snap)


def _other_curve_caps(feed: float, segment, limits: Limits) -> Caps:
    k, t = segment.max_curvature, segment.torsion
    return _every_resultant(feed, limits, lambda A, J: _resultant(k, t, A, J),
                            _helix_shape(k, t))


def _varying(k: float, k_s: float, A: float, J: float, share_a: float, share_j: float):
    """Tangential room on a curve of varying curvature (transition curves).

    With |curvature| <= k and the normal part of d^3 p / ds^3 (k' N + k tau B, see
    ``planner.nurbs``) at most ``k_s`` in length::

        acceleration = a T + k v^2 N
        jerk         = (j - k^2 v^3) T + 3 k v a N + (k' N + k tau B) v^3

    ``share_j`` of J is kept for the tangential jerk and the tangential acceleration gets
    what the centripetal part and the normal jerk leave; the thresholds are ``share_a`` A
    and ``share_j`` J (the jerk one a hair lower: where the acceleration is jerk-bound
    the tangential jerk left equals ``share_j`` J up to rounding).
    """

    c = _room_constants(k, k_s, A, J, share_a, share_j)
    return (lambda v: _varying_room_at(v, c)), c[9], c[11]


def curve_caps(feed: float, k: float, k_s: float, limits: Limits, share_a: float,
               share_j: float, m3: float | None = None, m4: float = 0.0,
               share_s: tuple[float, float] = (SNAP_SHARE, SNAP_FEED_SHARE)) -> Caps:
    """Caps for a curve with |curvature| <= ``k`` (1/mm), normal third derivative
    <= ``k_s`` (1/mm^2), |d^3 p / ds^3| <= ``m3`` (1/mm^2; default from k and k_s) and
    |d^4 p / ds^4| <= ``m4`` (1/mm^3): the highest feed <= ``feed`` at which the
    tangential profile keeps ``share_a`` of the path's and every limited axis's
    acceleration and ``share_j`` of its jerk (``_varying``) and the normal parts of the snap
    fit (``_snap_room`` with the shares ``share_s``), and what is left there."""
    if m3 is None:
        m3 = math.hypot(k * k, k_s)
    return _varying_caps(feed, k, k_s, reserved(limits), share_a, share_j, (k, m3, m4),
                         share_s)


def _varying_constants(k: float, k_s: float, A: float, J: float, share_a: float,
                       share_j: float, shape: tuple, S: float, shares: tuple) -> tuple:
    """The constants of ``_with_snap(_varying(k, k_s, A, J, ...), shape, S, shares)``, the
    products formed as those closures form them: (k, k_s, AA, JJ, kk, k3, reserve, J,
    finite J, need_a, check need_a, need_j, check need_j, snap), snap being None (no snap
    room) or (R, m3, m4, 6 k, at_feed S, need)."""
    room = _room_constants(k, k_s, A, J, share_a, share_j)
    need_a = room[9]
    k_shape, m3, m4 = shape
    snap = None
    if math.isfinite(S) and not (k_shape <= 0.0 and m3 <= 0.0 and m4 <= 0.0):
        tangential, at_feed = shares
        R = (1.0 - tangential) * S
        rest = math.sqrt(R / (6.0 * k_shape)) if k_shape > 0.0 else INF
        snap = (R, m3, m4, 6.0 * k_shape, at_feed * S, min(need_a, _SNAP_REST * rest),
                k_shape)
    return room + (snap,)


def _room_constants(k: float, k_s: float, A: float, J: float, share_a: float,
                    share_j: float) -> tuple:
    """``_varying``'s constants, the products formed once (the same floats as inline):
    (k, k_s, AA, JJ, kk, k3, reserve, J, finite J, need_a, check need_a, need_j, check
    need_j), the thresholds ``share_a`` A and ``share_j`` J (1 - 1e-9)."""
    need_a, need_j = share_a * A, share_j * J * (1.0 - 1e-9)
    return (k, k_s, A * A, J * J, k * k, 3.0 * k, share_j * J, J, math.isfinite(J),
            need_a, math.isfinite(need_a), need_j, math.isfinite(need_j))


def _varying_room_at(v: float, c: tuple) -> tuple[float, float]:
    """``_varying``'s ``room(v)`` from its constants ``c`` (``_room_constants``)."""
    k, k_s, AA, JJ, kk, k3, reserve, J, finite_J = c[:9]
    kv2 = k * v * v
    a_t = math.sqrt(AA - kv2 * kv2) if AA > kv2 * kv2 else -1.0
    if not finite_J:
        return a_t, INF
    v3 = v ** 3
    reserved_j = reserve + kk * v3
    if reserved_j >= J:
        return -1.0, -1.0
    normal = math.sqrt(JJ - reserved_j * reserved_j) - k_s * v3
    if normal < 0.0:
        return -1.0, -1.0
    if k * v > 0.0:
        a_t = min(a_t, normal / (k3 * v))
    coupling = k3 * v * max(a_t, 0.0) + k_s * v3
    return a_t, math.sqrt(max(JJ - coupling * coupling, 0.0)) - kk * v3


def _snap_limit_at(v: float, a_t: float, snap: tuple) -> tuple[float, float]:
    """``_snap_room``'s ``limit(v, a_t)`` from its constants (``_varying_constants``)."""
    R, m3, m4, k6, _, _, k = snap
    R1 = R - m4 * v ** 4
    if R1 <= 0.0:
        return -1.0, -1.0
    b = 6.0 * m3 * v * v
    root = b + math.sqrt(b * b + k6 * R1)
    a_s = R1 / root if root > 0.0 else INF
    a = max(min(a_t, a_s), 0.0)
    used = 3.0 * k * a * a + b * a
    j_s = (R1 - used) / (4.0 * k * v) if k * v > 0.0 else INF
    return a_s, j_s


def _varying_admits(v: float, rooms: list) -> bool:
    """``_curve_caps``'s ``admissible(v)`` for rooms of ``_varying_constants``, inline (the
    same operations on the same floats, without the closures' calls). Every test is a pure
    function of ``v``, so their order does not change the answer: the snap room's, the
    one that binds on blends, goes first."""
    for k, k_s, AA, JJ, kk, k3, reserve, J, finite_J, need_a, check_a, need_j, check_j, \
            snap in rooms:
        if snap is not None:
            R, m3, m4, k6, at_feed_S, need = snap[:6]
            top = m4 * v ** 4
            if not top <= at_feed_S:
                return False
            R1 = R - top
            if R1 <= 0.0:
                a_s = -1.0
            else:
                b = 6.0 * m3 * v * v
                root = b + math.sqrt(b * b + k6 * R1)
                a_s = R1 / root if root > 0.0 else INF
            if not a_s >= need:
                return False
        kv2 = k * v * v
        a_t = math.sqrt(AA - kv2 * kv2) if AA > kv2 * kv2 else -1.0
        if not finite_J:
            j_t = INF
        else:
            v3 = v ** 3
            reserved_j = reserve + kk * v3
            if reserved_j >= J:
                a_t = j_t = -1.0
            else:
                normal = math.sqrt(JJ - reserved_j * reserved_j) - k_s * v3
                if normal < 0.0:
                    a_t = j_t = -1.0
                else:
                    if k * v > 0.0:
                        a_t = min(a_t, normal / (k3 * v))
                    coupling = k3 * v * max(a_t, 0.0) + k_s * v3
                    j_t = math.sqrt(max(JJ - coupling * coupling, 0.0)) - kk * v3
        if (check_a and a_t < need_a) or (check_j and j_t < need_j):
            return False
    return True


def _varying_caps(feed: float, k: float, k_s: float, limits: Limits, share_a: float,
                  share_j: float, shape: tuple, shares: tuple) -> Caps:
    """``_every_resultant(feed, limits, lambda A, J: _varying(k, k_s, A, J, share_a,
    share_j), shape, shares)``, the very same caps: the rooms as tuples of constants and
    their test inline (``_varying_admits``), the same bisection. A blend's caps are found
    once per corner, and the bisection's forty tests through closures were a sixth of the
    planning time of CAM programs. The bisection and what the rooms leave run in the
    compiled kernel where it is there (``planner.kernel``), the very floats."""
    rooms = [_varying_constants(k, k_s, limits.accel, limits.jerk, share_a, share_j, shape,
                                limits.snap, shares)]
    snap = limits.snap
    for axis in _limited_axes(limits):
        feed = min(feed, axis.velocity)
        snap = min(snap, axis.snap)
        rooms.append(_varying_constants(k, k_s, axis.acceleration, axis.jerk, share_a,
                                        share_j, shape, axis.snap, shares))
    if kernel is not None:
        vc, accel, jerk = kernel.varying_caps(feed, rooms)
        return Caps(vc, accel, jerk, shares[0] * snap)
    if _varying_admits(feed, rooms):
        vc = feed
    else:
        lo, hi = 0.0, feed
        while hi - lo > 1e-12 * hi:
            mid = 0.5 * (lo + hi)
            if _varying_admits(mid, rooms):
                lo = mid
            else:
                hi = mid
        vc = lo
    accel = jerk = INF
    for c in rooms:
        a_t, j_t = _varying_room_at(vc, c)
        accel, jerk = min(accel, a_t), min(jerk, j_t)
    for c in rooms:
        if c[13] is not None:
            a_s, j_s = _snap_limit_at(vc, accel, c[13])
            accel, jerk = min(accel, a_s), min(jerk, j_s)
    return Caps(vc, accel, jerk, shares[0] * snap)


@functools.lru_cache(maxsize=8)
def reserved(limits: Limits, share: float = KINK_SNAP_SHARE) -> Limits:
    """``limits`` with the path's and the X, Y, Z axes' snap limits lowered to
    (1 - ``share``) of themselves (module docstring); rotary axes unchanged."""
    keep = 1.0 - share
    axes = tuple(replace(axis, snap=axis.snap * keep) for axis in limits.axes)
    return replace(limits, snap=limits.snap * keep, axes=axes)


def rest_snap(segment, limits: Limits) -> float | None:
    """The snap cap of a line without the junction reserve: what a run of that one line
    may use when it starts and ends at rest (no junction passed at speed, so nothing to
    keep free); None for other segments."""
    if getattr(segment, "kind", None) != "line":
        return None
    limits = own_limits(segment, limits)  # a move of E alone: E's limits are its path's
    caps = _xyz_caps(segment, limits)
    if getattr(segment, "rotary", None) is not None or \
            getattr(segment, "extrude", None) is not None:
        caps = rotary_caps(caps, segment, limits)
    return caps.snap


def segment_caps(segment, limits: Limits) -> Caps:
    """Caps for one segment: its programmed feed (or the rapid rate for G0) clamped to the
    machine's highest feed, then capped by its curvature, by the axis limits projected on
    its direction (see the module docstring) and by the limits of the rotary axes it turns
    (``planner.rotary``)."""
    limits = own_limits(segment, limits)  # a move of E alone: E's limits are its path's
    caps = _xyz_caps(segment, reserved(limits))
    if getattr(segment, "rotary", None) is not None or \
            getattr(segment, "extrude", None) is not None:
        caps = rotary_caps(caps, segment, limits)
    return caps


def spiral_margin(arc) -> float:
    """lambda >= 1 such that an arc's caps computed with every X, Y, Z limit divided by
    lambda hold on the slight spiral it really is (module docstring); 1.0 for a circle
    or helix (start and end radii equal)."""
    r0, r1 = arc.start_radius, arc.end_radius
    dr = abs(r1 - r0)
    if dr == 0.0 or arc.sweep == 0.0:
        return 1.0
    r = min(r0, r1)
    if r <= 0.0:
        return INF
    return (1.0 + dr / r) * (1.0 + 8.0 * dr / (r * abs(arc.sweep)))


def spiral_limits(limits: Limits, margin: float) -> Limits:
    """``limits`` with the path's and the X, Y, Z axes' limits divided by ``margin``."""
    if margin == 1.0:
        return limits
    axes = tuple(replace(axis, velocity=axis.velocity / margin,
                         acceleration=axis.acceleration / margin,
                         jerk=axis.jerk / margin, snap=axis.snap / margin,
                         rapid=None if axis.rapid is None else axis.rapid / margin)
                 for axis in limits.axes)
    return replace(limits, feed=limits.feed / margin, rapid=limits.rapid / margin,
                   accel=limits.accel / margin, jerk=limits.jerk / margin,
                   snap=limits.snap / margin, axes=axes)


def _xyz_caps(segment, limits: Limits) -> Caps:
    margin = spiral_margin(segment) if getattr(segment, "kind", None) == "arc" else 1.0
    rapid = getattr(segment, "rapid", False)
    if not limits.has_axis_limits and margin < INF:
        # the path's limits alone: ``spiral_limits``' divisions, without its new limits
        # (which refuse an infinite margin)
        top = (limits.rapid if rapid else limits.feed) if margin == 1.0 else \
            (limits.rapid / margin if rapid else limits.feed / margin)
        feed = top if rapid else min(segment.feed / margin, top)
        if margin == 1.0:
            A, J, S = limits.accel, limits.jerk, limits.snap
        else:
            A, J, S = limits.accel / margin, limits.jerk / margin, limits.snap / margin
        return _path_caps(feed, segment.max_curvature, segment.torsion, A, J, S)
    limits = spiral_limits(limits, margin)
    feed = limits.rapid if rapid else min(segment.feed / margin, limits.feed)
    kind = getattr(segment, "kind", None)
    if kind == "line":
        length = segment.length
        direction = (segment.end - segment.start) / length if length > 0 and \
            not segment.pure_rotary else np.zeros(3)
        return _line_caps(feed, direction, rapid, limits)
    if kind == "arc":
        return _arc_caps(feed, segment, limits)
    return _other_curve_caps(feed, segment, limits)
