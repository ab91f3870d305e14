"""Settings: what a part program is read against -- offsets, positions, tools, limits.

What lives here: ``Settings`` (a frozen record with defaults that match a LinuxCNC
machine with an empty parameter file), ``ToolEntry`` and ``read_tool_table`` (LinuxCNC's
tool table format), and ``settings_from_setup``, which turns the ``[setup]`` table of a
machine file into ``Settings``. What does not: reading the machine file itself
(``planner.limits``), or using the values (``interpreter``).

Every length is in mm, in machine coordinates, whatever units the program uses. Each
position or offset is (x, y, z), or (x, y, z, a, b, c) with the rotary axes in degrees
(missing a, b, c are 0).

=========================  ==========================================================
``work_offsets``           ``{1: (x, y, z), ...}``: the origins of G54 (1) ... G59.3 (9)
                           in machine coordinates; missing ones are (0, 0, 0). LinuxCNC
                           keeps them in parameters #5221-#5390.
``coordinate_system``      1..9: the system in force at the start (1 = G54).
``g92_offset``             (x, y, z): the G92 offset in force at the start (#5211-#5213;
                           LinuxCNC keeps it across runs).
``g28_position``           (x, y, z): where G28 goes, machine coordinates (#5161-#5163).
``g30_position``           (x, y, z): where G30 goes (#5181-#5183).
``start``                  (x, y, z): the machine position when the program starts.
``tool_table``             ``{tool number: ToolEntry}``, or None for none: then G43 uses
                           an offset of 0 and says so in a warning (W105).
``tool``                   the tool in the spindle at the start (``M6`` changes it).
``max_loop_iterations``    how many times loops may jump back, over the whole program,
                           before reading stops with E505 (a loop that never ends).
``subroutine_path``        folders searched for ``<name>.ngc`` when a program calls a
                           subroutine it does not define (then the program's own folder).
``extruder``               True: E words are a linear extruder axis in mm (3-D printer
                           programs: M82/M83, G92 E, E-only moves; see ``interpreter``);
                           False (the default, as LinuxCNC): E words are an error (E202).
=========================  ==========================================================
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field, fields
from types import MappingProxyType

Vec = tuple[float, float, float]
_ZERO: Vec = (0.0, 0.0, 0.0)


def _vec(v) -> Vec:
    """(x, y, z) or (x, y, z, a, b, c) as floats (a, b, c in degrees)."""
    values = tuple(float(c) for c in v)
    if len(values) not in (3, 6):
        raise ValueError(f"expected 3 values (x, y, z) or 6 (x, y, z, a, b, c), got "
                         f"{len(values)}")
    return values


@dataclass(frozen=True)
class ToolEntry:
    """One tool: its length offsets along X, Y, Z (mm) and its diameter (mm)."""

    number: int
    offset: Vec = _ZERO
    diameter: float = 0.0
    pocket: int | None = None
    comment: str = ""


@dataclass(frozen=True)
class Settings:
    """What a part program is read against (see the module docstring for each field)."""

    work_offsets: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    coordinate_system: int = 1
    g92_offset: Vec = _ZERO
    g28_position: Vec = _ZERO
    g30_position: Vec = _ZERO
    start: Vec = _ZERO
    tool_table: MappingProxyType | None = None
    tool: int = 0
    max_loop_iterations: int = 1_000_000
    subroutine_path: tuple[str, ...] = ()
    extruder: bool = False

    def __post_init__(self):
        # Accept plain dicts, but keep the record immutable.
        if not isinstance(self.work_offsets, MappingProxyType):
            object.__setattr__(self, "work_offsets", MappingProxyType(
                {int(k): _vec(v) for k, v in dict(self.work_offsets).items()}))
        if self.tool_table is not None and not isinstance(self.tool_table, MappingProxyType):
            object.__setattr__(self, "tool_table", MappingProxyType(dict(self.tool_table)))
        for name in ("g92_offset", "g28_position", "g30_position", "start"):
            object.__setattr__(self, name, _vec(getattr(self, name)))
        if not 1 <= self.coordinate_system <= 9:
            raise ValueError(f"coordinate_system {self.coordinate_system}: expected 1 (G54) "
                             "to 9 (G59.3)")
        if any(not 1 <= k <= 9 for k in self.work_offsets):
            raise ValueError("work_offsets keys: expected 1 (G54) to 9 (G59.3)")
        object.__setattr__(self, "subroutine_path",
                           tuple(os.fspath(p) for p in self.subroutine_path))
        if self.max_loop_iterations < 0:
            raise ValueError("max_loop_iterations must be >= 0")

    def __reduce__(self):
        # A mapping proxy does not pickle (worker processes get Settings with their job).
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values["work_offsets"] = dict(self.work_offsets)
        if self.tool_table is not None:
            values["tool_table"] = dict(self.tool_table)
        return (_settings, (values,))


def _settings(values: dict) -> Settings:
    return Settings(**values)


DEFAULT = Settings()


_TOOL_WORD = re.compile(r"([A-Za-z])\s*([-+]?(?:\d+\.?\d*|\.\d+))")


def read_tool_table(path: str | os.PathLike, units: str = "mm") -> dict[int, ToolEntry]:
    """A LinuxCNC tool table (``T1 P1 Z0.5 D3.175 ;comment`` per line) as ToolEntries.

    ``units`` is what the file's numbers are in ("mm" or "inch"; LinuxCNC uses the
    machine's units). X, Y, Z give the offsets, D the diameter, P the pocket; the other
    words (A B C U V W I J Q) are read and ignored. Raises ``ValueError`` naming the line
    of a malformed entry.
    """
    scale = {"mm": 1.0, "inch": 25.4}[units]
    table: dict[int, ToolEntry] = {}
    with open(path, encoding="utf-8", errors="replace") as handle:
        for number, raw in enumerate(handle, 1):
            text, _, comment = raw.partition(";")
            if not text.strip():
                continue
            words: dict[str, float] = {}
            rest = _TOOL_WORD.sub(lambda m: words.__setitem__(m[1].upper(), float(m[2])) or "",
                                  text)
            if rest.strip() or "T" not in words:
                raise ValueError(f"{os.fspath(path)}:{number}: not a tool table entry "
                                 f"(expected 'T<n> P<n> Z<offset> D<diameter> ;comment'): "
                                 f"{raw.rstrip()!r}")
            tool = int(words["T"])
            table[tool] = ToolEntry(
                number=tool,
                offset=(words.get("X", 0.0) * scale, words.get("Y", 0.0) * scale,
                        words.get("Z", 0.0) * scale),
                diameter=words.get("D", 0.0) * scale,
                pocket=int(words["P"]) if "P" in words else None,
                comment=comment.strip())
    return table


# -- the [setup] table of a machine file -----------------------------------------------------
#: Keys of a machine file's ``[setup]`` table (``settings_from_setup``).
WORK_OFFSET_KEYS = ("g54", "g55", "g56", "g57", "g58", "g59", "g59_1", "g59_2", "g59_3")
SETUP_KEYS = ("coordinate_system",) + WORK_OFFSET_KEYS + (
    "g92", "g28", "g30", "start", "tool_table", "tool_table_units", "tool",
    "max_loop_iterations", "subroutine_path")
_SYSTEM_NAMES = {f"G{key[1:].replace('_', '.').upper()}": k
                 for k, key in enumerate(WORK_OFFSET_KEYS, 1)}


class SetupError(ValueError):
    """A bad value in a ``[setup]`` table: ``key``, the machine file ``code`` and ``message``."""

    def __init__(self, key: str, code: str, message: str):
        super().__init__(message)
        self.key, self.code, self.message = key, code, message


def _setup_vector(key: str, value) -> Vec:
    if not isinstance(value, list) or len(value) not in (3, 6) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise SetupError(key, "E603", f"'setup.{key}' must be an array of 3 numbers (x, y, z "
                         "mm) or 6 (x, y, z mm, a, b, c degrees)")
    if not all(abs(float(v)) < 1e9 for v in value):
        raise SetupError(key, "E604", f"'setup.{key}' must hold finite numbers within 1e9")
    return _vec(value)


def settings_from_setup(table: dict, base: str | os.PathLike = ".") -> Settings:
    """``Settings`` from a machine file's ``[setup]`` table (see the README's machine file).

    Positions and offsets are arrays in mm (and degrees for a, b, c), machine
    coordinates; ``tool_table`` is a LinuxCNC tool table, relative to ``base`` (the
    machine file's folder), in ``tool_table_units`` ("mm", the default, or "inch").
    Raises ``SetupError``.
    """
    values: dict = {}
    offsets = {k: _setup_vector(key, table[key])
               for k, key in enumerate(WORK_OFFSET_KEYS, 1) if key in table}
    if offsets:
        values["work_offsets"] = offsets
    for key, name in (("g92", "g92_offset"), ("g28", "g28_position"),
                      ("g30", "g30_position"), ("start", "start")):
        if key in table:
            values[name] = _setup_vector(key, table[key])
    if "coordinate_system" in table:
        system = table["coordinate_system"]
        number = _SYSTEM_NAMES.get(system.upper()) if isinstance(system, str) else None
        if number is None:
            raise SetupError("coordinate_system", "E603", "'setup.coordinate_system' must be "
                             f"one of {', '.join(_SYSTEM_NAMES)}, got {system!r}")
        values["coordinate_system"] = number
    for key in ("tool", "max_loop_iterations"):
        if key in table:
            value = table[key]
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise SetupError(key, "E603", f"'setup.{key}' must be a whole number >= 0, "
                                 f"got {value!r}")
            values[key] = value
    units = table.get("tool_table_units", "mm")
    if units not in ("mm", "inch"):
        raise SetupError("tool_table_units", "E603", "'setup.tool_table_units' must be "
                         f"\"mm\" or \"inch\", got {units!r}")
    if "tool_table" in table:
        name = table["tool_table"]
        if not isinstance(name, str):
            raise SetupError("tool_table", "E603", "'setup.tool_table' must be a file name")
        path = os.path.join(os.fspath(base), name)
        try:
            values["tool_table"] = read_tool_table(path, units)
        except OSError as error:
            raise SetupError("tool_table", "E606", f"cannot read the tool table {path}: "
                             f"{error.strerror or error}") from None
        except ValueError as error:
            raise SetupError("tool_table", "E606", str(error)) from None
    if "subroutine_path" in table:
        folders = table["subroutine_path"]
        if isinstance(folders, str):
            folders = [folders]
        if not isinstance(folders, list) or not all(isinstance(f, str) for f in folders):
            raise SetupError("subroutine_path", "E603", "'setup.subroutine_path' must be a "
                             "folder name or an array of them")
        values["subroutine_path"] = tuple(os.path.join(os.fspath(base), f) for f in folders)
    return Settings(**values)
