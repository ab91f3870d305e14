"""Fuzzing the G-code front end: any input gives a Program or a clean GCodeError.

Property-based (hypothesis) runs over four kinds of input:

* random text in an alphabet of G-code characters (letters, digits, ``#[]<>=``, ...);
* programs built from random tokens: words with numbers, parameters and expressions,
  parameter settings, o-word statements, comments;
* mutations of real lines: lines of the corpus (``/work/shared/corpus``, when present)
  and of the case files, recombined, with characters and tokens inserted, deleted and
  replaced;
* random control flow: nested subroutines, calls, conditionals and loops around random
  bodies (including loops that never end, which must stop at the iteration limit).

The only outcomes allowed: a ``Program`` whose segments are finite and continuous, or a
``GCodeError`` whose diagnostics have known codes and point inside the text. Any other
exception fails the test, and so does a case that takes more than ``SLOW`` seconds (a
hang). Loops are bounded by ``Settings(max_loop_iterations=...)``.

A default run makes ``JOUNCE_FUZZ_CASES`` cases in all (3,000 unless set); a dedicated
run sets it, e.g. ``JOUNCE_FUZZ_CASES=100000 pytest tests/test_gcode_fuzz.py``, and is then
randomised (not derandomised) so that each run explores new inputs.
"""

from __future__ import annotations

import math
import os
import random
import time
from collections import Counter
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gcode
from gcode.segments import Arc, Dwell
from gcode.source import split_lines

CASES = int(os.environ.get("JOUNCE_FUZZ_CASES", "3000"))
DEDICATED = "JOUNCE_FUZZ_CASES" in os.environ
SLOW = 10.0  # seconds: a case slower than this is a hang
FUZZ_SETTINGS = gcode.Settings(max_loop_iterations=300)
HERE = Path(__file__).resolve().parent
CORPUS = Path(os.environ.get("JOUNCE_CORPUS", "/work/shared/corpus"))

OUTCOMES: Counter = Counter()  # (kind, outcome or diagnostic code) -> cases

# Shares of the cases per kind of input.
_SHARE = {"text": 0.2, "tokens": 0.3, "mutations": 0.3, "control": 0.2}


def _settings(kind: str):
    return settings(max_examples=max(1, int(CASES * _SHARE[kind])), deadline=None,
                    derandomize=not DEDICATED, database=None,
                    suppress_health_check=list(HealthCheck))


# -- the property ------------------------------------------------------------------------
def check(text: str, kind: str = "") -> str:
    """Read ``text``; assert that the outcome is a clean one. Returns "ok" or "error"."""
    start = time.perf_counter()
    try:
        program = gcode.parse_text(text, "fuzz.ngc", FUZZ_SETTINGS)
    except gcode.GCodeError as error:
        lines = split_lines(text)
        assert error.diagnostics and any(d.is_error for d in error.diagnostics)
        for d in error.diagnostics:
            assert d.code in gcode.CODES, d
            assert 1 <= d.line <= max(len(lines), 1) and d.col >= 1, d
            if d.line <= len(lines):
                assert d.source == lines[d.line - 1].rstrip("\r\n"), d
        outcome = "error"
        OUTCOMES[kind, error.diagnostics[0].code] += 1
    else:
        assert isinstance(program, gcode.Program)
        position = None
        for seg in program.segments:
            if isinstance(seg, Dwell):
                assert np.all(np.isfinite(seg.position)) and seg.seconds >= 0
                if position is not None:
                    assert np.array_equal(seg.position, position)
                continue
            assert np.all(np.isfinite(seg.start)) and np.all(np.isfinite(seg.end)), seg
            assert math.isfinite(seg.length), seg
            rotary = getattr(seg, "rotary", None)
            if rotary is not None:
                assert rotary.shape == (2, 3) and np.all(np.isfinite(rotary)), seg
            if position is not None:
                assert np.array_equal(seg.start, position), seg
            if isinstance(seg, Arc):
                assert math.isfinite(seg.sweep) and seg.sweep != 0.0, seg
                assert np.all(np.isfinite(seg.center)), seg
            if not getattr(seg, "rapid", False):
                assert seg.feed is not None and math.isfinite(seg.feed) and seg.feed >= 0, seg
            position = seg.end
        outcome = "ok"
        OUTCOMES[kind, "ok"] += 1
    elapsed = time.perf_counter() - start
    assert elapsed < SLOW, f"{elapsed:.1f} s for {text[:200]!r}"
    return outcome


# -- random text ---------------------------------------------------------------------------
ALPHABET = ("GMXYZIJKRFPQSTHLNOAE@^0123456789.-+ \t()%/;#[]<>=*\n\r"
            "gxyzijkrfpqo" + "\u00e9\x00")


@_settings("text")
@given(st.text(st.sampled_from(ALPHABET), max_size=400))
def test_random_text_gives_a_program_or_a_clean_error(text):
    check(text, "text")


# -- random tokens ------------------------------------------------------------------------
_NUMBER = st.one_of(
    st.integers(-1000, 1000).map(str),
    st.floats(-1e4, 1e4, allow_nan=False).map(lambda v: f"{v:.4f}"),
    st.sampled_from(["0", "1", "-1", ".5", "1.", "0.0001", "1e5", "99999999999999999999",
                     "9" * 320, "-0", "+3", "1.2.3"]))
_NAMES = st.sampled_from(["a", "b", "depth", "_g", "_x", "_value", "x y", "A", ""])
_FUNCS = ["sin", "cos", "tan", "asin", "acos", "sqrt", "abs", "exp", "ln", "round", "fix",
          "fup", "foo"]
_OPS = ["+", "-", "*", "/", "**", "mod", "eq", "ne", "gt", "ge", "lt", "le", "and", "or",
        "xor"] * 4 + ["", "??"]  # mostly well-formed, so that cases get past the lexer


def _param(inner):
    return st.one_of(
        st.integers(1, 40).map(lambda n: f"#{n}"),
        st.integers(-2, 5700).map(lambda n: f"#{n}"),
        _NAMES.map(lambda n: f"#<{n}>"),
        inner.map(lambda v: f"#[{v}]"),
        st.sampled_from(["##1", "#<", "#", "#5420", "#<_x>"]))


_VALUE = st.recursive(
    st.one_of(_NUMBER, _param(_NUMBER)),
    lambda inner: st.one_of(
        st.tuples(inner, st.sampled_from(_OPS), inner).map(lambda t: f"[{t[0]} {t[1]} {t[2]}]"),
        st.tuples(st.sampled_from(_FUNCS), inner).map(lambda t: f"{t[0]}[{t[1]}]"),
        st.tuples(inner, inner).map(lambda t: f"atan[{t[0]}]/[{t[1]}]"),
        _NAMES.map(lambda n: f"exists[#<{n}>]"),
        inner.map(lambda v: f"-{v}"),
        _param(inner),
    ),
    max_leaves=12)
_LETTERS = st.sampled_from(list("GGGMXYZXYZIJKRFPQSTHLNDABC@^"))
_CODES = st.sampled_from(["G0", "G1", "G2", "G3", "G4", "G10 L2 P1", "G10 L20 P0", "G17",
                          "G18", "G19", "G20", "G21", "G28", "G28.1", "G30", "G43", "G43.1",
                          "G49", "G52", "G53", "G54", "G59.3", "G61", "G64", "G73", "G80",
                          "G81", "G82", "G83", "G85", "G86", "G87", "G89", "G90", "G91",
                          "G90.1", "G92", "G92.1", "G92.2", "G92.3", "G93", "G94", "G98",
                          "G99", "M0", "M2", "M3", "M5", "M6", "M61", "M98", "M99", "G41",
                          "G5.1", "G[1]", "M[#1]", "G10 L2 P0 R30", "G10 L2 P2 R-45",
                          "G55"])
_WORD = st.one_of(
    st.tuples(_LETTERS, _VALUE).map(lambda t: t[0] + t[1]),
    _CODES,
    st.tuples(_param(_NUMBER), _VALUE).map(lambda t: f"{t[0]}={t[1]}"),
    st.sampled_from(["(comment)", "(msg, hi)", "(", ")", ";rest", "/", "%"]))
_KEYWORDS = {"sub": 0, "endsub": 0, "call": 2, "return": 1, "if": 1, "elseif": 1, "else": 0,
             "endif": 0, "while": 1, "endwhile": 0, "do": 0, "repeat": 1, "endrepeat": 0,
             "break": 0, "continue": 0}
_GOOD_OWORD = st.tuples(
    st.sampled_from(["o1", "o2", "o<s>", "O100", "o[1]"]), st.sampled_from(sorted(_KEYWORDS)),
    st.lists(_VALUE.map(lambda v: f"[{v}]"), min_size=1, max_size=2)).map(
    lambda t: f"{t[0]} {t[1]} {' '.join(t[2][:_KEYWORDS[t[1]]])}")
_BAD_OWORD = st.sampled_from(["o foo", "o1 foo", "o1 if", "O1000", "o<x"])
_OWORD = st.integers(0, 9).flatmap(lambda k: _BAD_OWORD if k == 0 else _GOOD_OWORD)
_WORDS = st.lists(_WORD, max_size=6).map(" ".join)
_LINE = st.one_of(_WORDS, _WORDS, _WORDS, _OWORD)


@_settings("tokens")
@given(st.lists(_LINE, max_size=25), st.booleans())
def test_programs_of_random_tokens_give_a_program_or_a_clean_error(lines, end):
    check("\n".join(lines) + ("\nM2\n" if end else "\n"), "tokens")


# -- mutations of real lines ---------------------------------------------------------------
def _seed_lines() -> list[str]:
    rng = random.Random(8)
    files = sorted((HERE / "gcode_cases").rglob("*.ngc"))
    lines: list[str] = []
    for path in files:
        lines.extend(path.read_text(errors="replace").splitlines())
    if (CORPUS / "MANIFEST.tsv").exists():
        for path in sorted(CORPUS.rglob("*")):
            if not path.is_file() or path.suffix.lower() not in (
                    ".ngc", ".nc", ".gcode", ".tap", ".eia", ".cnc"):
                continue
            text = path.read_bytes()[:400_000].decode("latin-1").splitlines()
            lines.extend(text[:60])
            lines.extend(rng.sample(text, min(len(text), 60)))
    return [line for line in lines if len(line) < 300] or ["G0 X1"]


SEED_LINES = _seed_lines()
_TOKENS = ["#", "[", "]", "<", ">", "=", "o", "O100", "G", "X", "-", ".", "*", "**", " ",
           "(", ")", ";", "%", "/", "#1", "#<a>", "[1/0]", "sub", "endsub", "while", "if",
           "M2", "M99", "\n", "G91", "G93", "L0", "Q0", "R-1", "@", "^"]


@st.composite
def _mutated(draw) -> str:
    lines = draw(st.lists(st.sampled_from(SEED_LINES), min_size=1, max_size=40))
    text = "\n".join(lines)
    for _ in range(draw(st.integers(0, 8))):
        if not text:
            text = draw(st.sampled_from(SEED_LINES))
        kind = draw(st.integers(0, 5))
        i = draw(st.integers(0, len(text)))
        if kind == 0:  # delete a character
            text = text[:i] + text[i + 1:]
        elif kind == 1:  # insert a token
            text = text[:i] + draw(st.sampled_from(_TOKENS)) + text[i:]
        elif kind == 2:  # replace a character
            text = text[:i] + draw(st.sampled_from(ALPHABET)) + text[i + 1:]
        elif kind == 3:  # duplicate a stretch (makes repeats, nested blocks)
            j = draw(st.integers(i, min(len(text), i + 200)))
            text = text[:j] + text[i:j] + text[j:]
        elif kind == 4:  # cut the text short
            text = text[:i]
        else:  # splice in a line from elsewhere
            text = text[:i] + "\n" + draw(st.sampled_from(SEED_LINES)) + "\n" + text[i:]
    if draw(st.booleans()):
        text += "\nM2\n"
    return text


@_settings("mutations")
@given(_mutated())
def test_mutations_of_corpus_and_case_lines_give_a_program_or_a_clean_error(text):
    check(text, "mutations")


# -- random control flow ----------------------------------------------------------------
_BODY = st.sampled_from(["G1 X[#1 + 1] F100", "G0 X#2 Y[#<_value> * 2]", "#1 = [#1 + 1]",
                         "#2 = [#2 - 0.5]", "G91 G0 X1", "G90", "G2 X1 Y0 I0.5 J0 F50",
                         "G81 X1 Z-1 R1 F10", "G80", "#<l> = 3", "G4 P0.1", "M98 P7",
                         "G53 G0 X0", "G92 X0", "G10 L20 P2 X1", "G55", "M2"])
_COND = st.sampled_from(["[#1 LT 5]", "[#2 GT -3]", "[1]", "[0]", "[#<l> EQ 3]",
                         "[#1 MOD 2 EQ 0]", "[#<undefined>]", "[1/0]"])


@st.composite
def _flow(draw, depth: int = 0) -> list[str]:
    out: list[str] = []
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.integers(0, 7 if depth < 3 else 0))
        label = f"o{draw(st.integers(1, 6))}"
        if kind == 0:
            out.append(draw(_BODY))
        elif kind == 1:
            out += [f"{label} if {draw(_COND)}", *draw(_flow(depth + 1))]
            if draw(st.booleans()):
                out += [f"{label} elseif {draw(_COND)}", *draw(_flow(depth + 1))]
            if draw(st.booleans()):
                out += [f"{label} else", *draw(_flow(depth + 1))]
            out.append(f"{label} endif")
        elif kind == 2:
            out += [f"{label} while {draw(_COND)}", *draw(_flow(depth + 1)),
                    draw(st.sampled_from([f"{label} break", f"{label} continue", "", ""])),
                    f"{label} endwhile"]
        elif kind == 3:
            out += [f"{label} do", *draw(_flow(depth + 1)), f"{label} while {draw(_COND)}"]
        elif kind == 4:
            out += [f"{label} repeat [{draw(st.integers(-1, 20))}]", *draw(_flow(depth + 1)),
                    f"{label} endrepeat"]
        elif kind == 5:
            out += [f"o<s{label}> sub", *draw(_flow(depth + 1)),
                    draw(st.sampled_from([f"o<s{label}> return [#1]", ""])),
                    f"o<s{label}> endsub"]
        elif kind == 6:
            args = " ".join(f"[{draw(st.integers(-3, 9))}]" for _ in range(draw(
                st.integers(0, 3))))
            out.append(f"o<s{label}> call {args}")
        else:
            out += ["O7", "G91 G0 X0.5", "M99"]
    return out


@_settings("control")
@given(_flow(), st.booleans())
def test_random_control_flow_gives_a_program_or_a_clean_error(lines, end):
    check("G21 G90 F100\n" + "\n".join(lines) + ("\nM2\n" if end else "\n"), "control")


def test_a_loop_that_never_ends_stops_at_the_iteration_limit_quickly():
    start = time.perf_counter()
    assert check("o1 while [1]\n  G91 G0 X1\no1 endwhile\nM2\n") == "error"
    assert check("o1 do\no1 while [1]\nM2\n") == "error"
    assert check("o<f> sub\no<f> call\no<f> endsub\no<f> call\nM2\n") == "error"
    assert time.perf_counter() - start < 5


def test_zz_report_what_the_fuzzing_reached(capsys):
    """Not a check: prints how the cases ended (run with -s to see it)."""
    with capsys.disabled():
        kinds = sorted({k for k, _ in OUTCOMES})
        for kind in kinds:
            counts = {c: n for (k, c), n in OUTCOMES.items() if k == kind}
            total = sum(counts.values())
            top = ", ".join(f"{c} {n}" for c, n in sorted(counts.items(), key=lambda x: -x[1])[:8])
            print(f"\nfuzz {kind}: {total} cases, {counts.get('ok', 0)} programs; {top}")
