"""O-word control flow and parameters: semantics rs274 showed, and memory kept for them.

The geometry of these constructs is checked against LinuxCNC in
``gcode_cases/reference/params_control.ngc``; here are the rules around it: scopes, what
a line sees of its own settings, limits, and that only the lines a loop or subroutine
comes back to are kept while reading.
"""

from __future__ import annotations

import pytest

import gcode


def xs(text: str, **kwargs) -> list[float]:
    program = gcode.parse_text(text, "t.ngc", gcode.Settings(**kwargs))
    return [float(s.end[0]) for s in program.segments]


def error(text: str, **kwargs) -> gcode.Diagnostic:
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text(text, "t.ngc", gcode.Settings(**kwargs))
    return caught.value.diagnostics[0]


def test_settings_on_a_line_take_effect_after_the_line_is_read():
    # rs274: "#1=5 G0 X#1" moves to the old #1 (0); the next line sees 5.
    assert xs("#1=5 G0 X#1\nG0 X#1\nM2\n") == [0, 5]


def test_a_named_parameter_set_on_a_line_starts_at_zero_for_reads_after_it():
    # rs274: "#<w>=[#<w>+1]" with #<w> undefined is 1; reading it before any setting
    # on the line is an error.
    assert xs("#<w>=[#<w>+1]\nG0 X#<w>\nM2\n") == [1]
    assert error("G0 X#<w> #<w>=1\nM2\n").code == "E312"


def test_subroutine_arguments_and_locals_are_scoped_to_the_call():
    text = ("#1=1 #2=2 #<loc>=9\no1 sub\n#<loc>=[#1*10]\nG0 X#2\nG0 X#<loc>\n"
            "#31=[#1+100]\no1 endsub [#<loc>+1]\no1 call [3]\n"
            "G0 X#1\nG0 X#2\nG0 X#<loc>\nG0 X#31\nG0 X#<_value>\nM2\n")
    # Inside: #2 is 0 (unset argument), #<loc> 30. After: #1, #2, #<loc> restored;
    # #31 is global (103); the sub returned 31.
    assert xs(text) == [0, 30, 1, 2, 9, 103, 31]


def test_globals_start_with_an_underscore_and_predefined_ones_are_read_only():
    assert xs("o1 sub\n#<_g>=4\no1 endsub\no1 call\nG0 X#<_g>\nM2\n") == [4]
    assert error("#<_x>=1\nM2\n").message.startswith("cannot assign to read-only")


def test_a_call_to_a_subroutine_defined_later_searches_forward_even_past_m2():
    assert xs("o9 call [4]\nG0 X1\nM2\no9 sub\nG0 X#1\no9 endsub\n") == [4, 1]


def test_nine_calls_may_be_active_and_a_tenth_is_an_error():
    text = ("#<_n>=0\no1 sub\n#<_n>=[#<_n>+1]\nG0 X#<_n>\no2 if [#<_n> LT #<_max>]\n"
            "o1 call\no2 endif\no1 endsub\n#<_max>={}\no1 call\nM2\n")
    assert xs(text.format(9)) == [1, 2, 3, 4, 5, 6, 7, 8, 9]
    assert error(text.format(10)).code == "E504"


def test_repeat_counts_truncate_and_none_or_negative_skip_the_body():
    # rs274: repeat [2.7] runs twice, repeat [-1] not at all.
    assert xs("o1 repeat [2.7]\nG91 G0 X1\no1 endrepeat\nM2\n") == [1, 2]
    assert xs("o1 repeat [-1]\nG0 X1\no1 endrepeat\nM2\n") == []


def test_the_loop_limit_is_a_setting():
    text = "#1=0\no1 while [#1 LT 50]\n#1=[#1+1]\no1 endwhile\nG0 X#1\nM2\n"
    assert xs(text, max_loop_iterations=50) == [50]
    d = error(text, max_loop_iterations=49)
    assert (d.code, d.line) == ("E505", 4) and "49 loop iterations" in d.message


def test_m98_runs_a_fanuc_subprogram_l_times_sharing_parameters():
    text = "#1=0\nM98 P12 L3\nG0 X[#1 * 10]\nM30\nO12\n#1=[#1+1]\nG0 X#1\nM99\n"
    assert xs(text) == [1, 2, 3, 30]


def test_lines_are_kept_only_while_a_loop_or_subroutine_needs_them():
    text = ("G21 F100\n#1=0\no1 while [#1 LT 3]\n#1=[#1+1]\nG1 X#1\no1 endwhile\n"
            + "".join(f"G1 X{i} Y1\n" for i in range(2000)) + "M2\n")
    reader = gcode.read_text(text)
    source = reader._run.source
    count = 0
    for segment in reader.segments():
        count += 1
        if count == 1500:  # well past the loop: nothing is held for it
            assert source.keeping == 0 and len(source.kept) == 0
    assert count == 3 + 2000 and source.perm == {}


def test_subroutine_bodies_are_kept_for_the_run_and_nothing_else():
    text = ("o1 sub\nG91 G0 X1\no1 endsub\n" + "G90 G0 X0\n" * 500 + "o1 call\no1 call\nM2\n")
    reader = gcode.read_text(text)
    assert len(list(reader.segments())) == 502
    source = reader._run.source
    assert sorted(source.perm) == [1, 2, 3] and len(source.kept) == 0


def test_a_forward_search_keeps_the_lines_it_passes_until_they_run(monkeypatch):
    monkeypatch.setattr(gcode.runner, "BATCH", 1)  # hand each segment out as it is made
    text = ("o5 call\n" + "G0 X1\n" * 300 + "M2\no5 sub\nG0 X9\no5 endsub\n")
    reader = gcode.read_text(text)
    source = reader._run.source
    segments = iter(reader.segments())
    assert float(next(segments).end[0]) == 9
    assert len(source.kept) == 300 + 1  # the lines between, and M2
    assert len(list(segments)) == 300 and len(source.kept) == 0


def test_an_unclosed_if_or_loop_at_the_end_of_the_program_is_accepted_as_rs274_does():
    assert xs("o1 if [1]\nG0 X1\nM2\n") == [1]
    assert xs("o1 while [0]\nG0 X1\no1 endwhile\nG0 X2\nM2\n") == [2]


def test_control_errors_name_the_statement():
    assert error("o1 if [1]\no2 endif\nM2\n").message.startswith("'o2 endif' with no open")
    assert error("o1 while [1]\no1 break\nM2\n").code == "E502"  # no endwhile to break to
    assert error("o1 break\nM2\n").code == "E502"
    assert error("M99\nM2\n").message == "M99 outside a subprogram called by M98"
