"""``jounce info`` and ``jounce segments``: what a program is made of, for people and tools.

What lives here: the two commands and their text layout. What does not: the figures
themselves (``planner.api.summary`` and ``planner.api.segment_records``, whose dicts are
also the ``--json`` output).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from planner.limits import FAMILIES

from .errors import EXIT_OK, Failure
from .options import count, load_program, machine_options, pop_machine_options, path_options
from .render import render_diagnostic, render_error


def _xyz(values) -> str:
    return " ".join(f"{v:.4f}" for v in values)


def render_summary(info: dict) -> str:
    """``planner.api.summary`` as aligned ``key: value`` lines."""
    seg = info["segments"]
    kinds = ", ".join(f"{n} {kind}" for kind, n in seg.items() if n) or "none"
    groups = ", ".join(f"{n} {name}" for name, n in info["case_groups"].items() if n) or "none"
    times = "  ".join(f"{family} {info['cycle_times'][family]:.3f} s" for family in FAMILIES)
    length = info["path_length"]
    box = info["bounding_box"]
    rows = [
        ("program", info["program"]),
        ("cycle time", f"{info['cycle_time']:.3f} s ({info['family']})"),
        ("families", times),
        ("segments", f"{sum(seg.values())}: {kinds}"),
        ("blocks", f"{info['blocks']} (profiles after lookahead)"),
        ("profile cases", groups),
        ("highest feed", f"{info['peak_feed']:.3f} mm/s ({info['peak_feed'] * 60:.1f} mm/min)"),
        ("path length", f"{length['total']:.3f} mm ({length['feed']:.3f} feed, "
                        f"{length['rapid']:.3f} rapid)"),
        ("bounding box", "empty" if box is None else f"min {_xyz(box['min'])}  max {_xyz(box['max'])} mm"),
        ("dwell", f"{info['dwell_time']:.3f} s"),
        ("lines", f"{info['lines']}, {count(info['warnings'], 'warning')}"),
    ]
    others = [f"{n} {case}" for case, n in info["cases"].items() if case not in info["case_groups"]]
    if others:  # the planner's names for the cases outside the paper's (boundary feeds)
        rows.insert(6, ("other cases", ", ".join(others)))
    width = max(len(k) for k, _ in rows)
    return "".join(f"{k.ljust(width)}  {v}\n" for k, v in rows)


@click.command("info")
@click.argument("programs", nargs=-1, required=True,
                type=click.Path(exists=True, dir_okay=False, path_type=Path), metavar="PROGRAM...")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list with one object per program.")
@machine_options
@path_options
@click.pass_context
def info_command(ctx, programs, as_json, **options):
    """Cycle time, block counts by type, profile cases, the cycle times of the three
    profile families side by side, path length and bounding box of each PROGRAM.

    A program that cannot be read or planned is reported and the others go on; the exit
    code is then that of the worst failure.
    """
    from planner import api

    machine = pop_machine_options(options)
    results, worst = [], EXIT_OK
    for program in programs:
        try:
            parsed = load_program(program, echo_warnings=not as_json, settings=machine.settings)
            info = api.summary(parsed, machine)
        except Failure as failure:
            if len(programs) == 1:
                raise
            worst = max(worst, failure.code)
            for d in failure.diagnostics:
                click.echo(render_diagnostic(d, sys.stderr), err=True, nl=False)
            if str(failure):
                click.echo(render_error(str(failure), sys.stderr), err=True, nl=False)
            continue
        results.append(info)
        if not as_json:
            if len(results) > 1:
                click.echo("")
            click.echo(render_summary(info), nl=False)
    if as_json:
        click.echo(json.dumps(results, indent=2))
    if worst:
        ctx.exit(worst)


def render_segments(records: list[dict]) -> str:
    """Segment records as a fixed-width table (mm, mm/s; with a column of where the
    rotary axes end, degrees, when a segment turns them)."""
    header = ("line", "type", "start x y z", "end x y z", "center x y z", "length", "feed")
    turning = any("rotary" in r for r in records)
    if turning:
        header += ("end a b c",)
    rows = []
    for r in records:
        center = _xyz(r["center"]) if "center" in r else ""
        if "degree" in r:  # NURBS: what the curve is made of, in the centre's column
            center = f"degree {r['degree']}, {len(r['control_points'])} points"
        feed = "" if r["feed"] is None else f"{r['feed']:.4f}"
        if r["type"] == "dwell":
            feed = f"{r['seconds']:g} s"
        row = (str(r["line"]), r["type"], _xyz(r["start"]) if r["start"] else "",
               _xyz(r["end"]) if r["end"] else "", center, f"{r['length']:.4f}", feed)
        if turning:
            row += (_xyz(r["rotary"][1]) if "rotary" in r else "",)
        rows.append(row)
    widths = [max(len(row[i]) for row in rows + [header]) for i in range(len(header))]
    right = {0, 5, 6}

    def fmt(row):
        return "  ".join(c.rjust(w) if i in right else c.ljust(w)
                         for i, (c, w) in enumerate(zip(row, widths))).rstrip()

    return "".join(fmt(row) + "\n" for row in [header] + rows)


@click.command("segments")
@click.argument("program", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True,
              help="Print a JSON list of objects: line, type, start, end, center (arcs), "
              "length (mm), feed (mm/s; null for rapids and dwells), rotary (degrees, for "
              "moves that turn A, B, C); NURBS curves add degree, control_points, weights "
              "and knots.")
@machine_options
def segments_command(program, as_json, **options):
    """The path segments the interpreter made of PROGRAM: for debugging a program and for
    comparing with other interpreters.

    Types are rapid, line, arc, dwell and nurbs; positions are in mm (x y z), feeds in
    mm/s (F words are per minute: F600 is 10 mm/s). An arc's centre has the normal
    coordinate of its start.
    """
    from planner import api

    machine = pop_machine_options(options)  # its [setup]: offsets, tool table, ...
    records = api.segment_records(load_program(program, echo_warnings=not as_json,
                                               settings=machine.settings).segments)
    if as_json:
        click.echo(json.dumps(records, indent=2))
    else:
        click.echo(render_segments(records), nl=False)
