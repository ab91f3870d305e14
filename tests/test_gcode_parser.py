"""Lexer and parser: words, spans, comments, line structure and syntax errors."""

from __future__ import annotations

import pytest

import gcode
from gcode.codes import code_number, code_text
from gcode.lexer import LexError, lex_line
from gcode.parser import MAX_ERRORS, Parser, split_lines


def words(text: str) -> list[tuple[str, str, float, int]]:
    found, _ = lex_line(text, 1)
    return [(w.letter, w.text, w.value, w.col) for w in found]


def blocks(text: str):
    parser = Parser(split_lines(text), "t.ngc")
    return [b for b in parser if b is not None], parser


def first_error(text: str) -> gcode.Diagnostic:
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text(text, "t.ngc")
    return caught.value.diagnostics[0]


# -- words and numbers ---------------------------------------------------------------------
def test_spaces_inside_words_and_numbers_are_ignored_as_in_rs274():
    # G 1 X 1 0.5 is G1 X10.5; the column is that of the letter.
    assert words("G 1 X 1 0.5") == [("G", "1", 1.0, 1), ("X", "10.5", 10.5, 5)]
    assert words("G0  X  16.339  Y -25.409") == [
        ("G", "0", 0.0, 1), ("X", "16.339", 16.339, 5), ("Y", "-25.409", -25.409, 16)]
    assert words("X - 1 . 5") == [("X", "-1.5", -1.5, 1)]


def test_number_forms_with_and_without_digits_around_the_point_and_signs():
    assert [w[2] for w in words("X1. Y.5 Z-0.25 I+3 J-.5 K007")] == [1.0, 0.5, -0.25, 3.0,
                                                                   -0.5, 7.0]


def test_letters_are_case_insensitive_and_words_come_out_upper_case():
    assert [w[0] for w in words("g1 x1 Y2 z3 f100")] == ["G", "X", "Y", "Z", "F"]


def test_tabs_and_carriage_returns_are_blanks():
    assert words("G1\tX1\r") == [("G", "1", 1.0, 1), ("X", "1", 1.0, 4)]


def test_words_run_together_without_spaces():
    assert words("G1X10Y-2.5F300") == [("G", "1", 1.0, 1), ("X", "10", 10.0, 3),
                                       ("Y", "-2.5", -2.5, 6), ("F", "300", 300.0, 11)]


def test_code_numbers_are_integer_tuples_not_floats():
    assert code_number("1") == code_number("01") == code_number("1.0") == (1,)
    assert code_number("61.1") == (61, 1) and code_number("6.2") == (6, 2)
    assert code_number("64.10") == (64, 1)
    assert code_number("1.25") is None and code_number("-1") is None
    assert code_number(".5") is None
    assert code_text("G", (90, 1)) == "G90.1"


# -- comments ------------------------------------------------------------------------------
def test_parenthesis_comments_anywhere_and_semicolon_comments_to_end_of_line():
    assert words("G1 (move) X1 (to the side) Y2") == [
        ("G", "1", 1.0, 1), ("X", "1", 1.0, 11), ("Y", "2", 2.0, 28)]
    assert words("G1 X1 ; Y2 (not a comment opener") == [("G", "1", 1.0, 1),
                                                          ("X", "1", 1.0, 4)]
    assert words("G1 X1 (a ; b) Y2")[-1] == ("Y", "2", 2.0, 15)
    assert words("(only a comment)") == []


def test_unclosed_comment_is_an_error_at_its_parenthesis():
    d = first_error("G0 X1\nG1 X2 (open\nM2\n")
    assert (d.line, d.col, d.code) == (2, 7, "E103")
    assert d.message == "unclosed comment: '(' has no matching ')' on this line"


def test_nested_comment_is_an_error_at_the_inner_parenthesis():
    d = first_error("(a (b) c)\n")
    assert (d.line, d.col, d.code) == (1, 4, "E104")


# -- line structure ------------------------------------------------------------------------
def test_line_numbers_are_accepted_first_on_the_line_even_fractional():
    [b1, b2], _ = blocks("N10 G0 X1\nN4567.789 S1200\n")
    assert b1.number == 10 and [c.text for c in b1.codes] == ["G0"]
    assert b2.number == 4567.789 and "S" in b2.words and "N" not in b2.words


def test_line_number_after_another_word_is_an_error():
    d = first_error("G0 N10 X1\n")
    assert (d.line, d.col, d.code) == (1, 4, "E108")
    assert d.message == "line number 'N10' must be the first word on the line"


def test_block_delete_slash_at_line_start_is_executed_as_with_the_switch_off():
    program = gcode.parse_text("/G0 X1\n  / N5 G0 X2\nM2\n")
    assert [s.end[0] for s in program.segments] == [1.0, 2.0]
    [b1, b2, _], _ = blocks("/G0 X1\n  / N5 G0 X2\nM2\n")
    assert b1.block_delete and b2.block_delete


def test_block_delete_slash_elsewhere_is_a_stray_character():
    d = first_error("N5 /G0 X1\n")
    assert (d.line, d.col, d.code) == (1, 4, "E101")
    assert "block delete '/' must be the first character" in d.message


def test_percent_lines_wrap_the_program_and_the_closing_one_ends_it():
    program = gcode.parse_text("\n  %  \nG0 X1\n%\nG0 X2 this is never read &\n")
    assert [s.end[0] for s in program.segments] == [1.0]
    assert program.warnings == [] and program.end_line is None and program.lines == 5


def test_closing_percent_without_an_opening_one_ends_the_program_with_a_warning():
    program = gcode.parse_text("G0 X1\n%\nG0 X2\n")
    assert len(program.segments) == 1
    [w] = program.warnings
    assert (w.code, w.line, w.col) == ("W102", 2, 1)


def test_percent_inside_a_line_is_a_stray_character():
    d = first_error("G0 X1 %\n")
    assert (d.code, d.col) == ("E101", 7)


def test_crlf_and_lone_cr_line_ends_both_end_lines():
    assert split_lines("a\r\nb\rc\n") == ["a", "b", "c"]
    assert split_lines("\ufeffG0\n\n") == ["G0", ""]
    program = gcode.parse_text("G0 X1\r\nG0 Y2\rM2\r\n")
    assert [s.line for s in program.segments] == [1, 2] and program.end_line == 3


def test_lines_counts_source_lines():
    assert gcode.parse_text("G0 X1\n\n(c)\nM2\n").lines == 4
    assert gcode.parse_text("G0 X1\nM2").lines == 2
    assert gcode.parse_text("").lines == 0


# -- syntax errors: exact spans, messages, recovery ----------------------------------------
@pytest.mark.parametrize("text,col,code,message", [
    ("G1 X Y10 F600", 4, "E102", "word 'X' needs a number"),
    ("G1 X- Y10", 4, "E102", "word 'X' needs a number"),
    ("G1 X. Y10", 4, "E102", "word 'X' needs a number"),
    ("G", 1, "E102", "word 'G' needs a number"),
    ("G1 X1 & Y2", 7, "E101", "stray character '&': expected a word letter, a comment or "
                              "the end of the line"),
    ("X1 )", 4, "E101", "stray character ')': no comment is open"),
    ("G0 X1 +2", 7, "E101", "stray character '+' after word 'X1': a number must follow a "
                            "word letter"),
    ("G0 \u00e9", 4, "E101", "stray character '\u00e9'"),
    ("G0 \x01", 4, "E101", "stray character 'U+0001'"),
    ("G0 X1.2.3", 4, "E105", "malformed number '1.2.3' in word 'X': expected at most one "
                             "decimal point"),
    ("G0 X1 Y2 X3", 10, "E106", "multiple 'X' words on one line: 'X1' and 'X3'"),
    ("G0.55 X1", 1, "E107", "bad code number in 'G0.55'"),
    ("M-3", 1, "E107", "bad code number in 'M-3'"),
    ("O100 foo", 6, "E111", "unknown control command 'foo' in o-word 'O100'"),
    ("G0 X1 o100 call", 7, "E111", "o-word 'o100' must be the first word on its line"),
    ("o100 if [1] G0 X1", 13, "E111", "unexpected character after o-word 'o100 if'"),
    ("o100 if", 6, "E111", "'o100 if' takes one [condition], found 0"),
    ("#1 2", 1, "E110", "equal sign missing in parameter setting"),
    ("G0 X[1 + 2", 5, "E110", "unclosed expression: '[' has no matching ']'"),
    ("G0 X[1 foo 2]", 8, "E110", "unknown operation 'foo' in expression"),
    ("G0 X[foo[2]]", 6, "E110", "unknown function 'foo'"),
    ("G0 X[ATAN[1]]", 13, "E110", "slash missing after first atan argument"),
    ("G0 X#<a", 5, "E110", "named parameter not terminated"),
    ("G0 X[1 +]", 9, "E110", "expression needs a value: found ']'"),
    ("G0 [1]", 4, "E101", "stray character '['"),
    ("G0 X" + "9" * 400, 4, "E105", "number in word 'X' is too large"),
])
def test_malformed_line_reports_exact_column_code_and_message(text, col, code, message):
    d = first_error(text + "\n")
    assert (d.line, d.col, d.code) == (1, col, code), d
    assert message in d.message
    assert d.source == text and d.severity == "error"


def test_parser_recovers_at_the_newline_and_reports_one_error_per_bad_line():
    text = "G0 X1 &\nG0 Y\nG0 X2\nG0 X(unclosed\nM2\n"
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text(text, "t.ngc")
    got = [(d.line, d.col, d.code) for d in caught.value.diagnostics]
    assert got == [(1, 7, "E101"), (2, 4, "E102"), (4, 4, "E102")]


def test_syntax_errors_after_a_semantic_error_are_still_reported_in_source_order():
    text = "G41\nG0 X1 &\nM2\n"
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text(text)
    assert [d.code for d in caught.value.diagnostics] == ["E201", "E101"]


def test_lines_after_m2_are_not_read_even_when_the_program_is_already_broken():
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text("G0 X1 &\nM2\nG0 X1 &\n")
    assert [d.line for d in caught.value.diagnostics] == [1]


def test_after_too_many_errors_the_parser_stops_and_says_so():
    text = "".join(f"G0 X{i} &\n" for i in range(MAX_ERRORS + 5)) + "M2\n"
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text(text)
    diags = caught.value.diagnostics
    assert len(diags) == MAX_ERRORS + 1
    assert diags[-1].code == "E109" and diags[-1].line == MAX_ERRORS + 1
    assert "too many errors (20)" in diags[-1].message


def test_lex_error_carries_column_and_code():
    with pytest.raises(LexError) as caught:
        lex_line("G1 X1 $", 3)
    assert (caught.value.col, caught.value.code) == (7, "E101")


def test_every_word_carries_its_line_and_column():
    [b], _ = blocks("\n\nG1 X1 (c) Y2 F3\n")
    assert [(c.line, c.col) for c in b.codes] == [(3, 1)]
    assert {k: (w.line, w.col) for k, w in b.words.items()} == {
        "X": (3, 4), "Y": (3, 11), "F": (3, 14)}
