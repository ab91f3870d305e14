"""Path segments: what the interpreter produces and the planner consumes.

A segment is a piece of programmed geometry in machine units (mm), with the feed it was
programmed at (mm/s) and the source line that produced it. Segments know their length
and evaluate position, unit tangent and curvature at arrays of arc length ``s``
(0 <= s <= length), so the sampler never loops over samples in Python.

What lives here: ``Line`` (G0 / G1), ``Arc`` (G2 / G3, circles, helices and the slight
spirals LinuxCNC accepts within its radius tolerance) and ``Dwell`` (G4).

Rotary axes A, B, C (degrees): a ``Line`` or ``Arc`` that turns them carries ``rotary``,
shape (2, 3): their positions at the start and at the end, linear in the path parameter
``s``. The path parameter is the XYZ arc length (mm) when X, Y or Z move (by at least
``XYZ_MOVES`` mm), else the rotary distance sqrt(da^2 + db^2 + dc^2) in degrees (a
pure-rotary move), as LinuxCNC measures moves. A segment whose ``rotary`` is None leaves
the rotary axes where they are.

The extruder axis E (mm, programs read with ``Settings.extruder``): a segment that moves it
carries ``extrude``, shape (2,): E at the start and at the end, linear in the same path
parameter. A move of E alone (X, Y, Z and A, B, C still) has |dE| as its path parameter,
like a pure-rotary move (``pure_rotary`` is True for both: the tool stands still).
What does not: any knowledge of G-code words or modal state (that is ``interpreter``),
and any notion of time or limits (that is ``planner``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# Plane index triples (first axis, second axis, normal axis) for G17, G18, G19.
# G18 is the ZX plane so that a counter-clockwise G3 seen from +Y runs from Z towards X,
# as in RS274NGC.
PLANES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}
#: A line whose X, Y, Z move less than this (mm) is measured by its rotary axes.
XYZ_MOVES = 1e-9
_NO_TURN = np.zeros(3)
_NO_TURN.flags.writeable = False


def _still_length(rotary, extrude) -> float:
    """The path parameter of a move whose X, Y, Z stand still: the distance of the
    auxiliary axes that move (A, B, C in degrees, E in mm)."""
    if extrude is None:
        return float(np.linalg.norm(rotary[1] - rotary[0]))
    de = float(extrude[1] - extrude[0])
    if rotary is None:
        return abs(de)
    return float(np.linalg.norm(np.append(rotary[1] - rotary[0], de)))


class kept_property:
    """``functools.cached_property`` without its lock: computed once per instance, kept in
    its ``__dict__`` (where later reads find it before this descriptor). An arc's radii,
    rise and length are read for every new arc piece corner blending makes, and the lock
    and Python-level bookkeeping of ``cached_property`` cost more than the formulas. Two
    threads that compute one value at once store the same float."""

    def __init__(self, func):
        self.func = func
        self.name = func.__name__
        self.__doc__ = func.__doc__

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, instance, owner=None):
        if instance is None:
            return self
        value = instance.__dict__[self.name] = self.func(instance)
        return value


class _Rotary:
    """The rotary part shared by ``Line`` and ``Arc`` (``rotary`` and ``length``)."""

    __slots__ = ()

    @property
    def rotary_rate(self) -> np.ndarray:
        """d(angle)/ds of A, B, C, shape (3,): degrees per unit of path parameter."""
        rotary = self.rotary
        if rotary is None or self.length == 0.0:
            return _NO_TURN
        return (rotary[1] - rotary[0]) / self.length

    @property
    def pure_rotary(self) -> bool:
        """True if only the rotary axes move (the path parameter is in degrees)."""
        return False

    @property
    def extrude_rate(self) -> float:
        """dE/ds: mm of E per unit of path parameter (0 if E stays)."""
        extrude = self.extrude
        if extrude is None or self.length == 0.0:
            return 0.0
        return float(extrude[1] - extrude[0]) / self.length

    def extrude_point(self, s: np.ndarray) -> np.ndarray:
        """E (mm), shape (n,), at path parameters ``s`` (n,); ``s = length`` gives
        ``extrude[1]`` exactly. Only for segments with ``extrude``."""
        s = np.asarray(s, dtype=float)
        e0, e1 = float(self.extrude[0]), float(self.extrude[1])
        L = self.length
        u = s / L if L > 0 else np.zeros(s.shape)
        out = e0 * (1.0 - u) + e1 * u
        out[s >= L] = e1
        return out

    def rotary_point(self, s: np.ndarray) -> np.ndarray:
        """Positions of A, B, C, shape (n, 3) degrees, at path parameters ``s`` (n,);
        ``s = length`` gives ``rotary[1]`` exactly. Only for segments with ``rotary``."""
        s = np.asarray(s, dtype=float)
        start, end = self.rotary
        L = self.length
        u = (s / L)[..., None] if L > 0 else np.zeros(s.shape + (1,))
        out = start * (1.0 - u) + end * u
        at_end = s >= L
        if np.any(at_end):
            out[at_end] = end
        return out


class Line(_Rotary):
    """A straight move from ``start`` to ``end`` (both shape (3,), mm).

    ``feed`` is the programmed path feed in mm/s (``None`` for a rapid, which runs at
    the machine's rapid rate); deg/s for a pure-rotary move. ``exact_stop`` is True in
    G61 mode. ``blend_tol`` is the G64 P tolerance in mm (``None`` for bare G64).
    ``line`` is the 1-based source line. ``rotary``, ``extrude``: see the module
    docstring.

    A plain record with ``__slots__`` (a program has one per move, so making one must be
    cheap); ``length`` is computed when first asked for. Treat it as immutable: segments
    share their end points (one segment's ``end`` is the next one's ``start``, and the
    end points of a run of CAM lines are rows of one read-only array).
    """

    __slots__ = ("start", "end", "feed", "line", "rapid", "exact_stop", "blend_tol",
                 "rotary", "extrude", "_length")
    kind = "line"

    def __init__(self, start: np.ndarray, end: np.ndarray, feed: float | None, line: int,
                 rapid: bool = False, exact_stop: bool = False,
                 blend_tol: float | None = None, rotary: np.ndarray | None = None,
                 extrude: np.ndarray | None = None):
        self.start = start
        self.end = end
        self.feed = feed
        self.line = line
        self.rapid = rapid
        self.exact_stop = exact_stop
        self.blend_tol = blend_tol
        self.rotary = rotary
        self.extrude = extrude
        self._length = None

    def __reduce__(self):
        # The end points as floats: numpy's own pickle of a 3-vector costs ten times as
        # much, and a long program's reading process sends every segment (``cli.stages``).
        return (_line, (*self.start.tolist(), *self.end.tolist(), self.feed, self.line,
                        self.rapid, self.exact_stop, self.blend_tol, self.rotary,
                        self.extrude, self._length))

    def __repr__(self) -> str:
        return (f"Line(start={self.start!r}, end={self.end!r}, feed={self.feed!r}, "
                f"line={self.line!r}, rapid={self.rapid!r}, exact_stop={self.exact_stop!r}, "
                f"blend_tol={self.blend_tol!r}, kind={self.kind!r}, rotary={self.rotary!r}, "
                f"extrude={self.extrude!r})")

    @property
    def length(self) -> float:
        length = self._length
        if length is None:
            d = self.end - self.start
            length = math.sqrt(float(d.dot(d)))  # np.linalg.norm's floats, without its dispatch
            if length < XYZ_MOVES and (self.rotary is not None or self.extrude is not None):
                length = _still_length(self.rotary, self.extrude)
            self._length = length
        return length

    @property
    def pure_rotary(self) -> bool:
        return (self.rotary is not None or self.extrude is not None) and \
            float(np.linalg.norm(self.end - self.start)) < XYZ_MOVES

    @property
    def max_curvature(self) -> float:
        return 0.0

    @property
    def torsion(self) -> float:
        return 0.0

    def point(self, s: np.ndarray) -> np.ndarray:
        """Positions, shape (n, 3), at arc lengths ``s`` (shape (n,), mm)."""
        s = np.asarray(s, dtype=float)
        L = self.length
        if L == 0.0:
            return np.broadcast_to(self.start, s.shape + (3,)).copy()
        if self.pure_rotary:
            return np.broadcast_to(self.end, s.shape + (3,)).copy()
        u = (s / L)[..., None]
        # Interpolate from both ends so that s = L gives ``end`` bit-exactly.
        return self.start * (1.0 - u) + self.end * u

    def tangent(self, s: np.ndarray) -> np.ndarray:
        """Unit tangents, shape (n, 3); zero for a zero-length move."""
        s = np.asarray(s, dtype=float)
        L = self.length
        d = (self.end - self.start) / L if L > 0 and not self.pure_rotary else np.zeros(3)
        return np.broadcast_to(d, s.shape + (3,)).copy()

    def curvature(self, s: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(s))


def _line(x0: float, y0: float, z0: float, x1: float, y1: float, z1: float, feed, line,
          rapid, exact_stop, blend_tol, rotary, extrude, length) -> Line:
    """A pickled ``Line`` again (``Line.__reduce__``)."""
    seg = Line(np.array((x0, y0, z0)), np.array((x1, y1, z1)), feed, line, rapid, exact_stop,
               blend_tol, rotary, extrude)
    seg._length = length
    return seg


_ARC_POINTS = ("start", "end", "center")


def _arc(cls: type, state: dict):
    """A pickled ``Arc`` (or subclass) again (``Arc.__reduce__``)."""
    arc = object.__new__(cls)
    for name in _ARC_POINTS:
        state[name] = np.array(state[name])
    arc.__dict__.update(state)
    return arc


@dataclass(frozen=True)
class Arc(_Rotary):
    """A circular arc, helix or slight spiral about ``center``.

    ``plane`` is 17, 18 or 19; ``center`` (shape (3,)) holds the centre's two in-plane
    coordinates (its normal coordinate is that of ``start``). ``sweep`` is the signed
    angle in radians from start to end, positive counter-clockwise in the plane (G3),
    and includes the full turns of a multi-turn arc. The radius varies linearly with
    angle from the start radius to the end radius (LinuxCNC's spiral), and the normal
    coordinate linearly from start to end (helix). ``rotary``: see the module docstring
    (its path parameter is always the arc length).
    """

    start: np.ndarray
    end: np.ndarray
    center: np.ndarray
    plane: int
    sweep: float
    feed: float | None
    line: int
    exact_stop: bool = False
    blend_tol: float | None = None
    kind: str = field(default="arc", init=False)
    rotary: np.ndarray | None = None
    extrude: np.ndarray | None = None

    @property
    def axes(self) -> tuple[int, int, int]:
        return PLANES[self.plane]

    def __reduce__(self):
        # its fields and what it keeps (radii, length, caps), the points as floats (as
        # ``Line.__reduce__``)
        state = dict(self.__dict__)
        for name in _ARC_POINTS:
            state[name] = tuple(state[name].tolist())
        return (_arc, (type(self), state))

    # The radii and the rise are asked for again and again (the junctions, caps and trial
    # runs of the planner read them at both ends of every arc): computed once, like the
    # length. The fields are not changed after construction.
    @kept_property
    def start_radius(self) -> float:
        p, q, _ = self.axes
        return math.hypot(self.start[p] - self.center[p], self.start[q] - self.center[q])

    @kept_property
    def end_radius(self) -> float:
        p, q, _ = self.axes
        return math.hypot(self.end[p] - self.center[p], self.end[q] - self.center[q])

    @kept_property
    def radius(self) -> float:
        """Mean radius (mm)."""
        return 0.5 * (self.start_radius + self.end_radius)

    @kept_property
    def rise(self) -> float:
        """Travel along the plane normal (mm): non-zero for a helix."""
        n = self.axes[2]
        return float(self.end[n] - self.start[n])

    @kept_property
    def length(self) -> float:
        return math.hypot(self.radius * self.sweep, self.rise)

    @property
    def pitch(self) -> float:
        """Normal travel per radian (mm/rad)."""
        return self.rise / self.sweep if self.sweep else 0.0

    @property
    def max_curvature(self) -> float:
        """Curvature of the helix r / (r^2 + c^2), c the pitch per radian (1/mm).

        For a spiral the smaller of the two radii gives the bound.
        """
        r = min(self.start_radius, self.end_radius)
        c = self.pitch
        if r == 0.0:
            return 0.0
        return r / (r * r + c * c)

    @property
    def torsion(self) -> float:
        r, c = self.radius, self.pitch
        return abs(c) / (r * r + c * c) if (r or c) else 0.0

    def _angles(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.asarray(s, dtype=float)
        L = self.length
        u = s / L if L > 0 else np.zeros_like(s)
        p, q, _ = self.axes
        theta0 = math.atan2(self.start[q] - self.center[q], self.start[p] - self.center[p])
        return u, theta0 + self.sweep * u

    def point(self, s: np.ndarray) -> np.ndarray:
        """Positions, shape (n, 3), at arc lengths ``s`` (shape (n,), mm).

        s = length returns ``end`` exactly.
        """
        s = np.asarray(s, dtype=float)
        u, theta = self._angles(s)
        p, q, n = self.axes
        r0, r1 = self.start_radius, self.end_radius
        r = r0 + (r1 - r0) * u
        out = np.empty(s.shape + (3,))
        out[..., p] = self.center[p] + r * np.cos(theta)
        out[..., q] = self.center[q] + r * np.sin(theta)
        out[..., n] = self.start[n] * (1.0 - u) + self.end[n] * u
        at_end = s >= self.length
        if np.any(at_end):
            out[at_end] = self.end
        return out

    def point_at(self, s: float) -> np.ndarray:
        """``point`` at one arc length ``s``, in scalars: the same operations in the same
        order (numpy's sine and cosine of float64 are the C library's, which ``math``
        calls), without numpy's cost per call on two values."""
        L = self.length
        if s >= L:
            return self.end.copy()
        u = s / L if L > 0 else 0.0
        p, q, n = self.axes
        start, center = self.start, self.center
        theta = math.atan2(start[q] - center[q], start[p] - center[p]) + self.sweep * u
        r0, r1 = self.start_radius, self.end_radius
        r = r0 + (r1 - r0) * u
        out = np.empty(3)
        out[p] = center[p] + r * math.cos(theta)
        out[q] = center[q] + r * math.sin(theta)
        out[n] = start[n] * (1.0 - u) + self.end[n] * u
        return out

    def tangent(self, s: np.ndarray) -> np.ndarray:
        """Unit tangents, shape (n, 3) (radius change of a spiral neglected)."""
        s = np.asarray(s, dtype=float)
        _, theta = self._angles(s)
        p, q, n = self.axes
        rw = self.radius * self.sweep
        out = np.empty(s.shape + (3,))
        out[..., p] = -rw * np.sin(theta)
        out[..., q] = rw * np.cos(theta)
        out[..., n] = self.rise
        L = self.length
        return out / L if L > 0 else out * 0.0

    def curvature(self, s: np.ndarray) -> np.ndarray:
        return np.full(np.shape(s), self.max_curvature)


@dataclass(frozen=True)
class Dwell:
    """G4: hold ``position`` (shape (3,), mm) for ``seconds``."""

    position: np.ndarray
    seconds: float
    line: int
    kind: str = field(default="dwell", init=False)

    @property
    def length(self) -> float:
        return 0.0


Segment = Line | Arc | Dwell


def fields(segment) -> dict:
    """A segment's fields by name, as a dataclass's ``vars`` (``Line`` has ``__slots__``,
    and its lazily computed ``length`` is no field)."""
    if hasattr(segment, "__dict__"):
        return {k: v for k, v in vars(segment).items() if k != "length"}
    return {name: getattr(segment, name) for name in type(segment).__slots__
            if not name.startswith("_")}
