"""``jounce plan``: G-code programs in, sampled setpoints (CSV or Parquet, and rerun
recordings) out; one program or a batch.

What lives here: the command, finding programs in the arguments (files, directories,
globs), naming the outputs, and the summary (one line for one program, a table for a
batch). What does not: planning and writing one program (``batch.run_job``), worker
processes and the progress bar (``batch``), the option types (``options``).
"""

from __future__ import annotations

import glob
import sys
from pathlib import Path

import click

from .batch import Job, Outcome, Progress, run_jobs
from .errors import EXIT_OK, EXIT_USAGE, Failure
from .options import count, machine_options, pop_machine_options, path_options
from .output import FORMATS, format_of
from .render import render_diagnostic, render_error

#: File name suffixes taken as part programs when a directory is given (case-insensitive).
PROGRAM_SUFFIXES = (".ngc", ".nc", ".gcode", ".gc", ".g", ".tap", ".cnc", ".eia")
_GLOB_CHARS = set("*?[")


def find_programs(arguments: list[str]) -> list[tuple[Path, Path | None]]:
    """The programs named by ``arguments``, in order, without repeats.

    Each comes with the directory it was found under (None for a file named directly),
    so that batch outputs can mirror the layout below that directory. A directory is
    searched recursively for ``PROGRAM_SUFFIXES``; an argument with ``* ? [`` that is not
    an existing file is a glob (``**`` recurses), found under its leading directories
    without wildcards. Raises ``Failure`` (usage) for an
    argument that names nothing.
    """
    found: list[tuple[Path, Path | None]] = []
    seen: set[Path] = set()

    def add(path: Path, root: Path | None) -> None:
        key = path.resolve()
        if key not in seen:
            seen.add(key)
            found.append((path, root))

    for argument in arguments:
        path = Path(argument)
        if path.is_file():
            add(path, None)
        elif path.is_dir():
            hits = sorted(p for p in path.rglob("*")
                          if p.is_file() and p.suffix.lower() in PROGRAM_SUFFIXES)
            if not hits:
                raise Failure(f"no part programs ({', '.join(PROGRAM_SUFFIXES)}) in directory "
                              f"{argument}", EXIT_USAGE)
            for hit in hits:
                add(hit, path)
        elif _GLOB_CHARS & set(argument):
            hits = sorted(Path(p) for p in glob.glob(argument, recursive=True))
            hits = [p for p in hits if p.is_file()]
            if not hits:
                raise Failure(f"no files match {argument!r}", EXIT_USAGE)
            # outputs mirror the layout below the pattern's fixed leading directories
            fixed = []
            for part in Path(argument).parts[:-1]:
                if _GLOB_CHARS & set(part):
                    break
                fixed.append(part)
            root = Path(*fixed) if fixed else Path(".")
            for hit in hits:
                add(hit, root)
        else:
            raise Failure(f"program {argument!r} does not exist", EXIT_USAGE)
    return found


def _batch_target(program: Path, root: Path | None, out_dir: Path, suffix: str) -> Path:
    relative = program.relative_to(root) if root is not None else Path(program.name)
    return out_dir / relative.with_suffix(suffix)


def _summary_line(outcome: Outcome, period: float) -> str:
    return (f"jounce: {Path(outcome.program).name}: {count(outcome.blocks, 'block')} "
            f"({count(outcome.moves, 'move')}), cycle time {outcome.duration:.3f} s, "
            f"highest feed {outcome.peak_feed:.3f} mm/s ({outcome.peak_feed * 60:.1f} mm/min), "
            f"{outcome.rows} rows at {period:g} s")


def summary_table(outcomes: list[Outcome]) -> str:
    """The batch summary: one row per program, then a totals line."""
    header = ("program", "blocks", "cycle time (s)", "highest feed (mm/s)", "warnings", "status")
    rows = []
    for o in outcomes:
        status = "ok" if o.ok else ("failed: " + _first_error(o))
        rows.append((o.program, str(o.blocks) if o.ok else "-",
                     f"{o.duration:.3f}" if o.ok else "-",
                     f"{o.peak_feed:.3f}" if o.ok else "-", str(len(o.warnings)), status))
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
    right = {1, 2, 3, 4}

    def fmt(row):
        cells = [c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(row, widths))]
        return "  ".join(cells).rstrip()

    failed = sum(1 for o in outcomes if not o.ok)
    total_time = sum(o.duration for o in outcomes if o.ok)
    lines = [fmt(header), fmt(tuple("-" * w for w in widths))] + [fmt(r) for r in rows]
    lines.append(f"{count(len(outcomes), 'program')}, {failed} failed, "
                 f"total cycle time {total_time:.3f} s")
    return "\n".join(lines) + "\n"


def _first_error(outcome: Outcome, width: int = 72) -> str:
    """The first error of a failed program, on one line of at most ``width`` characters."""
    if outcome.diagnostics:
        d = outcome.diagnostics[0]
        text = f"line {d.line}: error[{d.code}]: {d.message}" if d.line else d.message
    else:
        text = outcome.error.splitlines()[0] if outcome.error else "error"
    return text if len(text) <= width else text[: width - 1] + "…"


@click.command("plan")
@click.argument("programs", nargs=-1, required=True, metavar="PROGRAM...")
@click.option("-o", "--output", "output", metavar="OUT",
              help="Setpoint file for a single PROGRAM: .csv, or .parquet for Parquet; '-' "
              "writes CSV to stdout [default: PROGRAM with suffix .csv].")
@click.option("--out-dir", type=click.Path(file_okay=False, path_type=Path), metavar="DIR",
              help="Write one setpoint file per program into DIR (created if missing), "
              "named after the program; programs found in a directory argument keep their "
              "sub-directories.")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default=None,
              help="Setpoint file format [default: from the -o suffix, else csv].")
@click.option("--rrd", type=click.Path(dir_okay=False, path_type=Path), metavar="OUT.rrd",
              help="Also write a rerun recording to OUT.rrd (a single PROGRAM only; for "
              "several use -r).")
@click.option("-r", "--recordings", is_flag=True,
              help="Also write a rerun recording next to every setpoint file, with the "
              "suffix .rrd.")
@click.option("-j", "--jobs", "workers", type=click.IntRange(min=1), default=1, show_default=True,
              metavar="N", help="Plan N programs at a time in worker processes.")
@click.option("-q", "--quiet", is_flag=True,
              help="No warnings, no progress bar and no summary (errors are still shown).")
@machine_options
@path_options
@click.pass_context
def plan_command(ctx, programs, output, out_dir, fmt, rrd, recordings, workers, quiet, **limits):
    """Plan each PROGRAM and write its setpoints on a uniform time grid.

    PROGRAM may be a file, a directory (searched recursively for .ngc, .nc, .gcode, .gc,
    .g, .tap, .cnc and .eia files) or a quoted glob such as 'parts/**/*.ngc'.

    The setpoints have the columns t,x,y,z,feed,accel,jerk,snap,line (s, mm, mm/s,
    mm/s^2, mm/s^3, mm/s^4, source line). For one program a one-line summary goes to
    stderr; for a batch (several programs, or --out-dir) a table goes to stdout at the
    end. A program that fails is reported and the others go on; the exit code is then
    that of the worst failure (1 program errors, 3 unreadable input or unwritable output).
    """
    machine = pop_machine_options(limits)
    debug = bool(ctx.obj and ctx.obj.get("debug"))
    found = find_programs(list(programs))
    batch = len(found) > 1 or out_dir is not None
    if output is not None and len(found) > 1:
        raise Failure(f"-o names one output, but {len(found)} programs were given; use --out-dir",
                      EXIT_USAGE)
    if output is not None and out_dir is not None:
        raise Failure("give -o or --out-dir, not both", EXIT_USAGE)
    if rrd is not None and len(found) > 1:
        raise Failure("--rrd names one recording, but several programs were given; use -r "
                      "to write one recording per program", EXIT_USAGE)
    fmt = fmt or (format_of(output) if output not in (None, "-") else "csv")
    if output == "-" and fmt != "csv":
        raise Failure("only CSV can be written to stdout", EXIT_USAGE)
    if output == "-" and recordings:
        raise Failure("-r needs a file output to put the recording beside; use --rrd", EXIT_USAGE)
    suffix = "." + fmt
    if out_dir is not None:
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise Failure(f"cannot create {out_dir}: {error.strerror or error}", 3) from error

    jobs: list[Job] = []
    owners: dict[Path, Path] = {}
    for program, root in found:
        if out_dir is not None:
            target = _batch_target(program, root, out_dir, suffix)
        elif output is not None:
            target = None if output == "-" else Path(output)
        else:
            target = program.with_suffix(suffix)
        recording = rrd if rrd is not None else (
            target.with_suffix(".rrd") if recordings and target is not None else None)
        for t in (target, recording):
            if t is None:
                continue
            key = t.resolve()
            if key in owners:
                raise Failure(f"{owners[key]} and {program} would both write {t}", EXIT_USAGE)
            if key == program.resolve():
                raise Failure(f"output {t} would overwrite the program", EXIT_USAGE)
            owners[key] = program
        jobs.append(Job(program, target, fmt, recording, machine, debug,
                        make_parents=out_dir is not None))

    progress = Progress(len(jobs), sys.stderr, enabled=None if (batch and not quiet) else False)

    def report(index: int, outcome: Outcome) -> None:
        text = ""
        if not quiet:
            text += "".join(render_diagnostic(w, sys.stderr) for w in outcome.warnings)
        text += "".join(render_diagnostic(d, sys.stderr) for d in outcome.diagnostics)
        if outcome.error:
            text += render_error(outcome.error, sys.stderr)
        if outcome.ok and not batch and not quiet:
            text += _summary_line(outcome, machine.period) + "\n"
        if text:
            progress.message(text)

    try:
        outcomes = run_jobs(jobs, workers, progress, report)
    finally:
        progress.clear()
    if batch and not quiet:
        click.echo(summary_table(outcomes), nl=False)
    worst = max((o.code for o in outcomes if not o.ok), default=EXIT_OK)
    if worst:
        ctx.exit(worst)
