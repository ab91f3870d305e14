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

from . import _kept, plan_profile
from .arcfit import ArcFit
from .blend import DEFAULT_BLEND_TOL, ArcPiece, Blend, hermite_inverse
from .caps import Caps
from .kernel import kernel
from .limits import DEFAULT_CHORD_TOL, DEFAULT_PERIOD, Limits
from .lookahead import lookahead
from .path import Run
from .rotary import run_extrude, run_extrude_end, run_rotary, run_rotary_end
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
                chord_tol: float = DEFAULT_CHORD_TOL, prepared: bool = False) -> Iterator[Block]:
    """Stream the timed blocks of ``segments``: corner blending and lookahead, then one
    profile per run (see ``planner.lookahead.lookahead`` for the options; ``prepared``:
    ``segments`` come from ``planner.lookahead.prepare``)."""
    t = 0.0
    for unit, v0, v1 in lookahead(segments, limits, family, period, exact_stop, blend,
                                  blend_tol, chord_tol, prepared):
        if unit.dwell is not None:
            yield Block([unit.dwell], None, None, t, unit.dwell.seconds)
            t += unit.dwell.seconds
            continue
        c = unit.caps
        profile = _profile(family, unit.length, v0, v1, c)
        duration = profile.duration
        yield Block(unit.run.segments, profile, c, t, duration, unit.run, v0, v1)
        t += duration


# Profiles by their arguments: blocks of one length between the same feeds repeat (a
# pattern cut again and again: four blocks in five of tiger.nc stopped at every end). A
# ``Profile`` is immutable, so a repeat may be the very same object. About 10 MB.
_profile = _kept(plan_profile, 8192)
_PROFILES = _profile.memo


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


#: Rows evaluated together by the sampler: enough that the per-call overhead of numpy
#: vanishes, few enough that its temporaries stay a few megabytes.
_BATCH_ROWS = 32_768


def sample(plan: Plan, period: float, chunk_rows: int = 262_144,
           rotary: np.ndarray | None = None,
           extrude: float | None = None) -> Iterator[Samples]:
    """Setpoints of a kept ``plan``; see ``sample_blocks``."""
    return sample_blocks(plan.blocks, period, chunk_rows, rotary=rotary, extrude=extrude)


def sample_blocks(blocks: Iterable[Block], period: float, chunk_rows: int = 262_144,
                  summary: Summary | None = None,
                  rotary: np.ndarray | None = None,
                  extrude: float | None = None,
                  packed: bool = False) -> Iterator[Samples | PackedSamples]:
    """Setpoints of ``blocks`` at ``t = k * period``, k = 0, 1, ..., in chunks of about
    ``chunk_rows`` rows, consuming the blocks lazily (memory stays bounded).

    Each block owns the grid points in [start, start + duration). One last row at the
    first grid point at or after the end of the program holds the final position
    exactly, at rest. ``summary``, if given, is filled in as the blocks pass.

    The blocks of a chunk are evaluated together (``_sample_pieces``): CAM blocks hold a
    few dozen rows each, so per-block numpy calls would set the rate. ``rotary``, if
    given, is where the rotary axes A, B, C start (degrees, (3,)): every chunk then
    carries their positions too (``planner.rotary``); ``extrude``, if given, is where the
    extruder axis E starts (mm), and every chunk carries E.

    ``packed``: a chunk the compiled sampler makes whole (without rotary axes or E) comes
    as ``PackedSamples``, its rows still to be made (``PackedSamples.sample``), so that
    another process can make them.
    """
    if not period > 0.0:
        raise ValueError("period must be positive")
    summary = Summary() if summary is None else summary
    pending: list[tuple[Block, int, int]] = []
    rows = 0
    hold = None if rotary is None else np.asarray(rotary, dtype=float)
    turns: list[np.ndarray] = []  # the rotary positions of the pending pieces
    hold_e = None if extrude is None else float(extrude)
    pushes: list[np.ndarray] = []  # E of the pending pieces

    def chunk() -> Samples | PackedSamples:
        if packed and hold is None and hold_e is None:
            later = PackedSamples.of(pending, period)
            if later is not None:
                return later
        out = _sample_pieces(pending, period)
        if hold is not None:
            out.rotary = np.concatenate(turns)
        if hold_e is not None:
            out.extrude = np.concatenate(pushes)
        return out

    for block in blocks:
        summary.add(block)
        k0 = _grid_index(block.start, period)
        k1 = _grid_index(block.start + block.duration, period)
        for lo in range(k0, k1, chunk_rows):
            hi = min(k1, lo + chunk_rows)
            pending.append((block, lo, hi))
            if hold is not None:
                turns.append(_rotary_of(block, np.arange(lo, hi), period, hold))
            if hold_e is not None:
                pushes.append(_axis_of(block, np.arange(lo, hi), period, hold_e, run_extrude))
            rows += hi - lo
            if rows >= chunk_rows:
                yield chunk()
                pending, rows, turns, pushes = [], 0, [], []
        if hold is not None and block.path is not None:
            hold = run_rotary_end(block.path, hold)
        if hold_e is not None and block.path is not None:
            hold_e = run_extrude_end(block.path, hold_e)
    k_end = _grid_index(summary.duration, period)
    end = _at_rest(np.array([k_end]), period, summary.final_position, summary.last_line)
    if hold is not None:
        end.rotary = hold[None, :].copy()
    if hold_e is not None:
        end.extrude = np.array([hold_e])
    if not pending:
        yield end
        return
    last = chunk()
    if isinstance(last, PackedSamples):  # the end row after its rows, in the same chunk
        last.tail, last.last_line = end, end.last_line
        yield last
    else:
        yield Samples.concat([last, end])


@dataclass
class PackedSamples:
    """A chunk's rows still to be made: the compiled kernel's ``pack_pieces`` of its
    pieces (floats, no Python object, under a fifth of the rows' bytes), which ``sample``
    makes into the very ``Samples`` ``_sample_pieces`` makes of them. ``jounce plan``
    hands these to its writer process, which makes the rows on the other core.
    ``last_line``: the source line of the chunk's last segment; ``tail``: rows made
    already that follow (the program's end row)."""

    packed: bytes
    rows: int
    period: float
    last_line: int
    tail: Samples | None = None

    def __len__(self) -> int:
        return self.rows + (0 if self.tail is None else len(self.tail))

    @classmethod
    def of(cls, pieces: list[tuple[Block, int, int]], period: float) -> PackedSamples | None:
        """The pieces packed, or None where the kernel is not there or would leave any of
        them to ``_fill``."""
        if kernel is None or not pieces:
            return None
        got = kernel.pack_pieces(pieces, Line, Blend, _ARC_TYPES)
        if got is None:
            return None
        return cls(got[0], got[1], period, pieces[-1][0].segments[-1].line)

    def sample(self) -> Samples:
        n = self.rows
        out = Samples(np.empty(n), np.empty((n, 3)), np.empty(n), np.empty(n), np.empty(n),
                      np.empty(n), np.empty(n, dtype=np.int64))
        kernel.sample_packed(self.packed, self.period, out.t, out.position, out.feed,
                             out.accel, out.jerk, out.snap, out.line)
        return out if self.tail is None else Samples.concat([out, self.tail])


def _rotary_of(block: Block, k: np.ndarray, period: float, hold: np.ndarray) -> np.ndarray:
    """Positions of the rotary axes, (n, 3) degrees, at grid points ``k`` of ``block``
    (the same times as the sampler's); ``hold`` is where they are when it starts."""
    return _axis_of(block, k, period, hold, run_rotary)


def _axis_of(block: Block, k: np.ndarray, period: float, hold, along) -> np.ndarray:
    """Positions of auxiliary axes at grid points ``k`` of ``block`` (the same times as
    the sampler's): ``along(run, s, hold)`` at the path parameters there (``hold`` where
    they are when it starts, (3,) for A, B, C, a float for E)."""
    if block.profile is None or block.path is None:
        return np.broadcast_to(hold, (len(k),) + np.shape(hold)).copy()
    k0 = int(k[0])
    tau = np.clip((k - k0) * period + (k0 * period - block.start), 0.0, block.duration)
    s = np.clip(block.profile.evaluate(tau)[0], 0.0, block.path.length)
    return along(block.path, s, hold)


def _sample_pieces(pieces: list[tuple[Block, int, int]], period: float) -> Samples:
    """The rows ``lo <= k < hi`` of every ``(block, lo, hi)`` in ``pieces``, in order.

    Computes, row for row, the same floating-point operations as ``Profile.evaluate`` and
    the path's ``point`` on each piece alone (so the values are identical; the tests keep
    that per-block sampler as the reference), but as a few numpy calls over many rows:
    the profiles are stacked into one array per order, and the positions of single-line
    and single-blend blocks are computed together. Other paths (arcs, runs of several
    segments) are evaluated per block through their ``point``. The pieces go through in
    batches of about ``_BATCH_ROWS`` rows, which bounds the temporaries.

    The compiled kernel's ``sample_pieces``, where it is there, makes the rows of the
    blocks along lines, arcs and blends, one row after another with ``_fill``'s
    operations (the same floats); ``_fill`` then makes the rest together (dwells, NURBS
    pieces), which go into their rows.
    """
    if kernel is None:
        return _sample_pieces_numpy(pieces, period)
    n = sum(hi - lo for _, lo, hi in pieces)
    out = Samples(np.empty(n), np.empty((n, 3)), np.empty(n), np.empty(n), np.empty(n),
                  np.empty(n), np.empty(n, dtype=np.int64))
    done = np.zeros(len(pieces), dtype=np.int64)
    kernel.sample_pieces(pieces, period, Line, Blend, _ARC_TYPES, out.t, out.position,
                         out.feed, out.accel, out.jerk, out.snap, out.line, done)
    if done.all():
        return out
    left = np.flatnonzero(done == 0)
    rows = _rows_of(left, *_row_bounds(pieces))
    rest = _sample_pieces_numpy([pieces[i] for i in left.tolist()], period)
    for name in ("t", "position", "feed", "accel", "jerk", "snap", "line"):
        getattr(out, name)[rows] = getattr(rest, name)
    return out


# The arc classes whose ``point`` is ``Arc.point`` (the compiled sampler's arcs).
_ARC_TYPES = (Arc, ArcFit, ArcPiece)


def _sample_pieces_numpy(pieces: list[tuple[Block, int, int]], period: float) -> Samples:
    """``_sample_pieces`` without the compiled sampler."""
    n = sum(hi - lo for _, lo, hi in pieces)
    out = Samples(np.empty(n), np.empty((n, 3)), np.zeros(n), np.zeros(n), np.zeros(n),
                  np.zeros(n), np.empty(n, dtype=np.int64))
    _fill_batches(out, pieces, period)
    return out


def _fill_batches(out: Samples, pieces, period: float) -> None:
    """``_fill`` of ``pieces`` into ``out``, in batches of about ``_BATCH_ROWS`` rows."""
    at = first = rows = 0
    for i, (_, lo, hi) in enumerate(pieces):
        rows += hi - lo
        if rows >= _BATCH_ROWS or i == len(pieces) - 1:
            end = at + rows
            _fill(pieces[first:i + 1], period, out.t[at:end], out.position[at:end],
                  out.feed[at:end], out.accel[at:end], out.jerk[at:end], out.snap[at:end],
                  out.line[at:end])
            at, first, rows = end, i + 1, 0


def _fill(pieces, period, t, position, feed, accel, jerk, snap, line) -> None:
    """``_sample_pieces`` of a batch, into the given row slices (feed .. snap zeroed)."""
    nb = len(pieces)
    counts, bounds = _row_bounds(pieces)
    n = len(t)
    firsts = np.fromiter((lo for _, lo, _ in pieces), dtype=np.int64, count=nb)
    # which piece each row belongs to, and the row's grid index k
    row_piece = np.repeat(np.arange(nb), counts)
    local = np.arange(n, dtype=np.int64) - bounds[:-1][row_piece]
    np.multiply(firsts[row_piece] + local, period, out=t)

    by_order: dict[int, list[int]] = {}
    for i, (block, _, _) in enumerate(pieces):
        if block.profile is None:
            a, b = bounds[i], bounds[i + 1]
            position[a:b] = block.segment.position
            line[a:b] = block.line
        else:
            by_order.setdefault(block.profile.order, []).append(i)
    for order, members in by_order.items():
        idx = np.array(members, dtype=np.int64)
        rows = _rows_of(idx, counts, bounds)
        which = np.repeat(np.arange(len(idx)), counts[idx])
        blocks = [pieces[i][0] for i in members]
        data = np.stack([b.profile.data for b in blocks])
        durations = np.array([b.duration for b in blocks])
        offsets = firsts[idx] * period - np.array([b.start for b in blocks])
        # Time into the block from small integer offsets: t - start would carry the
        # rounding of t (about 1e-16 t) into every sample, noise the axes' jerk would
        # show late in a long program.
        tau = np.clip(local[rows] * period + offsets[which], 0.0, durations[which])
        s, v, a, j, d = _evaluate_stacked(data, order, which, tau)
        lengths = np.array([b.path.length for b in blocks])
        s = np.clip(s, 0.0, lengths[which])
        # The path speed is never negative; the last decimals of a profile's polynomial
        # near its end can make it -1e-14 mm/s.
        feed[rows], accel[rows], jerk[rows], snap[rows] = np.maximum(v, 0.0), a, j, d
        _positions(blocks, which, rows, s, counts[idx], position, line)


def _row_bounds(pieces) -> tuple[np.ndarray, np.ndarray]:
    """Each ``(block, lo, hi)``'s row count, and where each one's rows start among all of
    theirs (one more entry: the total)."""
    counts = np.fromiter((hi - lo for _, lo, hi in pieces), dtype=np.int64, count=len(pieces))
    bounds = np.zeros(len(pieces) + 1, dtype=np.int64)
    np.cumsum(counts, out=bounds[1:])
    return counts, bounds


def _rows_of(idx: np.ndarray, counts: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """The row numbers of the pieces ``idx`` (ascending), concatenated."""
    c = counts[idx]
    starts = np.repeat(bounds[idx] - np.concatenate(([0], np.cumsum(c)[:-1])), c)
    return np.arange(int(c.sum()), dtype=np.int64) + starts


def _count_at_most(values: np.ndarray, base: np.ndarray, size, x: np.ndarray) -> np.ndarray:
    """For each row r, how many of ``values[base[r] : base[r] + size[r]]`` (non-decreasing;
    ``size`` an int or one per row, >= 1) are <= ``x[r]``: ``np.searchsorted(...,
    x[r], side="right")`` of each row's own table, by bisection over all rows at once (no
    (rows, size) array)."""
    lo = np.zeros(len(x), dtype=np.int64)
    hi = np.broadcast_to(np.asarray(size, dtype=np.int64), lo.shape).copy()
    last = hi - 1
    for _ in range(int(hi.max(initial=0)).bit_length()):
        mid = (lo + hi) >> 1
        below = values[base + np.minimum(mid, last)] <= x
        below &= mid < hi
        lo = np.where(below, mid + 1, lo)
        hi = np.where(below, hi, mid)
    return lo


def _evaluate_stacked(data: np.ndarray, order: int, which: np.ndarray, tau: np.ndarray):
    """``Profile.evaluate`` of the profiles ``data`` (one per row, stacked), row ``r`` of
    the result being profile ``which[r]`` at ``tau[r]``: the same operations, gathered."""
    n = (data.shape[1] - 6) // 7
    m = n + 1
    tq = np.clip(tau, 0.0, data[:, m - 1][which])
    values = data.ravel()
    # searchsorted(times[1:], t, side="right") per row: the number of phase ends <= t
    flat = which * data.shape[1]
    flat += _count_at_most(values, flat + 1, n, tq)
    dt = tq - values[flat]
    s0 = values[flat + m]
    v0 = values[flat + 2 * m]
    a0 = values[flat + 3 * m]
    if order == 1:
        s = s0 + dt * (v0 + dt * (0.5 * a0))
        v = v0 + dt * a0
        return s, v, a0, 0.0, 0.0
    j0 = values[flat + 4 * m]
    if order == 2:
        s = s0 + dt * (v0 + dt * (0.5 * a0 + dt * (j0 / 6.0)))
        v = v0 + dt * (a0 + dt * (0.5 * j0))
        a = a0 + dt * j0
        return s, v, a, j0, 0.0
    d = values[flat + 6 * n + 5]
    s = s0 + dt * (v0 + dt * (0.5 * a0 + dt * (j0 / 6.0 + dt * (d / 24.0))))
    v = v0 + dt * (a0 + dt * (0.5 * j0 + dt * (d / 6.0)))
    a = a0 + dt * (j0 + dt * (0.5 * d))
    j = j0 + dt * d
    return s, v, a, j, d


def _positions(blocks: list[Block], which: np.ndarray, rows: np.ndarray, s: np.ndarray,
               counts: np.ndarray, position: np.ndarray, line: np.ndarray) -> None:
    """Fill ``position`` and ``line`` at ``rows`` (block ``blocks[which[r]]`` at run arc
    length ``s[r]``).

    Paths made of lines and blends only are evaluated together, as ``Run.point`` and
    ``Run.lines`` evaluate each: every row is mapped to its segment and the arc length
    along it, then the lines' rows are interpolated at once as ``Line.point`` does (or,
    in a run of lines only, from the segment's start along its direction, as ``Run``
    does), and the blends' rows go through ``_blend_points``. Any other path (arcs,
    NURBS pieces) through its own ``point`` and ``lines``.
    """
    simple = np.fromiter((all(seg.__class__ is Line or seg.__class__ is Blend
                              for seg in b.path.segments) for b in blocks),
                         dtype=bool, count=len(blocks))
    if simple.any():
        _simple_positions([b.path for b, ok in zip(blocks, simple) if ok],
                          (np.cumsum(simple) - 1)[which[simple[which]]],
                          rows[simple[which]], s[simple[which]], position, line)
    if simple.all():
        return
    at = 0
    for b, c, ok in zip(blocks, counts.tolist(), simple.tolist()):
        if not ok:
            r = rows[at:at + c]
            position[r] = b.path.point(s[at:at + c])
            line[r] = b.path.lines(s[at:at + c])
        at += c


def _simple_positions(paths: list[Run], which: np.ndarray, rows: np.ndarray, s: np.ndarray,
                      position: np.ndarray, line: np.ndarray) -> None:
    """``_positions`` for runs of lines and blends; row r is ``paths[which[r]]`` at ``s[r]``
    (the rows of each path consecutive, in the order of the paths)."""
    segs = [seg for path in paths for seg in path.segments]
    nseg = np.fromiter((len(path.segments) for path in paths), dtype=np.int64, count=len(paths))
    base = np.zeros(len(paths), dtype=np.int64)
    np.cumsum(nseg[:-1], out=base[1:])
    ends = np.concatenate([path.ends for path in paths])
    before = np.concatenate([np.concatenate(([0.0], path.ends[:-1])) for path in paths])
    n_w = nseg[which]
    # Run._index: the segment holding s (the last one from its end on)
    idx = np.minimum(_count_at_most(ends, base[which], n_w, s), n_w - 1)
    g = base[which] + idx
    local = s - before[g]
    seg_len = np.fromiter((seg.length for seg in segs), dtype=float, count=len(segs))
    starts = np.array([seg.start for seg in segs])
    stops = np.array([seg.end for seg in segs])
    line[rows] = np.fromiter((seg.line for seg in segs), dtype=np.int64, count=len(segs))[g]
    multi = n_w > 1
    only_lines = np.fromiter((len(p.segments) > 1 and p._all_lines for p in paths),
                             dtype=bool, count=len(paths))[which]
    if only_lines.any():
        # Run.point of a run of lines: from each start along (end - start) / its length
        gl = g[only_lines]
        dirs = (stops[gl] - starts[gl]) / (ends[gl] - before[gl])[:, None]
        out = starts[gl] + dirs * local[only_lines][:, None]
        at_end = s[only_lines] >= np.array([p.length for p in paths])[which[only_lines]]
        if at_end.any():
            last = np.array([p.end for p in paths])
            out[at_end] = last[which[only_lines][at_end]]
        position[rows[only_lines]] = out
    rest = ~only_lines
    if not rest.any():
        return
    # a single segment gets the run's s itself, a segment of a run its own clipped s
    mixed = multi & rest
    local[mixed] = np.clip(local[mixed], 0.0, seg_len[g[mixed]])
    is_line = np.fromiter((seg.__class__ is Line for seg in segs), dtype=bool,
                          count=len(segs))[g] & rest
    if is_line.any():
        gl = g[is_line]
        u = (local[is_line] / seg_len[gl])[:, None]
        # Line.point: interpolate from both ends so that s = L gives ``end`` bit-exactly
        position[rows[is_line]] = starts[gl] * (1.0 - u) + stops[gl] * u
    is_blend = rest & ~is_line
    if is_blend.any():
        gb = g[is_blend]
        # consecutive rows of one segment make one group (Run.point evaluates them together)
        new_group = np.ones(len(gb), dtype=bool)
        new_group[1:] = gb[1:] != gb[:-1]
        firsts = np.flatnonzero(new_group)
        group_counts = np.diff(np.append(firsts, len(gb)))
        blends = [segs[i] for i in gb[firsts].tolist()]
        group = np.cumsum(new_group) - 1
        position[rows[is_blend]] = _blend_points(blends, group, local[is_blend], group_counts)


def _blend_points(blends: list[Blend], which: np.ndarray, s: np.ndarray,
                  counts: np.ndarray) -> np.ndarray:
    """``Blend.point`` of many blends at once: row ``r`` is ``blends[which[r]]`` at arc
    length ``s[r]``; the rows of each blend are consecutive, ``counts`` of them.

    The same operations as ``Blend.parameter`` and ``Blend.point`` row for row (the arc
    length table gathered per row), so the values are identical; only the final product
    with the control points is made per blend, as ``Blend._eval`` makes it. The compiled
    kernel's ``blend_points`` where it is there: the same operations per row, but the
    powers of u and 1 - u as products and the product with the control points summed in
    order (numpy's power and matrix product round otherwise: the two agree to rounding,
    two ulps of the coordinates).
    """
    if kernel is not None:
        out = np.empty((len(s), 3))
        kernel.blend_points(np.stack([b.control for b in blends]),
                            np.stack([b._arc_rows() for b in blends]),
                            np.fromiter((b.length for b in blends), dtype=float,
                                        count=len(blends)),
                            np.ascontiguousarray(which, dtype=np.int64),
                            np.ascontiguousarray(s, dtype=float), out)
        return out
    tables = [b._arc_table() for b in blends]
    grids = np.stack([grid for grid, _, _ in tables])
    slopes = np.stack([slope for _, slope, _ in tables])
    bends = np.stack([bend for _, _, bend in tables]).ravel()
    lengths = np.array([b.length for b in blends])[which]
    width_of_table = grids.shape[1]
    table = width_of_table - 1
    sq = np.clip(s, 0.0, lengths)
    g, dg = grids.ravel(), slopes.ravel()
    # searchsorted(grid, s, side="right") - 1 per row: the table interval holding s
    base = which * width_of_table
    k = np.clip(_count_at_most(g, base, width_of_table, sq) - 1, 0, table - 1)
    flat = base + k
    u = hermite_inverse(sq, k, g[flat], g[flat + 1], dg[flat], dg[flat + 1], table,
                        bends[flat], bends[flat + 1])[:, None]
    degree = len(blends[0].control) - 1
    i = np.arange(degree + 1)
    coef = np.array([math.comb(degree, c) for c in i], dtype=float)
    basis = coef * u**i * (1.0 - u) ** (degree - i)
    out = np.empty((len(s), 3))
    at = 0
    for b, c in zip(blends, counts.tolist()):
        out[at:at + c] = basis[at:at + c] @ b.control
        at += c
    ends = s >= lengths
    if ends.any():
        out[ends] = np.array([b.end for b in blends])[which[ends]]
    starts = s <= 0.0
    if starts.any():
        out[starts] = np.array([b.start for b in blends])[which[starts]]
    return out


def _at_rest(k: np.ndarray, period: float, position: np.ndarray, line: int) -> Samples:
    n = len(k)
    zeros = np.zeros(n)
    pos = np.broadcast_to(np.asarray(position, dtype=float), (n, 3)).copy()
    return Samples(k * period, pos, zeros, zeros.copy(), zeros.copy(), zeros.copy(),
                   np.full(n, line, dtype=np.int64))
