"""Sampled setpoints: the planner's output on a uniform time grid.

What lives here: the ``Samples`` record that the sampler fills and the writers (CSV,
Parquet, rerun) read. What does not: planning, formatting or file I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Samples:
    """Setpoints at ``t = k * period``, k = 0 .. n-1.

    Attributes
    ----------
    t : (n,) float, s
    position : (n, 3) float, mm (columns x, y, z)
    feed, accel, jerk, snap : (n,) float
        Path-tangential values in mm/s, mm/s^2, mm/s^3, mm/s^4, evaluated analytically
        from the profile.
    line : (n,) int
        Source line of the block being executed at each sample.
    """

    t: np.ndarray
    position: np.ndarray
    feed: np.ndarray
    accel: np.ndarray
    jerk: np.ndarray
    snap: np.ndarray
    line: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    @classmethod
    def concat(cls, parts: list["Samples"]) -> "Samples":
        """One record holding the rows of ``parts`` in order."""
        if len(parts) == 1:
            return parts[0]
        return cls(*(np.concatenate([getattr(p, name) for p in parts])
                     for name in ("t", "position", "feed", "accel", "jerk", "snap", "line")))
