"""Parameters: numbered ``#1``-``#5601`` and named ``#<name>``, with LinuxCNC's scopes.

What lives here: ``Parameters``, the store an expression reads and a parameter setting
writes, with its call frames. What does not: reading expressions (``expr``) or deciding
what a parameter means to the machine (``interpreter``, which keeps the work offsets,
G28/G30 positions and G92 offset here, in the numbers LinuxCNC uses for them).

Scopes (LinuxCNC 2.9, checked with rs274): ``#1``-``#30`` belong to the current
subroutine call (a call sets them from its arguments, the rest to 0, and the return
restores the caller's); other numbered parameters are global. A named parameter is local
to the call it is set in (at the top level, to the top level) unless its name starts
with ``_``, which makes it global. Reading an undefined named parameter is an error,
except on a line that sets it before the read (``#<n> = [#<n> + 1]`` starts from 0, as
in rs274). ``#0`` and numbers above 5601 are out of range. Names are lower case with
blanks removed (the lexer does that).

System parameters kept here (machine units, mm): ``#5161``-``#5163`` G28 position,
``#5181``-``#5183`` G30 position, ``#5210`` G92 on, ``#5211``-``#5213`` G92 offset,
``#5220`` coordinate system (1-9), ``#5221``+20k to ``#5223``+20k the G54..G59.3 origins
(k = 0..8) and ``#5230``+20k their rotation; the A, B, C parts (degrees) follow each X,
Y, Z triple (``#5164``-``#5166``, ``#5184``-``#5186``, ``#5214``-``#5216``, ``#5224``+20k
to ``#5226``+20k). Read only and computed from the interpreter: ``#5400`` tool,
``#5401``-``#5403`` tool offset, ``#5420``-``#5425`` position X Y Z A B C (program
coordinates and units), and the predefined ``#<_...>`` names (``_x``, ``_metric``,
``_coord_system``, ``_value``, ... see ``PREDEFINED``).
"""

from __future__ import annotations

import math

from .expr import EvalError, Name, Number, Target, evaluate

MAX_NUMBER = 5601
#: Numbered parameters the interpreter computes; a program may not set them.
READ_ONLY = range(5399, 5429)


class Frame:
    """One subroutine call: ``args`` (``#1``-``#30``) and the named locals."""

    __slots__ = ("args", "names")

    def __init__(self, args: list[float] | None = None):
        self.args = args if args is not None else [0.0] * 30
        self.names: dict[str, float] = {}


def _integer(value: float, col: int, what: str) -> int:
    """rs274ngc read_integer_value: within 0.0001 of a whole number."""
    n = math.floor(value)
    frac = value - n
    if frac > 0.9999:
        n += 1
    elif frac > 0.0001:
        raise EvalError(col, "E313", f"non-integer value {value:g} for {what}: expected a "
                        "whole number")
    return int(n)


def _position(axis: int):
    return lambda i: i.program_position()[axis]


def _rotary(axis: int):
    return lambda i: i.program_rotary()[axis]


#: Predefined read-only named parameters (LinuxCNC 2.9), computed from the interpreter.
PREDEFINED = {
    "_vmajor": lambda i: 2.9, "_vminor": lambda i: 0.0,
    "_line": lambda i: float(i.line),
    "_motion_mode": lambda i: i.motion_mode_number(),
    "_plane": lambda i: float(i.plane * 10),
    "_ccomp": lambda i: 400.0,
    "_metric": lambda i: 0.0 if i.inch else 1.0,
    "_imperial": lambda i: 1.0 if i.inch else 0.0,
    "_absolute": lambda i: 1.0 if i.absolute else 0.0,
    "_incremental": lambda i: 0.0 if i.absolute else 1.0,
    "_inverse_time": lambda i: 1.0 if i.inverse_time else 0.0,
    "_units_per_minute": lambda i: 0.0 if i.inverse_time else 1.0,
    "_units_per_rev": lambda i: 0.0,
    "_coord_system": lambda i: i.coord_system_number(),
    "_tool_offset": lambda i: 1.0 if i.tool_offset_on else 0.0,
    "_retract_r_plane": lambda i: 0.0 if i.retract_old_z else 1.0,
    "_retract_old_z": lambda i: 1.0 if i.retract_old_z else 0.0,
    "_spindle_rpm_mode": lambda i: 1.0, "_spindle_css_mode": lambda i: 0.0,
    "_ijk_absolute_mode": lambda i: 1.0 if i.arc_absolute else 0.0,
    "_lathe_diameter_mode": lambda i: 0.0, "_lathe_radius_mode": lambda i: 1.0,
    "_spindle_on": lambda i: 1.0 if i.spindle != 0 else 0.0,
    "_spindle_cw": lambda i: 1.0 if i.spindle >= 0 else 0.0,
    "_mist": lambda i: 1.0 if i.mist else 0.0,
    "_flood": lambda i: 1.0 if i.flood else 0.0,
    "_speed_override": lambda i: 1.0, "_feed_override": lambda i: 1.0,
    "_adaptive_feed": lambda i: 0.0, "_feed_hold": lambda i: 0.0,
    "_feed": lambda i: i.feed_word, "_rpm": lambda i: i.speed,
    "_x": _position(0), "_y": _position(1), "_z": _position(2),
    "_a": _rotary(0), "_b": _rotary(1), "_c": _rotary(2),
    "_u": lambda i: 0.0, "_v": lambda i: 0.0, "_w": lambda i: 0.0,
    "_abs_x": lambda i: i.xyz[0] / i.unit, "_abs_y": lambda i: i.xyz[1] / i.unit,
    "_abs_z": lambda i: i.xyz[2] / i.unit,
    "_abs_a": lambda i: i.abc[0], "_abs_b": lambda i: i.abc[1], "_abs_c": lambda i: i.abc[2],
    "_current_tool": lambda i: float(i.tool), "_current_pocket": lambda i: float(i.tool),
    "_selected_tool": lambda i: float(i.selected_tool),
    "_selected_pocket": lambda i: float(i.selected_tool),
    "_value": lambda i: i.params.value, "_value_returned": lambda i: i.params.value_returned,
    "_task": lambda i: 0.0,
    "_call_level": lambda i: float(len(i.params.frames) - 1),
    "_remap_level": lambda i: 0.0,
}


class Parameters:
    """The parameters of one run; ``interp`` answers the computed ones."""

    def __init__(self, interp, initial: dict[int, float] | None = None):
        self.interp = interp
        self.numbered: dict[int, float] = dict(initial or {})
        self.names: dict[str, float] = {}  # globals: names starting with "_"
        self.frames = [Frame()]
        self.value = 0.0  # #<_value>: what the last subroutine returned
        self.value_returned = 0.0

    # -- reading (expressions call these) ---------------------------------------------
    def read_number(self, index: float, col: int) -> float:
        n = self.number(index, col)
        if n <= 30:
            return self.frames[-1].args[n - 1]
        if n in READ_ONLY:
            return self.interp.system_parameter(n)
        return self.numbered.get(n, 0.0)

    def read_name(self, name: str, col: int) -> float:
        if name[0] == "_":
            fn = PREDEFINED.get(name)
            if fn is not None:
                return fn(self.interp)
            value = self.names.get(name)
        else:
            value = self.frames[-1].names.get(name)
        if value is None:
            raise EvalError(col, "E312", f"named parameter #<{name}> not defined: set it "
                            f"before reading it (#<{name}> = ...)")
        return value

    def exists(self, name: str) -> float:
        if name[0] == "_":
            return 1.0 if name in PREDEFINED or name in self.names else 0.0
        return 1.0 if name in self.frames[-1].names else 0.0

    def number(self, index: float, col: int) -> int:
        n = _integer(index, col, "a parameter number")
        if not 1 <= n <= MAX_NUMBER:
            raise EvalError(col, "E312", f"parameter number #{n} out of range: expected 1 "
                            f"to {MAX_NUMBER}")
        return n

    # -- setting ------------------------------------------------------------------------
    def target(self, target: Target) -> int | str:
        """The key a parameter setting writes to, checked (and a new name created at 0)."""
        if target.__class__ is Name:
            name = target.name
            if name[0] == "_":
                if name in PREDEFINED:
                    raise EvalError(target.col, "E312", f"cannot assign to read-only "
                                    f"parameter #<{name}>")
                self.names.setdefault(name, 0.0)
            else:
                self.frames[-1].names.setdefault(name, 0.0)
            return name
        n = self.number(evaluate(target.index, self), target.col)
        if n in READ_ONLY:
            raise EvalError(target.col, "E312", f"parameter #{n} is read-only: the "
                            "interpreter sets it")
        return n

    def store(self, key: int | str, value: float) -> None:
        if key.__class__ is str:
            if key[0] == "_":
                self.names[key] = value
            else:
                self.frames[-1].names[key] = value
        elif key <= 30:
            self.frames[-1].args[key - 1] = value
        else:
            self.numbered[key] = value

    # -- calls --------------------------------------------------------------------------
    def call(self, args: list[float]) -> None:
        self.frames.append(Frame(args + [0.0] * (30 - len(args))))

    def ret(self, value: float | None) -> None:
        self.frames.pop()
        if value is None:  # rs274: a return without a value leaves #<_value> 0
            self.value = 0.0
            self.value_returned = 0.0
        else:
            self.value = value
            self.value_returned = 1.0


def integer(value: float, col: int, what: str) -> int:
    """``value`` as a whole number within LinuxCNC's 0.0001 (raises ``EvalError``)."""
    return _integer(value, col, what)


__all__ = ["Frame", "Number", "Parameters", "PREDEFINED", "integer"]
