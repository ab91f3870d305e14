"""From segments to a timed trajectory, and from the trajectory to sampled setpoints.

What lives here: ``plan`` (one ``Block`` per moving segment or dwell, each with its
profile and start time) and ``sample`` (the setpoints on the uniform grid
``t = k * period``, produced in chunks so that long programs stream in bounded memory).
What does not: the profile math (``profile`` and the family modules), the per-segment
caps (``caps``) or any file format.

Consecutive blocks share their feed through the junctions the lookahead allows; every
profile boundary has zero acceleration and jerk, as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Iterator

import numpy as np

from gcode.segments import Arc, Dwell, Line

from . import plan_profile
from .blend import DEFAULT_BLEND_TOL
from .caps import Caps
from .limits import DEFAULT_CHORD_TOL, DEFAULT_PERIOD, Limits
from .lookahead import lookahead
from .path import Run
from .rotary import run_rotary, run_rotary_end
from .samples import Samples

@dataclass
class Block:
    """One timed piece of the program: a run of segments under one profile, or a dwell.

    ``profile`` is None for a dwell. ``start`` is the block's start time (s); ``v0`` and
    ``v1`` its boundary feeds (mm/s).
    """

    segments: list
    profile: object | None
    caps: Caps | None
    start: float
    duration: float
    path: Run | None = None
    v0: float = 0.0
    v1: float = 0.0

    @property
    def segment(self):
        """The block's first segment (its only one unless a run merged several)."""
        return self.segments[0]

    @property
    def line(self) -> int:
        return self.segments[0].line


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


def plan_blocks(segments: Iterable[Line | Arc | Dwell], limits: Limits, family: str = "smooth",
                *, period: float = DEFAULT_PERIOD, exact_stop: bool = False,
                blend: bool = True, blend_tol: float = DEFAULT_BLEND_TOL,
                chord_tol: float = DEFAULT_CHORD_TOL) -> Iterator[Block]:
    """Stream the timed blocks of ``segments``: corner blending and lookahead, then one
    profile per run (see ``planner.lookahead.lookahead`` for the options)."""
    t = 0.0
    for unit, v0, v1 in lookahead(segments, limits, family, period, exact_stop, blend,
                                  blend_tol, chord_tol):
        if unit.dwell is not None:
            yield Block([unit.dwell], None, None, t, unit.dwell.seconds)
            t += unit.dwell.seconds
            continue
        c = unit.caps
        profile = plan_profile(family, unit.length, v0, v1, c.feed, c.accel, c.jerk, c.snap)
        yield Block(unit.run.segments, profile, c, t, profile.duration, unit.run, v0, v1)
        t += profile.duration


@dataclass
class Summary:
    """Figures gathered while blocks stream past (see ``Summary.add``)."""

    blocks: int = 0
    moves: int = 0
    duration: float = 0.0
    peak_feed: float = 0.0
    cases: dict[str, int] = field(default_factory=dict)
    final_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    last_line: int = 0

    def add(self, block: Block) -> None:
        self.blocks += 1
        self.duration = block.start + block.duration
        self.last_line = block.line
        if block.profile is None:
            self.final_position = block.segment.position
            return
        self.moves += 1
        self.cases[block.profile.case] = self.cases.get(block.profile.case, 0) + 1
        self.peak_feed = max(self.peak_feed, block.profile.peak_feed)
        self.final_position = block.path.end


def plan(segments: Iterable[Line | Arc | Dwell], limits: Limits, family: str = "smooth",
         *, period: float = DEFAULT_PERIOD, exact_stop: bool = False, blend: bool = True,
         blend_tol: float = DEFAULT_BLEND_TOL, chord_tol: float = DEFAULT_CHORD_TOL) -> Plan:
    """Plan every segment and keep the blocks; see ``plan_blocks``. ``period`` is the
    interpolation period the junction limits assume (s); ``exact_stop`` stops at every
    segment end. For long programs stream with ``plan_blocks`` and ``sample_blocks``."""
    summary = Summary()
    blocks: list[Block] = []
    for block in plan_blocks(segments, limits, family, period=period, exact_stop=exact_stop,
                             blend=blend, blend_tol=blend_tol, chord_tol=chord_tol):
        blocks.append(block)
        summary.add(block)
    return Plan(blocks, family, limits, np.array(summary.final_position, dtype=float),
                summary.duration, summary.peak_feed, summary.cases)


def _grid_index(t: float, period: float) -> int:
    """Smallest k with k * period >= t, treating values within 1e-9 periods as equal."""
    x = t / period
    k = math.ceil(x)
    if k - x > 1.0 - 1e-9:
        k -= 1
    return k


def sample(plan: Plan, period: float, chunk_rows: int = 262_144,
           rotary: np.ndarray | None = None) -> Iterator[Samples]:
    """Setpoints of a kept ``plan``; see ``sample_blocks``."""
    return sample_blocks(plan.blocks, period, chunk_rows, rotary=rotary)


def sample_blocks(blocks: Iterable[Block], period: float, chunk_rows: int = 262_144,
                  summary: Summary | None = None,
                  rotary: np.ndarray | None = None) -> Iterator[Samples]:
    """Setpoints of ``blocks`` at ``t = k * period``, k = 0, 1, ..., in chunks of about
    ``chunk_rows`` rows, consuming the blocks lazily (memory stays bounded).

    Each block owns the grid points in [start, start + duration). One last row at the
    first grid point at or after the end of the program holds the final position
    exactly, at rest. ``summary``, if given, is filled in as the blocks pass.
    ``rotary``, if given, is where the rotary axes A, B, C start (degrees, (3,)): every
    chunk then carries their positions too (``planner.rotary``).
    """
    if not period > 0.0:
        raise ValueError("period must be positive")
    summary = Summary() if summary is None else summary
    pending: list[Samples] = []
    rows = 0
    hold = None if rotary is None else np.asarray(rotary, dtype=float)
    for block in blocks:
        summary.add(block)
        k0 = _grid_index(block.start, period)
        k1 = _grid_index(block.start + block.duration, period)
        for lo in range(k0, k1, chunk_rows):
            hi = min(k1, lo + chunk_rows)
            pending.append(_sample_block(block, np.arange(lo, hi), period))
            if hold is not None:
                pending[-1].rotary = _rotary_of(block, np.arange(lo, hi), period, hold)
            rows += hi - lo
            if rows >= chunk_rows:
                yield Samples.concat(pending)
                pending, rows = [], 0
        if hold is not None and block.path is not None:
            hold = run_rotary_end(block.path, hold)
    k_end = _grid_index(summary.duration, period)
    pending.append(_at_rest(np.array([k_end]), period, summary.final_position,
                            summary.last_line))
    if hold is not None:
        pending[-1].rotary = hold[None, :].copy()
    yield Samples.concat(pending)


def _sample_block(block: Block, k: np.ndarray, period: float) -> Samples:
    t = k * period
    if block.profile is None:
        return _at_rest(k, period, block.segment.position, block.line)
    # Time into the block from small integer offsets: t - start would carry the rounding
    # of t (about 1e-16 t) into every sample, noise the axes' jerk would show late in a
    # long program.
    k0 = int(k[0])
    offset = k0 * period - block.start
    tau = np.clip((k - k0) * period + offset, 0.0, block.duration)
    s, v, a, j, snap = block.profile.evaluate(tau)
    s = np.clip(s, 0.0, block.path.length)
    return Samples(t, block.path.point(s), v, a, j, snap, block.path.lines(s))


def _rotary_of(block: Block, k: np.ndarray, period: float, hold: np.ndarray) -> np.ndarray:
    """Positions of the rotary axes, (n, 3) degrees, at grid points ``k`` of ``block``
    (the same times as ``_sample_block``); ``hold`` is where they are when it starts."""
    if block.profile is None or block.path is None:
        return np.broadcast_to(hold, (len(k), 3)).copy()
    k0 = int(k[0])
    tau = np.clip((k - k0) * period + (k0 * period - block.start), 0.0, block.duration)
    s = np.clip(block.profile.evaluate(tau)[0], 0.0, block.path.length)
    return run_rotary(block.path, s, hold)


def _at_rest(k: np.ndarray, period: float, position: np.ndarray, line: int) -> Samples:
    n = len(k)
    zeros = np.zeros(n)
    pos = np.broadcast_to(np.asarray(position, dtype=float), (n, 3)).copy()
    return Samples(k * period, pos, zeros, zeros.copy(), zeros.copy(), zeros.copy(),
                   np.full(n, line, dtype=np.int64))
