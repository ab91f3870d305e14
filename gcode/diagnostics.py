"""Diagnostics: errors and warnings about a part program, as data.

What lives here: the ``Diagnostic`` record (file, 1-based line and column, stable code,
message, the source line), ``GCodeError`` (raised with one or more error diagnostics)
and ``CODES``, the table of every code with its one-line meaning.
What does not: turning diagnostics into text for people (that is ``cli.render``), and
deciding what is an error (the lexer, parser and interpreter do that).

Codes are stable: tests and users may match on them. Messages are lower case, name the
offending word and say what was expected. ``E1xx`` are malformed text (lexer, parser),
``E2xx`` are constructs this front end deliberately does not support, ``E3xx`` are
semantic errors in a block, ``E4xx`` are arc geometry errors, ``E5xx`` are control flow
(o-word) errors, ``E7xx`` NURBS and spline blocks, ``Wxxx`` are warnings.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Every diagnostic code with its one-line meaning.
CODES: dict[str, str] = {
    # Malformed text (lexer / parser); each line reports at most one of these.
    "E101": "stray character where a word, comment or end of line was expected",
    "E102": "word letter with no number after it",
    "E103": "comment opened with '(' and not closed on the same line",
    "E104": "'(' inside a comment (RS274NGC comments do not nest)",
    "E105": "malformed number (two decimal points, or too large)",
    "E106": "the same word letter twice on one line",
    "E107": "G or M code number that is negative or has more than one decimal digit",
    "E108": "line number N word that is not the first word on the line",
    "E109": "too many errors: later lines were not checked",
    "E110": "malformed expression or parameter ('[' not closed, unknown operation or "
            "function, '=' missing in a parameter setting)",
    "E111": "malformed o-word line (no name, unknown keyword, other words on the line)",
    # Deliberately unsupported constructs.
    "E201": "unsupported G or M code",
    "E202": "unsupported word letter (rotary and UVW axes, D, E ...)",
    "E203": "unsupported form of a supported code (G10 L10, an arc outside G17 in a rotated "
            "coordinate system, ...)",
    # Semantic errors in a block.
    "E301": "two codes from the same modal group on one line",
    "E302": "axis words with no motion mode active",
    "E303": "axis words on a line with G80",
    "E304": "I, J, K, P, Q, R, L or H word with no code on the line that uses it",
    "E305": "feed move (G1, G2, G3) with no feed rate set",
    "E306": "negative feed rate",
    "E307": "G4 without a non-negative P (dwell seconds)",
    "E308": "G4 on the same line as G2 or G3 (both use P)",
    "E309": "arc turn count P that is not a whole number of at least 1",
    "E310": "G64 with a negative P tolerance",
    "E311": "arithmetic error in an expression (division by zero, a function's argument "
            "out of range, a result that is not finite)",
    "E312": "bad parameter (number out of range, named parameter not defined, read-only)",
    "E313": "a value that must be a whole number is not",
    "E314": "canned cycle problem (R or the plane's normal word missing, R below the "
            "bottom, P or Q missing, L0, Q <= 0, no feed, inverse time, spindle stopped)",
    "E315": "G93 inverse time G1, G2 or G3 without its F word",
    "E316": "G10 problem (L or P missing or out of range)",
    "E317": "G53 with a motion other than G0/G1, in G91, or with no move",
    "E318": "G92 or G52 with no axis words",
    "E319": "two codes on one line that both use the axis words (G92 and G1, ...)",
    "E321": "polar coordinates problem (outside G17, with X or Y, incremental at the "
            "origin)",
    "E322": "tool length offset problem (G43.1 with no axes, G43.2 with no H)",
    "E323": "point out of range (more than 1e9 mm from the machine origin, or not a number)",
    # Arc geometry.
    "E401": "arc with none of R, I, J, K",
    "E402": "arc with both R and I/J/K",
    "E403": "arc centre word for an axis outside the selected plane",
    "E404": "arc centre word missing in absolute arc centre mode (G90.1)",
    "E405": "R-form arc with no end point word in the plane",
    "E406": "arc of zero radius",
    "E407": "arc whose end radius differs from its start radius beyond LinuxCNC's tolerance",
    "E408": "R-form arc whose radius is too small to reach the end point",
    "E409": "R-form arc that ends where it starts (use I/J/K for a full circle)",
    # NURBS and splines (nurbs_blocks).
    "E701": "word or code inside a NURBS block sequence that does not belong there",
    "E702": "G06.2 / G6.2 sequence ended with fewer knot-only blocks than its rank (Fanuc "
            "PS1004)",
    "E703": "NURBS sequence left before it is complete (G06.2 before any knot-only block, "
            "Fanuc PS1005; G5.2 without G5.3)",
    "E704": "more knot-only blocks than the rank (knots must be control points + rank)",
    "E705": "NURBS knots that decrease",
    "E706": "NURBS knot vector not clamped (the first or last rank knots differ)",
    "E707": "NURBS knot repeated more than rank times, or a break in the curve at a knot",
    "E708": "NURBS weight (R, or P with G5.2) missing where required or not greater than 0",
    "E709": "first control point of a G06.2 / G6.2 curve is not the current position",
    "E710": "NURBS rank or order out of range, or too few control points for it",
    "E711": "NURBS or spline block without a word it needs (K, X with Y, I with J, P with Q)",
    "E712": "spline or NURBS use LinuxCNC refuses (outside G17, Z words, G5.3 without G5.2, "
            "G93)",
    # Control flow (o-words).
    "E501": "nested subroutine definition (a sub inside a sub)",
    "E502": "o-word statement with no matching one (endif without if, endsub outside a "
            "subroutine, if without endif, break outside its loop)",
    "E503": "call of a subroutine that is not defined in the file",
    "E504": "too many subroutine levels (more than 9 calls active) or parameters (30)",
    "E505": "loop iteration limit reached: a loop that never ends?",
    "E506": "subroutine label defined twice",
    "E507": "subroutine definition with no endsub (or M98 subprogram with no M99) before "
            "the end of the file",
    "E508": "M98 with no P word (the subprogram number)",
    # Warnings: the program runs, but probably not as its author meant.
    "W101": "F word on a line that also changes units: read in the previous units",
    "W102": "program ended by '%' without an opening '%' line",
    "W103": "program has no M2 or M30: it ends at the end of the file",
    "W104": "G64 Q (naive CAM tolerance) is accepted and ignored",
    "W105": "G43 with no tool table, or a tool not in it: the offset is 0",
    "W106": "O-word program number (O1000) on a line of its own: ignored, as LinuxCNC does",
    "W107": "G5.2 L below 3: the order is 3, as LinuxCNC reads it",
}


@dataclass(frozen=True)
class Diagnostic:
    """One error or warning, pointing at a character of the source.

    ``line`` and ``col`` are 1-based; ``col`` points at the offending word's letter or
    at the bad character. ``source`` is the whole source line without its newline.
    ``severity`` is ``"error"`` or ``"warning"``.
    """

    file: str
    line: int
    col: int
    code: str
    message: str
    source: str
    severity: str = "error"

    @property
    def caret_col(self) -> int:
        """1-based display column of ``col`` once the source's tabs are expanded to 8."""
        return len(self.source[: max(self.col - 1, 0)].expandtabs(8)) + 1

    @property
    def is_error(self) -> bool:
        return self.severity == "error"


class GCodeError(Exception):
    """A program could not be read; ``diagnostics`` holds at least one error."""

    def __init__(self, diagnostics: list[Diagnostic]):
        if not any(d.is_error for d in diagnostics):
            raise ValueError("GCodeError needs at least one error diagnostic")
        self.diagnostics = list(diagnostics)
        first = next(d for d in self.diagnostics if d.is_error)
        more = len(self.diagnostics) - 1
        text = f"{first.file}:{first.line}:{first.col}: {first.code}: {first.message}"
        if more:
            text += f" (and {more} more)"
        super().__init__(text)

    def __reduce__(self):
        # made again from its diagnostics (it crosses to the main process of ``jounce plan``)
        return type(self), (self.diagnostics,)


def make(file: str, line: int, col: int, code: str, message: str, source: str,
         severity: str = "error") -> Diagnostic:
    """A diagnostic whose code must be in ``CODES`` (a typo here is a bug, not data)."""
    assert code in CODES, code
    return Diagnostic(file, line, col, code, message, source.rstrip("\r\n"), severity)
