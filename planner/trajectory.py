"""From segments to a timed trajectory, and from the trajectory to sampled setpoints.

What lives here: ``plan`` (one ``Block`` per moving segment or dwell, each with its
profile and start time) and ``sample`` (the setpoints on the uniform grid
``t = k * period``, produced in chunks so that long programs stream in bounded memory).
What does not: the profile math (``profile`` and the family modules), the per-segment
caps (``caps``) or any file format.

Blocks run rest to rest: every block starts and ends at zero feed, acceleration and
jerk, as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Iterator

import numpy as np

from gcode.segments import Arc, Dwell, Line

from . import plan_profile
from .caps import Caps, segment_caps
from .limits import Limits
from .samples import Samples

# Moves shorter than this (mm) carry no motion and are dropped from the plan.
MIN_LENGTH = 1e-9


@dataclass
class Block:
    """One timed piece of the program.

    ``profile`` is None for a dwell. ``start`` is the block's start time (s).
    """

    segment: Line | Arc | Dwell
    profile: object | None
    caps: Caps | None
    start: float
    duration: float

    @property
    def line(self) -> int:
        return self.segment.line


@dataclass
class Plan:
    """A planned program: its blocks in order, and summary figures."""

    blocks: list[Block]
    family: str
    limits: Limits
    final_position: np.ndarray
    duration: float = 0.0
    peak_feed: float = 0.0
    cases: dict[str, int] = field(default_factory=dict)


def plan(segments: Iterable[Line | Arc | Dwell], limits: Limits, family: str = "smooth") -> Plan:
    """Time every segment with a rest-to-rest profile of ``family``."""
    blocks: list[Block] = []
    cases: dict[str, int] = {}
    t = 0.0
    peak = 0.0
    position = np.zeros(3)
    for seg in segments:
        if isinstance(seg, Dwell):
            blocks.append(Block(seg, None, None, t, seg.seconds))
            t += seg.seconds
            position = seg.position
            continue
        length = seg.length
        if length < MIN_LENGTH:
            continue
        caps = segment_caps(seg, limits)
        profile = plan_profile(family, length, 0.0, 0.0, caps.feed, caps.accel, caps.jerk, caps.snap)
        blocks.append(Block(seg, profile, caps, t, profile.duration))
        cases[profile.case] = cases.get(profile.case, 0) + 1
        t += profile.duration
        peak = max(peak, profile.peak_feed)
        position = seg.end
    return Plan(blocks, family, limits, np.array(position, dtype=float), t, peak, cases)


def _grid_index(t: float, period: float) -> int:
    """Smallest k with k * period >= t, treating values within 1e-9 periods as equal."""
    x = t / period
    k = math.ceil(x)
    if k - x > 1.0 - 1e-9:
        k -= 1
    return k


def sample(plan: Plan, period: float, chunk_rows: int = 262_144) -> Iterator[Samples]:
    """Setpoints of ``plan`` at ``t = k * period``, k = 0, 1, ..., in chunks.

    Each block owns the grid points in [start, start + duration). One last row at the
    first grid point at or after the end of the program holds the final position
    exactly, at rest.
    """
    if not period > 0.0:
        raise ValueError("period must be positive")
    pending: list[Samples] = []
    rows = 0
    for block in plan.blocks:
        k0 = _grid_index(block.start, period)
        k1 = _grid_index(block.start + block.duration, period)
        for lo in range(k0, k1, chunk_rows):
            hi = min(k1, lo + chunk_rows)
            pending.append(_sample_block(block, np.arange(lo, hi), period))
            rows += hi - lo
            if rows >= chunk_rows:
                yield Samples.concat(pending)
                pending, rows = [], 0
    k_end = _grid_index(plan.duration, period)
    last_line = plan.blocks[-1].line if plan.blocks else 0
    pending.append(_at_rest(np.array([k_end]), period, plan.final_position, last_line))
    yield Samples.concat(pending)


def _sample_block(block: Block, k: np.ndarray, period: float) -> Samples:
    t = k * period
    seg = block.segment
    if block.profile is None:
        return _at_rest(k, period, seg.position, seg.line)
    tau = np.clip(t - block.start, 0.0, block.duration)
    s, v, a, j, snap = block.profile.evaluate(tau)
    s = np.clip(s, 0.0, seg.length)
    line = np.full(len(k), seg.line, dtype=np.int64)
    return Samples(t, seg.point(s), v, a, j, snap, line)


def _at_rest(k: np.ndarray, period: float, position: np.ndarray, line: int) -> Samples:
    n = len(k)
    zeros = np.zeros(n)
    pos = np.broadcast_to(np.asarray(position, dtype=float), (n, 3)).copy()
    return Samples(k * period, pos, zeros, zeros.copy(), zeros.copy(), zeros.copy(),
                   np.full(n, line, dtype=np.int64))
