"""Machine limits along the path.

What lives here: the ``Limits`` record (path feed, acceleration, jerk and snap limits,
rapid rate) and the embedded defaults used when no machine file or option is given.
What does not: per-segment caps from curvature (``caps``) or profile math.

All values are in mm and s: mm/s, mm/s^2, mm/s^3, mm/s^4.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

FAMILIES = ("smooth", "scurve", "trapezoid")


@dataclass(frozen=True)
class Limits:
    """Path limits of a machine.

    Attributes
    ----------
    feed : float
        Highest path feed for feed moves, mm/s (programmed F above it is clamped).
    accel, jerk, snap : float
        Highest path acceleration (mm/s^2), jerk (mm/s^3) and snap (mm/s^4).
        ``snap`` is used by the ``smooth`` family only, ``jerk`` by ``smooth`` and
        ``scurve``.
    rapid : float
        Feed of G0 moves, mm/s.
    """

    feed: float = 10000.0 / 60.0
    accel: float = 1000.0
    jerk: float = 30000.0
    snap: float = 1.0e6
    rapid: float = 15000.0 / 60.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (value > 0.0 and value < float("inf")):
                raise ValueError(f"limit '{f.name}' must be a positive finite number, got {value!r}")

    def with_overrides(self, **values: float | None) -> "Limits":
        """A copy with the given limits replaced (``None`` keeps the current value)."""
        return replace(self, **{k: v for k, v in values.items() if v is not None})


DEFAULT_LIMITS = Limits()
DEFAULT_PERIOD = 0.001
