"""Feed, acceleration and jerk caps for one segment from its geometry.

What lives here: ``path_caps``, which turns the machine's path limits into the limits
the tangential profile of one segment may use, so that the tool's *resultant*
acceleration and jerk (tangential and normal together) stay within the machine's.
What does not: the profile itself, or how blocks meet.

Derivation (Frenet frame T, N, B of a curve with constant curvature k and torsion t,
path feed v, tangential acceleration a and jerk j)::

    acceleration = a T + k v^2 N
    jerk         = (j - k^2 v^3) T + 3 k v a N + k t v^3 B

so with v <= vc, |a| <= At and |j| <= Jt everywhere on the segment

    |acceleration|^2 <= At^2 + k^2 vc^4
    |jerk|^2         <= (Jt + k^2 vc^3)^2 + 9 k^2 vc^2 At^2 + k^2 t^2 vc^6

The cap vc is the highest feed (up to the programmed one) at which the tangential
profile still keeps at least half the machine's acceleration and half its jerk; At and
Jt are then what is left after the normal components at vc, which is the full limit on
straight lines and nearly so on gentle arcs. A helix has k = r / (r^2 + c^2) and
t = c / (r^2 + c^2) with c its rise per radian.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .limits import Limits

_TANGENTIAL_SHARE = 0.5


@dataclass(frozen=True)
class Caps:
    """Limits for the tangential profile of one segment (mm/s, mm/s^2, mm/s^3, mm/s^4)."""

    feed: float
    accel: float
    jerk: float
    snap: float


def _tangential(v: float, k: float, t: float, A: float, J: float) -> tuple[float, float]:
    """Tangential acceleration and jerk left at feed ``v`` (may be negative: infeasible)."""
    kv2 = k * v * v
    a_room = A * A - kv2 * kv2
    a_t = math.sqrt(a_room) if a_room > 0.0 else -1.0
    if k * v > 0.0:
        a_t = min(a_t, J * _TANGENTIAL_SHARE / (3.0 * k * v))
    j_room = J * J - (3.0 * k * v * max(a_t, 0.0)) ** 2 - (k * t * v ** 3) ** 2
    j_t = (math.sqrt(j_room) if j_room > 0.0 else -1.0) - k * k * v ** 3
    return a_t, j_t


def path_caps(feed: float, curvature: float, torsion: float, limits: Limits) -> Caps:
    """Caps for a segment programmed at ``feed`` (mm/s) with the given curvature (1/mm).

    Straight segments (``curvature == 0``) get the machine limits unchanged.
    """
    A, J = limits.accel, limits.jerk
    k, t = curvature, torsion
    if k <= 0.0:
        return Caps(feed, A, J, limits.snap)

    def admissible(v: float) -> bool:
        a_t, j_t = _tangential(v, k, t, A, J)
        return a_t >= _TANGENTIAL_SHARE * A and j_t >= _TANGENTIAL_SHARE * J

    if admissible(feed):
        vc = feed
    else:
        lo, hi = 0.0, feed
        # The conditions are monotone in v: bisect to a relative width of 1e-12.
        while hi - lo > 1e-12 * hi:
            mid = 0.5 * (lo + hi)
            if admissible(mid):
                lo = mid
            else:
                hi = mid
        vc = lo
    a_t, j_t = _tangential(vc, k, t, A, J)
    return Caps(vc, a_t, j_t, limits.snap)


def segment_caps(segment, limits: Limits) -> Caps:
    """Caps for a ``Line`` or ``Arc``: its programmed feed (or the rapid rate for G0),
    clamped to the machine's highest feed, then capped by its curvature."""
    if getattr(segment, "rapid", False):
        feed = limits.rapid
    else:
        feed = min(segment.feed, limits.feed)
    return path_caps(feed, segment.max_curvature, segment.torsion, limits)
