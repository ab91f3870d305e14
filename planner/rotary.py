"""Rotary axes A, B, C in the planner: their caps, their junction kicks, their positions.

What lives here: ``rotary_caps`` (the per-axis limits of A, B, C projected on a block),
``rotary_budgets`` (what a junction where a rotary axis's rate changes adds to the kick
budgets of ``junction``) and ``run_rotary`` / ``run_rotary_end`` (the rotary positions
along a ``path.Run`` for the sampler). What does not: the geometry of the moves
(``gcode.segments``: a segment that turns the rotary axes carries ``rotary``, their
start and end, linear in its path parameter), or the profiles.

Derivation. On a segment of path length L whose rotary axis i turns by d_i degrees, the
axis is at theta_i(s) = theta_i0 + r_i s with the constant rate r_i = d_i / L (deg per
unit of path parameter), so along a profile s(t)::

    theta_i' = r_i v,  theta_i'' = r_i a,  theta_i''' = r_i j,  theta_i'''' = r_i snap

exactly, on lines and on arcs alike. Keeping the axis within its limits V_i, A_i, J_i,
S_i is therefore the same projection as for a linear axis of a line (``caps``): the path
feed, acceleration, jerk and snap are at most V_i / |r_i|, A_i / |r_i|, J_i / |r_i| and
S_i / |r_i| (G0: the axis's rapid velocity). A pure-rotary move (X, Y, Z still) has the
rotary distance as its path parameter, so |r| = 1 over the three axes together and the
path limits apply to that angular distance, number for number (deg/s, deg/s^2, ...).

Junctions. Where two segments meet, axis i's rate steps from r_i(before) to r_i(after):
at the junction feed v its velocity steps by v |dr_i| within one interpolation period,
exactly like a linear axis at a corner (``junction.kicks`` with turn |dr_i| and no
bend). That kick adds to the axis's jerk from the profiles on either side, r_i j(t),
and j(t) may be at its cap J_i / |r_i| within a period of the junction (a smooth
profile brings its jerk to zero at the snap limit, in J / S, often less than a period):
the sampled jerk of 5-axis CAM (boat-xyzac.ngc, C limited to 5000 deg/s^3) showed
6772 deg/s^3 with half the limit given to the kick. So the kick budget of a limited
rotary axis is zero: where its rate steps the junction stops
(``rotary_budgets(..., kick_room=False)``), which costs little: the half-limit budget
allowed 0.0004 mm/s there, and boat-xyzac.ngc takes 612.9 s instead of 612.2 s. Inside
a run,
``lookahead`` merges segments only where the kicks stay within a few per cent and the
run's caps give that share up, so there the limits keep their room
(``kick_room=True``). Between pure-rotary moves the path itself turns in A, B, C space:
the change of their unit directions counts against the path limits like a change of
direction of X, Y, Z.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .limits import Limits

_NEGLIGIBLE = 1e-12
# A step of a rotary rate below this share of the rate is rounding (tangent moves).
_SAME_RATE = 1e-9
_ZERO3 = np.zeros(3)


def _rate(seg) -> np.ndarray:
    rate = getattr(seg, "rotary_rate", None)
    return _ZERO3 if rate is None else rate


def rotary_caps(caps, segment, limits: Limits):
    """``caps`` lowered so that every rotary axis ``segment`` turns stays within its limits."""
    if getattr(segment, "rotary", None) is None or not limits.has_rotary_limits:
        return caps
    rapid = getattr(segment, "rapid", False)
    feed, accel, jerk, snap = caps.feed, caps.accel, caps.jerk, caps.snap
    for r, axis in zip(np.abs(segment.rotary_rate), limits.rotary):
        if r <= _NEGLIGIBLE or not axis.limited:
            continue
        feed = min(feed, (axis.rapid_velocity if rapid else axis.velocity) / r)
        accel = min(accel, axis.acceleration / r)
        jerk = min(jerk, axis.jerk / r)
        snap = min(snap, axis.snap / r)
    if (feed, accel, jerk, snap) == (caps.feed, caps.accel, caps.jerk, caps.snap):
        return caps
    return replace(caps, feed=feed, accel=accel, jerk=jerk, snap=snap)


def rotary_budgets(before, after, limits: Limits,
                   kick_room: bool = True) -> list[tuple[float, float, float, float, float]]:
    """Extra ``(turn, bend, A, J, S)`` budgets of the junction ``before`` -> ``after``.

    One for the path where a pure-rotary move is involved (the change of the A, B, C unit
    direction, against the path limits), one per limited rotary axis whose rate changes:
    with its acceleration and jerk limits, or with none (A = J = 0: stop) unless
    ``kick_room`` (see the module docstring).
    """
    if getattr(before, "rotary", None) is None and getattr(after, "rotary", None) is None:
        return []  # neither turns A, B, C: both rates are zero, neither move is pure-rotary
    r1, r2 = _rate(before), _rate(after)
    out = []
    d1 = r1 if getattr(before, "pure_rotary", False) else _ZERO3
    d2 = r2 if getattr(after, "pure_rotary", False) else _ZERO3
    turn = float(np.linalg.norm(d2 - d1))
    if turn > 0.0:
        out.append((turn, 0.0, limits.accel, limits.jerk, limits.snap))
    scale = _SAME_RATE * max(float(np.abs(r1).max()), float(np.abs(r2).max()))
    for jump, axis in zip(np.abs(r2 - r1), limits.rotary):
        if axis.limited and jump > scale:
            out.append((float(jump), 0.0, axis.acceleration, axis.jerk, axis.snap)
                       if kick_room else (float(jump), 0.0, 0.0, 0.0, axis.snap))
    return out


def _table(run, hold: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end rotary positions of every segment of ``run`` (m, 3) each; a segment
    that does not turn them holds where the one before it ended (``hold`` at first)."""
    m = len(run.segments)
    starts = np.empty((m, 3))
    ends = np.empty((m, 3))
    here = np.asarray(hold, dtype=float)
    for i, seg in enumerate(run.segments):
        rotary = getattr(seg, "rotary", None)
        if rotary is None:
            starts[i] = ends[i] = here
        else:
            starts[i], ends[i] = rotary[0], rotary[1]
            here = rotary[1]
    return starts, ends


def run_rotary_end(run, hold: np.ndarray) -> np.ndarray:
    """Where the rotary axes are at the end of ``run``, having been at ``hold`` before it."""
    for seg in reversed(run.segments):
        rotary = getattr(seg, "rotary", None)
        if rotary is not None:
            return rotary[1]
    return hold


def run_rotary(run, s: np.ndarray, hold: np.ndarray) -> np.ndarray:
    """A, B, C (degrees), shape (n, 3), at run path parameters ``s`` (n,); ``s = length``
    gives the end exactly. ``hold`` is where they are before the run."""
    s = np.asarray(s, dtype=float)
    segments = run.segments
    if len(segments) == 1:
        seg = segments[0]
        if getattr(seg, "rotary", None) is None:
            return np.broadcast_to(np.asarray(hold, dtype=float), s.shape + (3,)).copy()
        return seg.rotary_point(np.clip(s, 0.0, seg.length))
    starts, ends = _table(run, hold)
    idx = np.minimum(np.searchsorted(run.ends, s, side="right"), len(segments) - 1)
    lengths = np.diff(np.concatenate(([0.0], run.ends)))
    first = np.concatenate(([0.0], run.ends[:-1]))
    u = np.clip((s - first[idx]) / lengths[idx], 0.0, 1.0)[:, None]
    out = starts[idx] * (1.0 - u) + ends[idx] * u
    at_end = s >= run.length
    if np.any(at_end):
        out[at_end] = ends[-1]
    return out
