"""One motion-profile record for all three families, and the one checker every profile passes.

What lives here: ``Profile`` (phases of constant highest derivative plus the state at each
phase start; vectorised ``evaluate``), ``InfeasibleProfile``, the named tolerances, and
``build_profile``, which integrates proposed phases exactly, checks the result against the
tolerances and wraps it in a ``Profile``.
What does not: choosing phase durations (``transition``, ``trapezoid``, ``scurve``, ``smooth``)
or anything about paths, blocks and lookahead.

Phase layout (fixed per family, so per-block arrays stack; unused phases have zero duration):

* order 1, trapezoid, 3 phases: constant acceleration +A, cruise, -A.
* order 2, S-curve, 7 phases: constant jerk +J, 0, -J (rise), cruise, -J, 0, +J (fall).
* order 3, smooth, 15 phases: constant snap +S, 0, -S, 0, -S, 0, +S (rise), cruise, and the
  mirror image (fall).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import chain

import numpy as np

from .kernel import kernel

# Tolerances of the checker, relative to the quantity named (length for s, the limit for the rest).
# Closed forms and the bracketed solves land within ~1e-14; these leave room for long sums.
POSITION_TOL = 1e-9
FEED_TOL = 1e-9
ACCEL_TOL = 1e-9
JERK_TOL = 1e-9
SNAP_TOL = 1e-9

# A block may be this much (relative) shorter than the shortest feed change and still count as
# long enough: ``reach`` returns the exact boundary, which must stay plannable after rounding.
FEASIBILITY_TOL = 1e-12

if kernel is not None:
    kernel.profile_constants(POSITION_TOL, FEED_TOL, ACCEL_TOL, JERK_TOL, SNAP_TOL)


class InfeasibleProfile(ValueError):
    """No profile of the requested family covers the block with the requested boundary feeds."""


@dataclass(frozen=True, eq=False, slots=True)
class Profile:
    """A time-parameterised feed profile along one block, with zero acceleration and jerk at both ends.

    Attributes
    ----------
    family : str
        "trapezoid", "scurve" or "smooth".
    order : int
        1: constant acceleration per phase, 2: constant jerk, 3: constant snap.
    case : str
        Which closed-form case produced it (see the family modules' docstrings).
    length : float, mm
        Length the profile covers (the block length it was planned for).
    peak_feed : float, mm/s
        Highest feed reached.
    durations : (n,) float, s
        Phase durations, all >= 0 (zero-length phases are kept so n is fixed per family).
    derivative : (n,) float
        The constant highest derivative of each phase: mm/s^2 (order 1), mm/s^3 (2), mm/s^4 (3).
    t : (n+1,) float, s
        Phase start times; ``t[-1]`` is the duration.
    s, v, a, j : (n+1,) float
        Position (mm), feed (mm/s), acceleration (mm/s^2) and jerk (mm/s^3) at each phase start,
        the last entry being the final state, stored as the exact target (length, v1, 0, 0) once
        the checker has found the integrated end within tolerance of it. Where a quantity steps
        at a phase start (the acceleration of order 1, the jerk of order 2) the value just after
        the start is stored.

    The arrays are read-only views of one contiguous buffer ``data`` of length 7n + 6, laid out
    t, s, v, a, j (n+1 each), durations (n), derivative (n) and a 0 (the derivative after the
    end): one allocation per block.
    """

    family: str
    order: int
    case: str
    length: float
    peak_feed: float
    data: np.ndarray

    @property
    def n(self) -> int:
        """Number of phases."""
        return (len(self.data) - 6) // 7

    @property
    def t(self) -> np.ndarray:
        return self.data[: self.n + 1]

    @property
    def s(self) -> np.ndarray:
        m = self.n + 1
        return self.data[m : 2 * m]

    @property
    def v(self) -> np.ndarray:
        m = self.n + 1
        return self.data[2 * m : 3 * m]

    @property
    def a(self) -> np.ndarray:
        m = self.n + 1
        return self.data[3 * m : 4 * m]

    @property
    def j(self) -> np.ndarray:
        m = self.n + 1
        return self.data[4 * m : 5 * m]

    @property
    def durations(self) -> np.ndarray:
        n = self.n
        return self.data[5 * n + 5 : 6 * n + 5]

    @property
    def derivative(self) -> np.ndarray:
        n = self.n
        return self.data[6 * n + 5 : 7 * n + 5]

    @property
    def duration(self) -> float:
        """Total time, s: ``t[-1]``."""
        data = self.data
        return float(data[(len(data) - 6) // 7])

    def evaluate(self, t):
        """Position, feed, acceleration, jerk and snap at times ``t``.

        Parameters
        ----------
        t : array_like, s
            Any shape; clipped to [0, duration].

        Returns
        -------
        s, v, a, j, snap : ndarrays shaped like ``t``
            mm, mm/s, mm/s^2, mm/s^3, mm/s^4, evaluated exactly from the phase-start state.
            Jerk and snap are zero for order 1, snap for order 2.
        """
        data = self.data
        n = (len(data) - 6) // 7
        m = n + 1
        times = data[:m]
        tq = np.clip(np.asarray(t, dtype=float), 0.0, times[-1])
        # k = number of phase ends <= t: the phase containing t, with side="right" putting a time
        # on a boundary into the later phase (so zero-length phases are skipped) and t = duration
        # onto the final state (k = n, dt = 0), whose stepping derivative is the trailing 0.
        k = np.searchsorted(times[1:], tq, side="right")
        dt = tq - times[k]
        s0 = data[m : 2 * m][k]
        v0 = data[2 * m : 3 * m][k]
        a0 = data[3 * m : 4 * m][k]
        order = self.order
        if order == 1:
            s = s0 + dt * (v0 + dt * (0.5 * a0))
            v = v0 + dt * a0
            zero = np.zeros_like(dt)
            return s, v, a0, zero, zero.copy()
        j0 = data[4 * m : 5 * m][k]
        if order == 2:
            s = s0 + dt * (v0 + dt * (0.5 * a0 + dt * (j0 / 6.0)))
            v = v0 + dt * (a0 + dt * (0.5 * j0))
            a = a0 + dt * j0
            return s, v, a, j0, np.zeros_like(dt)
        d = data[6 * n + 5 :][k]
        s = s0 + dt * (v0 + dt * (0.5 * a0 + dt * (j0 / 6.0 + dt * (d / 24.0))))
        v = v0 + dt * (a0 + dt * (0.5 * j0 + dt * (d / 6.0)))
        a = a0 + dt * (j0 + dt * (0.5 * d))
        j = j0 + dt * d
        return s, v, a, j, d

    def __repr__(self) -> str:
        return (
            f"Profile({self.family!r}, case={self.case!r}, length={self.length:g}, "
            f"v0={self.v[0]:g}, v1={self.v[-1]:g}, peak_feed={self.peak_feed:g}, "
            f"duration={self.duration:g})"
        )


class _CheckFailed(Exception):
    pass


def _at_rest(a, j, amax, jmax):
    """The rise ends with a = j = 0 by construction: check the rounding residue, then drop it.

    Left in, a residue of 1e-16 A would grow as a h^2/2 over a long cruise.
    """
    if abs(a) > ACCEL_TOL * amax or abs(j) > JERK_TOL * jmax:
        raise _CheckFailed(f"rise ends at a={a!r} j={j!r}")
    return 0.0, 0.0


def _integrate(order, v0, durations, derivative, limits):
    """Exact Taylor steps through the phases from (t, s, v, a, j) = (0, 0, v0, 0, 0).

    Returns the flat list t, s, v, a, j of every phase start and the final state. Zero-length
    phases repeat the state (most profiles have several). The middle phase is the cruise.
    """
    tt = s = a = j = 0.0
    v = v0
    out = [0.0, 0.0, v0, 0.0, 0.0]
    cruise = len(durations) // 2
    if order == 3:
        for k, (h, d) in enumerate(zip(durations, derivative)):
            if k == cruise:
                a, j = _at_rest(a, j, limits[1], limits[2])
            if h:
                # highest powers innermost; s first, it uses the old v, a, j
                s += h * (v + h * (0.5 * a + h * (j * (1.0 / 6.0) + h * (d * (1.0 / 24.0)))))
                v += h * (a + h * (0.5 * j + h * (d * (1.0 / 6.0))))
                a += h * (j + h * (0.5 * d))
                j += h * d
                tt += h
            out += (tt, s, v, a, j)
    elif order == 2:
        for k, (h, d) in enumerate(zip(durations, derivative)):
            if k == cruise:
                a, j = _at_rest(a, 0.0, limits[1], limits[2])
            if h:
                s += h * (v + h * (0.5 * a + h * (d * (1.0 / 6.0))))
                v += h * (a + h * (0.5 * d))
                a += h * d
                tt += h
            out += (tt, s, v, a, 0.0)
        # jerk steps at phase starts: store the value just after each start
        out[4::5] = [*derivative, 0.0]
    else:
        for h, d in zip(durations, derivative):
            if h:
                s += h * (v + h * (0.5 * d))
                v += h * d
                tt += h
            out += (tt, s, v, 0.0, 0.0)
        # acceleration steps at phase starts: store the value just after each start
        out[3::5] = [*derivative, 0.0]
    return out


def build_profile(family, order, case, length, v0, v1, peak_feed, durations, derivative, limits):
    """Integrate proposed phases from (0, v0, 0, 0), check them and return the ``Profile``.

    This is the one checker every candidate passes: it rejects negative durations, a final state
    other than (length, v1, 0, 0), and any phase-boundary state or phase derivative beyond the
    limits, each against the named tolerances above. Within a phase of our profiles the feed,
    acceleration and jerk are monotone, so boundary states bound the whole phase.

    Parameters
    ----------
    durations, derivative : list of float
        Phase durations (s) and the constant highest derivative of each phase.
    limits : tuple of float
        (vmax, amax, jmax, smax) in mm/s .. mm/s^4; the entries above ``order`` are ignored.

    Raises
    ------
    RuntimeError
        When the candidate fails the check: a bug in a closed-form case, never bad input.

    The compiled kernel's ``integrate`` makes the same steps and checks, the very floats,
    where it is there; a candidate it refuses goes through the code below, which says why.
    """
    if kernel is not None:
        blob = kernel.integrate(order, v0, length, v1, durations, derivative, limits)
        if blob is not None:
            return Profile(family, order, case, length, peak_feed, np.frombuffer(blob))
    try:
        out = _integrate(order, v0, durations, derivative, limits)
    except _CheckFailed as err:
        raise RuntimeError(
            f"{family} case {case!r} (length={length!r}, v0={v0!r}, v1={v1!r}, limits={limits!r}) "
            f"failed the profile check: {err}"
        ) from None
    s_end, v_end, a_end, j_end = out[-4:]
    ts, ss, vs, as_, js = out[0::5], out[1::5], out[2::5], out[3::5], out[4::5]
    vmax = limits[0]
    ok = (
        min(durations) >= 0.0
        and abs(s_end - length) <= POSITION_TOL * length
        and abs(v_end - v1) <= FEED_TOL * vmax
        and max(vs) <= vmax * (1.0 + FEED_TOL)
        and min(vs) >= -FEED_TOL * vmax
        and max(map(abs, derivative)) <= limits[order] * (1.0 + (ACCEL_TOL, JERK_TOL, SNAP_TOL)[order - 1])
    )
    if ok and order >= 2:
        amax = limits[1] * (1.0 + ACCEL_TOL)
        ok = abs(a_end) <= ACCEL_TOL * limits[1] and max(as_) <= amax and min(as_) >= -amax
        if ok and order == 3:
            jmax = limits[2] * (1.0 + JERK_TOL)
            ok = abs(j_end) <= JERK_TOL * limits[2] and max(js) <= jmax and min(js) >= -jmax
    if not ok:
        raise RuntimeError(
            f"{family} case {case!r} (length={length!r}, v0={v0!r}, v1={v1!r}, limits={limits!r}) "
            f"failed the profile check: durations={durations!r}, derivative={derivative!r}, "
            f"final state s={s_end!r} v={v_end!r} a={a_end!r} j={j_end!r}"
        )
    # The checked end is the target up to rounding: store the target itself, so consecutive
    # blocks join exactly (no -1e-16 feed at a stop, no 1e-13 mm gaps).
    ss[-1], vs[-1], as_[-1], js[-1] = length, v1, 0.0, 0.0
    n = len(durations)
    data = np.fromiter(chain(ts, ss, vs, as_, js, durations, derivative, (0.0,)), float,
                       7 * n + 6)
    data.flags.writeable = False
    return Profile(family, order, case, length, peak_feed, data)
