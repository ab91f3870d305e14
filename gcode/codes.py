"""G and M code numbers as integer tuples, and how to write them back.

A code number is a tuple of integers: ``G1`` and ``G01`` and ``G1.0`` are ``(1,)``,
``G61.1`` is ``(61, 1)``, ``G6.2`` is ``(6, 2)`` -- never the float 6.2, whose binary
value is not 6.2 and which would make ``G6.2 == G6.20000001`` a question of rounding.

What lives here: converting the digits of a code word to its tuple (``code_number``)
and back to text (``code_text``). What does not: what a code means, which codes are
supported and which modal group they belong to (that is ``interpreter``).
"""

from __future__ import annotations

Code = tuple[int, ...]

_cache: dict[str, Code | None] = {}


def code_number(digits: str) -> Code | None:
    """The tuple for the number of a G or M word, or None if it is not a code number.

    ``digits`` is the word's number without spaces (``"01"``, ``"61.1"``, ``"1."``).
    A code has a non-negative integer part and at most one significant decimal digit;
    trailing zeros are insignificant (``"64.10"`` is ``(64, 1)``, ``"1.0"`` is ``(1,)``).
    """
    try:
        return _cache[digits]
    except KeyError:
        pass
    result: Code | None = None
    whole, dot, frac = digits.partition(".")
    if len(digits) <= 12 and whole.isdigit() and (not frac or frac.isdigit()):
        frac = frac.rstrip("0")
        if len(frac) == 0:
            result = (int(whole),)
        elif len(frac) == 1:
            result = (int(whole), int(frac))
    if len(_cache) < 4096:
        _cache[digits] = result
    return result


#: ``cached(digits)``: the tuple if ``code_number(digits)`` has been computed, else None.
cached = _cache.get


def code_text(letter: str, code: Code) -> str:
    """``("G", (61, 1))`` -> ``"G61.1"``."""
    return letter + ".".join(str(part) for part in code)
