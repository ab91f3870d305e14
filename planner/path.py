"""Runs: consecutive segments that one profile drives as a single path.

What lives here: ``Run``, a chain of ``Line`` and ``Arc`` segments with their cumulative
arc length, evaluated in bulk (positions and source lines at arrays of arc length).
What does not: deciding which segments form a run (``lookahead``) or time.

A run exists so that a chain of collinear or tangent segments with the same limits
(a line cut into 0.002 mm pieces, consecutive helix turns) is one feed profile: the
profile family keeps acceleration and jerk zero at profile boundaries, so planning each
piece on its own would make the chain far slower than the one move it draws.
"""

from __future__ import annotations

import numpy as np

from gcode.segments import Arc, Line


class Run:
    """Segments ``segments`` (non-empty, each of positive length) joined end to start.

    ``ends[i]`` is the arc length (mm) from the start of the run to the end of segment i;
    ``length`` equals ``ends[-1]``.
    """

    __slots__ = ("segments", "length", "_ends", "_starts", "_dirs", "_lines", "_only_lines")

    def __init__(self, segments: list[Line | Arc]):
        self.segments = segments
        # the sum in order, as ``np.cumsum`` adds (``ends`` is built on first use: the
        # lookahead's trial runs never sample)
        length = 0.0
        for seg in segments:
            length += seg.length
        self.length = float(length)
        self._ends = self._lines = self._only_lines = self._starts = self._dirs = None

    @property
    def ends(self) -> np.ndarray:
        if self._ends is None:
            self._ends = np.cumsum([seg.length for seg in self.segments])
        return self._ends

    @property
    def _all_lines(self) -> bool:
        if self._only_lines is None:
            self._only_lines = all(isinstance(seg, Line) for seg in self.segments)
        return self._only_lines

    @property
    def start(self) -> np.ndarray:
        return self.segments[0].start

    @property
    def end(self) -> np.ndarray:
        return self.segments[-1].end

    @property
    def first(self) -> Line | Arc:
        return self.segments[0]

    @property
    def last(self) -> Line | Arc:
        return self.segments[-1]

    def _index(self, s: np.ndarray) -> np.ndarray:
        idx = np.searchsorted(self.ends, s, side="right")
        return np.minimum(idx, len(self.segments) - 1)

    def point(self, s: np.ndarray) -> np.ndarray:
        """Positions, shape (n, 3), at run arc lengths ``s`` (shape (n,), mm).

        ``s = length`` gives the last segment's end exactly.
        """
        s = np.asarray(s, dtype=float)
        if len(self.segments) == 1:
            return self.segments[0].point(s)
        idx = self._index(s)
        local = s - np.concatenate(([0.0], self.ends[:-1]))[idx]
        if self._all_lines:
            if self._starts is None:
                self._starts = np.array([seg.start for seg in self.segments])
                ends = np.array([seg.end for seg in self.segments])
                lengths = np.diff(np.concatenate(([0.0], self.ends)))
                self._dirs = (ends - self._starts) / lengths[:, None]
            out = self._starts[idx] + self._dirs[idx] * local[:, None]
            at_end = s >= self.length
            if np.any(at_end):
                out[at_end] = self.end
            return out
        out = np.empty(s.shape + (3,))
        for i in np.unique(idx):
            mask = idx == i
            seg = self.segments[i]
            out[mask] = seg.point(np.clip(local[mask], 0.0, seg.length))
        return out

    def lines(self, s: np.ndarray) -> np.ndarray:
        """Source line of the segment at each arc length ``s``."""
        if len(self.segments) == 1:
            return np.full(np.shape(s), self.segments[0].line, dtype=np.int64)
        if self._lines is None:
            self._lines = np.array([seg.line for seg in self.segments], dtype=np.int64)
        return self._lines[self._index(np.asarray(s, dtype=float))]
