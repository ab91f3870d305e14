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
    rotary : (n, 3) float or None
        Positions of the rotary axes A, B, C in degrees, when they were asked for
        (``trajectory.sample_blocks(..., rotary=...)``). During a pure-rotary move the
        tangential values are per second along the rotary distance (deg/s, ...).
    extrude : (n,) float or None
        Position of the extruder axis E in mm, when it was asked for
        (``trajectory.sample_blocks(..., extrude=...)``); during a move of E alone the
        tangential values are E's (mm/s, ...).
    """

    t: np.ndarray
    position: np.ndarray
    feed: np.ndarray
    accel: np.ndarray
    jerk: np.ndarray
    snap: np.ndarray
    line: np.ndarray
    rotary: np.ndarray | None = None
    extrude: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)

    @property
    def last_line(self) -> int:
        """The source line of the last row (as ``PackedSamples.last_line`` says it)."""
        return int(self.line[-1])

    def rows(self, lo: int, hi: int) -> "Samples":
        """Rows ``lo`` to ``hi`` (views of this record's arrays)."""
        cut = slice(lo, hi)
        return Samples(self.t[cut], self.position[cut], self.feed[cut], self.accel[cut],
                       self.jerk[cut], self.snap[cut], self.line[cut],
                       None if self.rotary is None else self.rotary[cut],
                       None if self.extrude is None else self.extrude[cut])

    @classmethod
    def concat(cls, parts: list["Samples"]) -> "Samples":
        """One record holding the rows of ``parts`` in order."""
        if len(parts) == 1:
            return parts[0]
        rotary = None
        if any(p.rotary is not None for p in parts):
            rotary = np.concatenate([p.rotary if p.rotary is not None else
                                     np.full((len(p), 3), np.nan) for p in parts])
        extrude = None
        if any(p.extrude is not None for p in parts):
            extrude = np.concatenate([p.extrude if p.extrude is not None else
                                      np.full(len(p), np.nan) for p in parts])
        return cls(*(np.concatenate([getattr(p, name) for p in parts])
                     for name in ("t", "position", "feed", "accel", "jerk", "snap", "line")),
                   rotary, extrude)
