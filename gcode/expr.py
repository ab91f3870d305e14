"""Expressions and parameters: ``[...]``, ``#1``, ``#<name>``, as LinuxCNC reads them.

What lives here: reading a value (number, ``[expression]``, parameter, unary sign,
function) from a line that ``lexer`` has compacted (blanks and comments removed, lower
case) into a small tree of ``Expr`` nodes, and evaluating that tree against a parameter
store (``params.Parameters``). What does not: what a word's value means
(``interpreter``), or which parameters exist (``params``).

Grammar (rs274ngc ``read_real_value`` and ``read_real_expression``)::

    value      = number | "[" binary "]" | "#" parameter | ("+" | "-") value | function
    binary     = value { operator value }      (operators are left-associative)
    parameter  = "<" name ">" | value          (the value must be a whole number)
    function   = name "[" binary "]"  |  "atan" "[" binary "]" "/" "[" binary "]"
               | "exists" "[" "#" "<" name ">" "]"

Operators, from the tightest: ``**``; ``*`` ``/`` ``mod``; ``+`` ``-``; ``eq`` ``ne``
``gt`` ``ge`` ``lt`` ``le``; ``and`` ``or`` ``xor``. A sign binds tighter than any
operator (``-2**2`` is 4). Functions: ``abs acos asin atan cos exp fix fup ln round sin
sqrt tan exists``; angles are in degrees. ``eq`` and ``ne`` compare with LinuxCNC's
tolerance 0.0001; the other comparisons are exact; ``and``, ``or``, ``xor`` take any
non-zero value as true and give 1 or 0. ``a mod b`` is ``fmod`` made non-negative by
adding ``|b|``; ``round`` rounds halves away from zero; ``fix`` is floor, ``fup`` ceiling.
Every result must be a finite number (LinuxCNC: "calculation resulted in 'infinity'").

A value that needs no parameter is folded to a float while reading, so ``X[0.5*25.4]``
costs nothing at run time.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from .diagnostics import CODES

#: ``eq`` / ``ne`` tolerance (rs274ngc TOLERANCE_EQUAL).
TOLERANCE_EQUAL = 0.0001


class _LocatedError(Exception):
    """An error at column ``col`` (1-based) of a line, with its diagnostic code."""

    def __init__(self, col: int, code: str, message: str):
        assert code in CODES, code
        super().__init__(message)
        self.col = col
        self.code = code
        self.message = message


class LexError(_LocatedError):
    """Malformed text at ``col`` (1-based); the parser turns it into a ``Diagnostic``.

    (Defined here, and used by ``lexer``, because reading a value can fail here.)
    """


class EvalError(_LocatedError):
    """An expression could not be evaluated; ``col`` locates the operator or parameter."""


#: Limits that keep reading and evaluating within Python's recursion limit: how deep
#: values may nest while they are read (brackets, signs, parameters, functions), and how
#: deep the tree of operations may grow (a sum of 1,000 terms is 1,000 deep).
MAX_NESTING = 100
MAX_DEPTH = 400


class Expr:
    """A value to compute when its block runs: ``expr(params) -> float``.

    ``text`` is the source text (blanks removed), ``col`` its 1-based column, ``depth``
    the depth of its tree of operations.
    """

    __slots__ = ("fn", "text", "col", "depth")

    def __init__(self, fn: Callable, text: str, col: int, depth: int = 1):
        self.fn = fn
        self.text = text
        self.col = col
        self.depth = depth

    def __call__(self, params) -> float:
        return self.fn(params)

    def __repr__(self) -> str:
        return f"Expr({self.text!r})"


Value = float | Expr


class Name:
    """A named parameter ``#<name>`` (``name`` lower case, blanks removed)."""

    __slots__ = ("name", "col")

    def __init__(self, name: str, col: int):
        self.name = name
        self.col = col


class Number:
    """A numbered parameter ``#n``; ``index`` is a float or an ``Expr``."""

    __slots__ = ("index", "col")

    def __init__(self, index: Value, col: int):
        self.index = index
        self.col = col


Target = Name | Number


def _ev(v: Value, params) -> float:
    return v if v.__class__ is float else v.fn(params)


def _finite(x: float, col: int) -> float:
    if x != x:
        raise EvalError(col, "E311", "calculation resulted in 'not a number'")
    if x in (math.inf, -math.inf):
        raise EvalError(col, "E311", "calculation resulted in 'infinity'")
    return x


# -- operators ------------------------------------------------------------------------
def _pow(a: float, b: float, col: int) -> float:
    if a < 0.0 and b != math.floor(b):
        raise EvalError(col, "E311", f"attempt to raise negative to non-integer power: "
                        f"{a:g} ** {b:g}")
    try:
        return math.pow(a, b)
    except ZeroDivisionError:
        raise EvalError(col, "E311", "calculation resulted in 'infinity': 0 to a negative "
                        "power") from None
    except (OverflowError, ValueError):
        raise EvalError(col, "E311", "calculation resulted in 'infinity'") from None


def _div(a: float, b: float, col: int) -> float:
    if b == 0.0:
        raise EvalError(col, "E311", "attempt to divide by zero")
    return a / b


def _mod(a: float, b: float, col: int) -> float:
    if b == 0.0:
        raise EvalError(col, "E311", "calculation resulted in 'not a number': mod by zero")
    r = math.fmod(a, b)
    return r + abs(b) if r < 0.0 else r


_BINARY: dict[str, tuple[int, Callable[[float, float, int], float]]] = {
    "**": (4, _pow),
    "*": (3, lambda a, b, c: a * b),
    "/": (3, _div),
    "mod": (3, _mod),
    "+": (2, lambda a, b, c: a + b),
    "-": (2, lambda a, b, c: a - b),
    "eq": (1, lambda a, b, c: 1.0 if abs(a - b) < TOLERANCE_EQUAL else 0.0),
    "ne": (1, lambda a, b, c: 1.0 if abs(a - b) >= TOLERANCE_EQUAL else 0.0),
    "gt": (1, lambda a, b, c: 1.0 if a > b else 0.0),
    "ge": (1, lambda a, b, c: 1.0 if a >= b else 0.0),
    "lt": (1, lambda a, b, c: 1.0 if a < b else 0.0),
    "le": (1, lambda a, b, c: 1.0 if a <= b else 0.0),
    "and": (0, lambda a, b, c: 1.0 if (a != 0.0 and b != 0.0) else 0.0),
    "or": (0, lambda a, b, c: 1.0 if (a != 0.0 or b != 0.0) else 0.0),
    "xor": (0, lambda a, b, c: 1.0 if ((a != 0.0) != (b != 0.0)) else 0.0),
}
_WORD_OPS = ("mod", "and", "xor", "eq", "ne", "gt", "ge", "lt", "le", "or")


# -- functions ------------------------------------------------------------------------
def _asin(x: float, col: int) -> float:
    if not -1.0 <= x <= 1.0:
        raise EvalError(col, "E311", f"argument to asin out of range: {x:g}, expected -1 to 1")
    return math.degrees(math.asin(x))


def _acos(x: float, col: int) -> float:
    if not -1.0 <= x <= 1.0:
        raise EvalError(col, "E311", f"argument to acos out of range: {x:g}, expected -1 to 1")
    return math.degrees(math.acos(x))


def _sqrt(x: float, col: int) -> float:
    if x < 0.0:
        raise EvalError(col, "E311", f"negative argument to sqrt: {x:g}")
    return math.sqrt(x)


def _ln(x: float, col: int) -> float:
    if x <= 0.0:
        raise EvalError(col, "E311", f"zero or negative argument to ln: {x:g}")
    return math.log(x)


def _exp(x: float, col: int) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        raise EvalError(col, "E311", "calculation resulted in 'infinity'") from None


def _round(x: float, col: int) -> float:
    return float(math.copysign(math.floor(abs(x) + 0.5), x))


def _trig(fn: Callable[[float], float]) -> Callable[[float, int], float]:
    return lambda x, col: fn(math.radians(x))


_UNARY: dict[str, Callable[[float, int], float]] = {
    "abs": lambda x, col: abs(x),
    "acos": _acos,
    "asin": _asin,
    "cos": _trig(math.cos),
    "exp": _exp,
    "fix": lambda x, col: float(math.floor(x)),
    "fup": lambda x, col: float(math.ceil(x)),
    "ln": _ln,
    "round": _round,
    "sin": _trig(math.sin),
    "sqrt": _sqrt,
    "tan": _trig(math.tan),
}
FUNCTIONS = frozenset(_UNARY) | {"atan", "exists"}


# -- reading ---------------------------------------------------------------------------
class Reader:
    """Reads values from ``text``, a compacted line; ``cols[i]`` is the source column of
    ``text[i]`` (1-based), and ``source`` the original line (for the text of values)."""

    def __init__(self, text: str, cols: list[int], source: str):
        self.text = text
        self.cols = cols
        self.source = source
        self.n = len(text)
        self.nesting = 0

    def col(self, i: int) -> int:
        cols = self.cols
        if i < len(cols):
            return cols[i]
        return (cols[-1] + 1) if cols else 1

    def span(self, i: int, j: int) -> str:
        """The source text of ``text[i:j]`` without blanks (comments dropped)."""
        return self.text[i:j]

    def error(self, i: int, message: str, code: str = "E110") -> LexError:
        return LexError(self.col(i), code, message)

    # value = number | [binary] | #parameter | sign value | function
    def value(self, i: int, what: str, need_col: int | None = None) -> tuple[Value, int]:
        """The value starting at ``text[i]``; ``what`` names it in errors ("word 'X'").

        With ``need_col``, a missing value is E102 at that column (a word letter with no
        number); otherwise it is a malformed expression (E110) where the value should be.
        """
        self.nesting += 1
        try:
            return self._value(i, what, need_col)
        finally:
            self.nesting -= 1

    def _value(self, i: int, what: str, need_col: int | None) -> tuple[Value, int]:
        text = self.text
        if i >= self.n or text[i] in "]=/*":
            raise self._missing(i, what, need_col)
        if self.nesting > MAX_NESTING:
            raise self.error(i, f"expression nested more than {MAX_NESTING} deep")
        c = text[i]
        if c in "0123456789.":
            return self.number(i, what, need_col)
        if c == "[":
            return self.bracket(i)
        if c == "#":
            return self.parameter(i)
        if c == "-" or c == "+":
            v, j = self.value(i + 1, what, need_col)
            if c == "+":
                return v, j
            if v.__class__ is float:
                return -v, j
            fn = v.fn
            return self._expr(lambda p: -fn(p), i, j, v), j
        if "a" <= c <= "z":
            return self.function(i, what, need_col)
        raise self._missing(i, what, need_col)

    def _missing(self, i: int, what: str, need_col: int | None) -> LexError:
        if need_col is not None:
            return LexError(need_col, "E102", f"{what} needs a number")
        found = f"found '{self.text[i]}'" if i < self.n else "found the end of the line"
        return self.error(i, f"{what} needs a value: {found}, expected a number, '[', '#' "
                          "or a function")

    def number(self, i: int, what: str, need_col: int | None = None) -> tuple[float, int]:
        text = self.text
        j = i
        while j < self.n and text[j] in "0123456789.":
            j += 1
        digits = text[i:j]
        if digits.count(".") > 1:
            raise LexError(need_col or self.col(i), "E105", f"malformed number '{digits}' in {what}: "
                           "expected at most one decimal point")
        if digits == ".":
            raise self._missing(i, what, need_col)
        value = float(digits)
        if not math.isfinite(value):
            raise LexError(self.col(i), "E105", f"number in {what} is too large: "
                           f"'{digits[:20]}...'")
        return value, j

    def _expr(self, fn: Callable, i: int, j: int, *children: Value) -> Expr:
        depth = 1 + max((c.depth for c in children if c.__class__ is Expr), default=0)
        if depth > MAX_DEPTH:
            raise self.error(i, f"expression too long: more than {MAX_DEPTH} operations "
                             "deep")
        return Expr(fn, self.span(i, j), self.col(i), depth)

    def bracket(self, i: int) -> tuple[Value, int]:
        """``[binary]`` starting at ``text[i] == '['``."""
        v, j = self.binary(i + 1, 0)
        if j >= self.n:
            raise self.error(i, "unclosed expression: '[' has no matching ']'")
        if self.text[j] != "]":
            raise self.error(j, f"unknown operation '{self._word_at(j)}' in expression: "
                             "expected an operator (+ - * / ** mod eq ne gt ge lt le and or "
                             "xor) or ']'")
        return v, j + 1

    def _word_at(self, j: int) -> str:
        text = self.text
        k = j + 1
        if text[j].isalpha():
            while k < self.n and text[k].isalpha():
                k += 1
        return text[j:k]

    def _operator(self, j: int) -> tuple[str, int] | None:
        text = self.text
        if j >= self.n:
            return None
        c = text[j]
        if c == "*":
            return ("**", j + 2) if text.startswith("**", j) else ("*", j + 1)
        if c in "/+-":
            return c, j + 1
        if "a" <= c <= "z":
            for op in _WORD_OPS:
                if text.startswith(op, j):
                    return op, j + len(op)
        return None

    def binary(self, i: int, min_prec: int) -> tuple[Value, int]:
        left, j = self.value(i, "expression")
        while True:
            found = self._operator(j)
            if found is None:
                return left, j
            op, k = found
            prec, fn = _BINARY[op]
            if prec < min_prec:
                return left, j
            right, k = self.binary(k, prec + 1)
            col = self.col(j)
            if left.__class__ is float and right.__class__ is float:
                try:
                    left = _finite(fn(left, right, col), col)
                    j = k
                    continue
                except EvalError:
                    pass  # reported when (and if) the block runs
            left = self._expr(_binary_node(fn, left, right, col), i, k, left, right)
            j = k

    def parameter(self, i: int) -> tuple[Value, int]:
        """A parameter read ``#...`` starting at ``text[i] == '#'``."""
        target, j = self.target(i)
        if target.__class__ is Name:
            name = target.name
            return self._expr(lambda p: p.read_name(name, target.col), i, j), j
        index = target.index
        col = target.col
        if index.__class__ is float:
            return self._expr(lambda p: p.read_number(index, col), i, j), j
        return self._expr(lambda p: p.read_number(index.fn(p), col), i, j, index), j

    def target(self, i: int) -> tuple[Target, int]:
        """The parameter named after the ``#`` at ``text[i]``."""
        text = self.text
        col = self.col(i)
        j = i + 1
        if j < self.n and text[j] == "<":
            close = text.find(">", j + 1)
            if close < 0:
                raise self.error(i, "named parameter not terminated: '#<' has no '>'")
            name = text[j + 1:close]
            if not name:
                raise self.error(i, "named parameter with an empty name '#<>'")
            return Name(name, col), close + 1
        index, j = self.value(j, "parameter '#'")
        return Number(index, col), j

    def function(self, i: int, what: str, need_col: int | None = None) -> tuple[Value, int]:
        text = self.text
        j = i
        while j < self.n and "a" <= text[j] <= "z":
            j += 1
        name = text[i:j]
        if name not in FUNCTIONS or j >= self.n or text[j] != "[":
            if j < self.n and text[j] == "[":
                raise self.error(i, f"unknown function '{name}': expected one of "
                                 f"{', '.join(sorted(FUNCTIONS))}")
            raise self._missing(i, what, need_col)
        col = self.col(i)
        if name == "exists":
            k = j + 1
            if not (text.startswith("#<", k)):
                raise self.error(k, "exists needs a named parameter: expected "
                                 "exists[#<name>]")
            target, k = self.target(k)
            if k >= self.n or text[k] != "]":
                raise self.error(k, "exists needs a named parameter: expected "
                                 "exists[#<name>]")
            pname = target.name
            return self._expr(lambda p: p.exists(pname), i, k + 1), k + 1
        arg, k = self.bracket(j)
        if name == "atan":
            if k >= self.n or text[k] != "/":
                raise self.error(k, "slash missing after first atan argument: expected "
                                 "atan[y]/[x]")
            if k + 1 >= self.n or text[k + 1] != "[":
                raise self.error(k + 1, "left bracket missing after slash with atan: "
                                 "expected atan[y]/[x]")
            arg2, k = self.bracket(k + 1)
            if arg.__class__ is float and arg2.__class__ is float:
                return math.degrees(math.atan2(arg, arg2)), k
            return self._expr(lambda p: math.degrees(math.atan2(_ev(arg, p), _ev(arg2, p))),
                              i, k, arg, arg2), k
        fn = _UNARY[name]
        if arg.__class__ is float:
            try:
                return _finite(fn(arg, col), col), k
            except EvalError:
                pass
        return self._expr(lambda p: _finite(fn(_ev(arg, p), col), col), i, k, arg), k


def _binary_node(fn, left: Value, right: Value, col: int) -> Callable:
    if left.__class__ is float and right.__class__ is float:
        return lambda p: _finite(fn(left, right, col), col)
    if left.__class__ is float:
        lf = left
        rf = right.fn
        return lambda p: _finite(fn(lf, rf(p), col), col)
    if right.__class__ is float:
        lf = left.fn
        rv = right
        return lambda p: _finite(fn(lf(p), rv, col), col)
    lf, rf = left.fn, right.fn
    return lambda p: _finite(fn(lf(p), rf(p), col), col)


def evaluate(value: Value, params) -> float:
    """The number ``value`` stands for (raises ``EvalError``)."""
    return value if value.__class__ is float else value.fn(params)
