"""Machine limits: along the path, per axis, and the machine file that holds them.

What lives here: the ``Limits`` record the planner consumes (path feed, acceleration, jerk
and snap limits, rapid rate, and per-axis limits of X, Y, Z and A, B, C), the ``Machine`` record
(limits plus default profile, sampling period and tolerances), the embedded defaults used
when no machine file or option is given, and ``load_machine`` / ``parse_machine``, which
read a TOML machine file and report problems as ``MachineFileError`` with file, line and
column. What does not: per-segment caps from direction and curvature (``caps``), profile
math, or any formatting for people (``cli``).

All values are in mm and s: mm/s, mm/s^2, mm/s^3, mm/s^4 (degrees for the rotary axes
A, B, C). Machine files use per-second velocities, like LinuxCNC's INI files; only the
command line speaks per minute (``--max-feed``, ``--rapid``), like F words.

Machine file (every table and key optional; a missing path limit takes the embedded
default, a missing axis limit means that axis does not limit the motion)::

    [machine]
    name = "3-axis mill"        # free text, shown by ``jounce machine``
    profile = "smooth"          # smooth | scurve | trapezoid
    period = 0.001              # s, sampling period of the setpoints

    [path]                      # limits along the path (resultant, tangential + normal)
    max_velocity = 166.667      # mm/s, programmed F above it is clamped
    max_acceleration = 1000     # mm/s^2
    max_jerk = 30000            # mm/s^3
    max_snap = 1e6              # mm/s^4
    rapid_velocity = 250        # mm/s, path feed of G0 moves

    [tolerance]                 # stored for corner blending and curve approximation
    blend = 0.01                # mm, default corner deviation (G64 without P)
    chord = 0.001               # mm, chord error when curves are approximated

    [setup]                     # what programs are read against (gcode.Settings)
    coordinate_system = "G54"   # in force at the start
    g54 = [0, 0, 0]             # work offsets g54 .. g59_3, g92, g28, g30, start: mm,
                                # machine coordinates; [x, y, z] or [x, y, z, a, b, c]
    tool_table = "tools.tbl"    # LinuxCNC format, beside the machine file
    tool_table_units = "mm"     # or "inch"
    tool = 0                    # in the spindle at the start

    [axis.x]                    # also y, z (mm) and a, b, c (degrees, deg/s ...)
    max_velocity = 250          # mm/s
    max_acceleration = 2000     # mm/s^2
    max_jerk = 40000            # mm/s^3
    max_snap = 2e6              # mm/s^4
    rapid_velocity = 250        # mm/s, this axis's speed limit in G0 (default max_velocity)
"""

from __future__ import annotations

import functools
import math
import os
import re
import tomllib
from dataclasses import dataclass, field, fields, replace

from gcode.settings import DEFAULT as DEFAULT_SETTINGS
from gcode.settings import SETUP_KEYS, Settings, SetupError, settings_from_setup

FAMILIES = ("smooth", "scurve", "trapezoid")
LINEAR_AXES = ("x", "y", "z")
ROTARY_AXES = ("a", "b", "c")
INF = math.inf

#: Machine-file diagnostic codes with their one-line meaning (stable, like ``gcode.CODES``).
MACHINE_CODES: dict[str, str] = {
    "E601": "machine file is not valid TOML",
    "E602": "unknown table or key in the machine file",
    "E603": "machine file value of the wrong type (a number, a string or a table expected)",
    "E604": "machine file limit that is not a finite number greater than 0",
    "E605": "unknown profile family in the machine file",
    "E606": "machine file [setup] tool table that cannot be read",
}


@dataclass(frozen=True)
class AxisLimits:
    """Limits of one machine axis. ``inf`` means the axis does not limit that quantity.

    Attributes
    ----------
    velocity, acceleration, jerk, snap : float
        mm/s, mm/s^2, mm/s^3, mm/s^4 (deg/s ... for rotary axes).
    rapid : float or None
        Highest speed of this axis in G0 moves; ``None`` means ``velocity``.
    """

    velocity: float = INF
    acceleration: float = INF
    jerk: float = INF
    snap: float = INF
    rapid: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.name == "rapid":
                continue
            if not (isinstance(value, (int, float)) and value > 0.0 and not math.isnan(value)):
                raise ValueError(f"axis limit '{f.name}' must be a number greater than 0, got {value!r}")

    @property
    def rapid_velocity(self) -> float:
        return self.velocity if self.rapid is None else self.rapid

    @functools.cached_property  # the fields are frozen; asked per junction and segment
    def limited(self) -> bool:
        return any(math.isfinite(v) for v in (self.velocity, self.acceleration, self.jerk,
                                               self.snap, self.rapid_velocity))


UNLIMITED_AXIS = AxisLimits()
#: Limits of the extruder axis E (mm) where the machine file gives no [axis.e]. A filament
#: drive is the lightest axis of a printer: firmware such as Marlin lets E run at up to
#: 25-120 mm/s and accelerate at 5000-10000 mm/s^2 (and steps its speed by up to 5 mm/s
#: at once, an unbounded jerk); here its jerk and snap are bounded too, at what reaches
#: that acceleration in 10 ms and that jerk in 1 ms.
DEFAULT_EXTRUDER = AxisLimits(velocity=100.0, acceleration=10000.0, jerk=1.0e6, snap=1.0e9)


@dataclass(frozen=True)
class Limits:
    """Limits of a machine as the planner uses them.

    Attributes
    ----------
    feed : float
        Highest path feed for feed moves, mm/s (programmed F above it is clamped).
    accel, jerk, snap : float
        Highest path acceleration (mm/s^2), jerk (mm/s^3) and snap (mm/s^4), of the
        resultant (tangential and normal parts together; see ``caps``). ``snap`` is used
        by the ``smooth`` family only, ``jerk`` by ``smooth`` and ``scurve``.
    rapid : float
        Path feed of G0 moves, mm/s.
    axes : (AxisLimits, AxisLimits, AxisLimits)
        Limits of the X, Y and Z axes; ``caps`` projects them on every block's direction.
        The default is unlimited axes: only the path limits apply.
    rotary : (AxisLimits, AxisLimits, AxisLimits)
        Limits of the rotary axes A, B and C (deg/s, deg/s^2, deg/s^3, deg/s^4), applied
        to the blocks that turn them (``planner.rotary``); unlimited by default.
    extruder : AxisLimits
        Limits of the extruder axis E (mm/s, ...), applied to the blocks that move it
        (programs read with the extruder enabled; ``planner.rotary``).
    """

    feed: float = 10000.0 / 60.0
    accel: float = 1000.0
    jerk: float = 30000.0
    snap: float = 1.0e6
    rapid: float = 15000.0 / 60.0
    axes: tuple[AxisLimits, AxisLimits, AxisLimits] = (UNLIMITED_AXIS,) * 3
    rotary: tuple[AxisLimits, AxisLimits, AxisLimits] = (UNLIMITED_AXIS,) * 3
    extruder: AxisLimits = DEFAULT_EXTRUDER

    PATH_FIELDS = ("feed", "accel", "jerk", "snap", "rapid")

    def __post_init__(self) -> None:
        for name in self.PATH_FIELDS:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 < value < INF):
                raise ValueError(f"limit '{name}' must be a positive finite number, got {value!r}")
        axes = tuple(self.axes)
        if len(axes) != 3 or not all(isinstance(a, AxisLimits) for a in axes):
            raise ValueError("axes must be three AxisLimits (x, y, z)")
        object.__setattr__(self, "axes", axes)
        rotary = tuple(self.rotary)
        if len(rotary) != 3 or not all(isinstance(a, AxisLimits) for a in rotary):
            raise ValueError("rotary must be three AxisLimits (a, b, c)")
        object.__setattr__(self, "rotary", rotary)
        if not isinstance(self.extruder, AxisLimits):
            raise ValueError("extruder must be AxisLimits")

    def __hash__(self) -> int:
        return self._hash

    @functools.cached_property
    def _hash(self) -> int:
        """The dataclass's own hash (of the fields in order), kept: a machine's limits key
        the caches of caps and curves (``functools.lru_cache``), asked once per corner and
        segment, and hashing the nested axis limits each time was 2 % of planning."""
        return hash(tuple(getattr(self, f.name) for f in fields(self)))

    @functools.cached_property  # frozen, as ``AxisLimits.limited``
    def has_axis_limits(self) -> bool:
        return any(a.limited for a in self.axes)

    @property
    def has_rotary_limits(self) -> bool:
        return any(a.limited for a in self.rotary)

    def with_overrides(self, **values) -> "Limits":
        """A copy with the given limits replaced (``None`` keeps the current value)."""
        return replace(self, **{k: v for k, v in values.items() if v is not None})


@dataclass(frozen=True)
class Tolerances:
    """Geometric tolerances, mm: ``blend``, the corner-blending tolerance where a program's
    G64 gives none; ``chord``, the chord error allowed on curves (read and validated for
    NURBS planning, which a later version adds)."""

    blend: float = 0.01
    chord: float = 0.001


DEFAULT_LIMITS = Limits()
DEFAULT_PERIOD = 0.001
DEFAULT_CHORD_TOL = 0.001
DEFAULT_PROFILE = "smooth"


@dataclass(frozen=True)
class Machine:
    """Everything a machine file says: limits, default profile and period, tolerances.

    ``extruder``: whether programs are read with the extruder axis E (``[machine]
    extruder``, ``--extruder``; also ``settings.extruder``, where the interpreter reads it),
    whose limits are ``limits.extruder`` (``[axis.e]``, else ``DEFAULT_EXTRUDER``).
    ``source`` is the file it came from (``None`` for the embedded defaults); ``rotary``
    holds the limits of the A, B and C axes that the file gave (also in
    ``limits.rotary``, where the planner reads them). ``settings`` is what programs are
    read against (``gcode.Settings``, from the ``[setup]`` table, whose values as written
    are in ``setup``).
    """

    limits: Limits = DEFAULT_LIMITS
    profile: str = DEFAULT_PROFILE
    period: float = DEFAULT_PERIOD
    tolerances: Tolerances = Tolerances()
    rotary: dict[str, AxisLimits] = field(default_factory=dict)
    name: str = ""
    source: str | None = None
    exact_stop: bool = False
    settings: Settings = DEFAULT_SETTINGS
    setup: dict = field(default_factory=dict)
    extruder: bool = False

    def __post_init__(self) -> None:
        if self.settings.extruder != self.extruder:
            object.__setattr__(self, "settings", replace(self.settings, extruder=self.extruder))

    def with_overrides(self, *, profile: str | None = None, period: float | None = None,
                       blend_tol: float | None = None, chord_tol: float | None = None,
                       exact_stop: bool | None = None, extruder: bool | None = None,
                       **limits) -> "Machine":
        """A copy with command-line values replacing the file's (``None`` keeps it)."""
        if extruder is not None and extruder != self.extruder:
            return replace(self, extruder=extruder).with_overrides(
                profile=profile, period=period, blend_tol=blend_tol, chord_tol=chord_tol,
                exact_stop=exact_stop, **limits)
        tolerances = self.tolerances
        if blend_tol is not None:
            tolerances = replace(tolerances, blend=blend_tol)
        if chord_tol is not None:
            tolerances = replace(tolerances, chord=chord_tol)
        return replace(self, limits=self.limits.with_overrides(**limits),
                       profile=profile or self.profile, period=period or self.period,
                       tolerances=tolerances,
                       exact_stop=self.exact_stop if exact_stop is None else exact_stop)

    def planning(self) -> dict:
        """Keyword arguments for ``planner.trajectory.plan`` and ``plan_blocks``."""
        return {"period": self.period, "exact_stop": self.exact_stop,
                "blend_tol": self.tolerances.blend, "chord_tol": self.tolerances.chord}

    def as_dict(self) -> dict:
        """The effective settings as plain data (the schema of the machine file, plus
        ``source``); infinite limits are ``None``."""

        def num(value):
            return None if value is None or math.isinf(value) else value

        def axis(a: AxisLimits) -> dict:
            return {"max_velocity": num(a.velocity), "max_acceleration": num(a.acceleration),
                    "max_jerk": num(a.jerk), "max_snap": num(a.snap),
                    "rapid_velocity": num(a.rapid_velocity)}

        lim = self.limits
        axes = {name: axis(a) for name, a in zip(LINEAR_AXES, lim.axes)}
        axes.update({name: axis(a) for name, a in self.rotary.items()})
        machine = {"name": self.name, "profile": self.profile, "period": self.period}
        if self.extruder:
            machine["extruder"] = True
            axes["e"] = axis(lim.extruder)
        return {
            "source": self.source,
            "machine": machine,
            "path": {"max_velocity": lim.feed, "max_acceleration": lim.accel,
                     "max_jerk": lim.jerk, "max_snap": lim.snap, "rapid_velocity": lim.rapid},
            "tolerance": {"blend": self.tolerances.blend, "chord": self.tolerances.chord},
            "axis": axes,
            "setup": dict(self.setup),
        }


DEFAULT_MACHINE = Machine()


class MachineFileError(Exception):
    """A problem in a machine file, as data: ``file``, 1-based ``line`` and ``col`` (0 when
    unknown), a stable ``code`` (``MACHINE_CODES``), a lower-case ``message`` and the
    ``source`` line (or None). It has the fields of ``gcode.Diagnostic``, so the command
    line renders both the same way."""

    severity = "error"

    def __init__(self, file: str, line: int, col: int, code: str, message: str,
                 source: str | None = None):
        super().__init__(f"{file}:{line}:{col}: {message}")
        self.file, self.line, self.col = file, line, col
        self.code, self.message, self.source = code, message, source


# ---------------------------------------------------------------------------- reading

_PATH_KEYS = {"max_velocity": "feed", "max_acceleration": "accel", "max_jerk": "jerk",
              "max_snap": "snap", "rapid_velocity": "rapid"}
_AXIS_KEYS = {"max_velocity": "velocity", "max_acceleration": "acceleration",
              "max_jerk": "jerk", "max_snap": "snap", "rapid_velocity": "rapid"}
_MACHINE_KEYS = ("name", "profile", "period", "extruder")
EXTRUDER_AXIS = "e"
_TOLERANCE_KEYS = ("blend", "chord")
_TABLES = ("machine", "path", "tolerance", "axis", "setup")


class _Locator:
    """Finds the line and column of a table or key in the TOML text, for messages.

    tomllib reports positions only for syntax errors, so this scans the text for the
    ``[table]`` header and then for ``key =`` below it (or a dotted ``table.key =``).
    Good enough for the files people write; it returns (0, 0, None) when it cannot tell.
    """

    _HEADER = re.compile(r"^\s*\[\s*([A-Za-z0-9_.\"' -]+?)\s*\]")

    def __init__(self, text: str):
        self.lines = text.splitlines()

    @staticmethod
    def _norm(name: str) -> str:
        return ".".join(part.strip().strip("\"'") for part in name.split("."))

    def find(self, table: tuple[str, ...], key: str | None = None):
        table = tuple(t for t in table if t)
        want = ".".join(table)
        current = ""
        header_hit = None
        for number, text in enumerate(self.lines, 1):
            m = self._HEADER.match(text)
            if m:
                current = self._norm(m.group(1))
                if current == want and key is None:
                    return number, text.index("[") + 1, text
                if current == want:
                    header_hit = (number, text.index("[") + 1, text)
                if key is not None and current == ".".join(table + (key,)):
                    return number, text.index("[") + 1, text
                continue
            if key is None:
                continue
            stripped = text.split("#", 1)[0]
            km = re.match(r"^(\s*)([A-Za-z0-9_.\"' -]+?)\s*=", stripped)
            if not km:
                continue
            full = self._norm(km.group(2))
            if current:
                full = current + "." + full
            if full == ".".join(table + (key,)):
                return number, len(km.group(1)) + 1, text
        return header_hit or (0, 0, None)


def _number(value, where: str, fail) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        fail("E603", f"'{where}' must be a number, got {_toml_type(value)}")
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        fail("E604", f"'{where}' must be a finite number greater than 0, got {value!r}")
    return number


def _toml_type(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, int):
        return "an integer"
    return f"a {type(value).__name__}"


def parse_machine(text: str, filename: str = "<machine>") -> Machine:
    """Read a machine file from ``text``; raises ``MachineFileError`` at the first problem."""
    locator = _Locator(text)

    def fail(code, message, table=(), key=None):
        line, col, source = locator.find(table, key) if table else (0, 0, None)
        raise MachineFileError(filename, line, col, code, message, source)

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        message = str(error)
        m = re.search(r"\(at line (\d+), column (\d+)\)", message)
        line, col = (int(m.group(1)), int(m.group(2))) if m else (0, 0)
        message = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", message)
        source = text.splitlines()[line - 1] if 0 < line <= len(text.splitlines()) else None
        raise MachineFileError(filename, line, col, "E601", message[:1].lower() + message[1:],
                               source) from None

    def table(name, allowed):
        value = data.get(name, {})
        if not isinstance(value, dict):
            fail("E603", f"'{name}' must be a table such as [{name}], got {_toml_type(value)}",
                 ("",), name)
        for key in value:
            if key not in allowed:
                what = f"axis '{key}'" if name == "axis" else f"key '{key}' in [{name}]"
                fail("E602", f"unknown {what}; expected one of {', '.join(allowed)}", (name,), key)
        return value

    for name in data:
        if name not in _TABLES:
            if isinstance(data[name], dict):
                fail("E602", f"unknown table [{name}]; expected one of "
                     f"{', '.join('[' + t + ']' for t in _TABLES)}", (name,))
            fail("E602", f"unknown top-level key '{name}'; settings belong in one of the tables "
                 f"{', '.join('[' + t + ']' for t in _TABLES)}", ("",), name)

    machine_table = table("machine", _MACHINE_KEYS)
    name = machine_table.get("name", "")
    if not isinstance(name, str):
        fail("E603", f"'machine.name' must be a string, got {_toml_type(name)}", ("machine",), "name")
    profile = machine_table.get("profile", DEFAULT_PROFILE)
    if not isinstance(profile, str):
        fail("E603", f"'machine.profile' must be a string, got {_toml_type(profile)}",
             ("machine",), "profile")
    if profile not in FAMILIES:
        fail("E605", f"unknown profile '{profile}'; expected one of {', '.join(FAMILIES)}",
             ("machine",), "profile")
    period = DEFAULT_PERIOD
    if "period" in machine_table:
        period = _number(machine_table["period"], "machine.period",
                         lambda c, m: fail(c, m, ("machine",), "period"))

    extruder = machine_table.get("extruder", False)
    if not isinstance(extruder, bool):
        fail("E603", f"'machine.extruder' must be true or false, got {_toml_type(extruder)}",
             ("machine",), "extruder")

    path_table = table("path", tuple(_PATH_KEYS))
    path_values = {}
    for key, attr in _PATH_KEYS.items():
        if key in path_table:
            path_values[attr] = _number(path_table[key], f"path.{key}",
                                        lambda c, m, key=key: fail(c, m, ("path",), key))

    tol_table = table("tolerance", _TOLERANCE_KEYS)
    tol_values = {}
    for key in _TOLERANCE_KEYS:
        if key in tol_table:
            tol_values[key] = _number(tol_table[key], f"tolerance.{key}",
                                      lambda c, m, key=key: fail(c, m, ("tolerance",), key))

    axis_table = table("axis", LINEAR_AXES + ROTARY_AXES + (EXTRUDER_AXIS,))
    axes: dict[str, AxisLimits] = {}
    for axis_name in LINEAR_AXES + ROTARY_AXES + (EXTRUDER_AXIS,):
        if axis_name not in axis_table:
            continue
        entry = axis_table[axis_name]
        where = ("axis", axis_name)
        if not isinstance(entry, dict):
            fail("E603", f"'axis.{axis_name}' must be a table such as [axis.{axis_name}], got "
                 f"{_toml_type(entry)}", ("axis",), axis_name)
        for key in entry:
            if key not in _AXIS_KEYS:
                fail("E602", f"unknown key '{key}' in [axis.{axis_name}]; expected one of "
                     f"{', '.join(_AXIS_KEYS)}", where, key)
        values = {}
        for key, attr in _AXIS_KEYS.items():
            if key in entry:
                values[attr] = _number(entry[key], f"axis.{axis_name}.{key}",
                                       lambda c, m, key=key, where=where: fail(c, m, where, key))
        if axis_name == EXTRUDER_AXIS:  # what the file leaves out keeps its default
            values = {f.name: getattr(DEFAULT_EXTRUDER, f.name) for f in fields(AxisLimits)
                      if f.name != "rapid"} | values
        axes[axis_name] = AxisLimits(**values)

    setup_table = table("setup", SETUP_KEYS)
    try:
        settings = settings_from_setup(setup_table, os.path.dirname(filename) or ".")
    except SetupError as error:
        fail(error.code, error.message, ("setup",), error.key)

    limits = DEFAULT_LIMITS.with_overrides(
        **path_values, axes=tuple(axes.get(a, UNLIMITED_AXIS) for a in LINEAR_AXES),
        rotary=tuple(axes.get(a, UNLIMITED_AXIS) for a in ROTARY_AXES),
        extruder=axes.get(EXTRUDER_AXIS, DEFAULT_EXTRUDER))
    return Machine(
        limits=limits,
        profile=profile,
        period=period,
        tolerances=Tolerances(**tol_values),
        rotary={a: axes[a] for a in ROTARY_AXES if a in axes},
        name=name,
        source=filename,
        settings=settings,
        setup=dict(setup_table),
        extruder=extruder,
    )


def load_machine(path: str | os.PathLike) -> Machine:
    """Read the machine file at ``path``; raises ``MachineFileError`` or ``OSError``."""
    with open(path, "rb") as handle:
        data = handle.read()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise MachineFileError(os.fspath(path), 0, 0, "E601",
                               f"machine file is not UTF-8 text ({error.reason})") from None
    return parse_machine(text, os.fspath(path))
