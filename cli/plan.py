"""``jounce plan``: a G-code program in, sampled setpoints (CSV, and a rerun recording) out."""

from __future__ import annotations

import contextlib
import math
import sys
from pathlib import Path

import click

import gcode
from planner.samples import Samples
from planner.limits import DEFAULT_LIMITS, DEFAULT_PERIOD, FAMILIES, Limits
from planner.trajectory import plan, sample

from .main import EXIT_IO, EXIT_PROGRAM, Failure
from .output import atomic_output, write_csv
from .render import render_diagnostic


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


class PositiveNumber(click.ParamType):
    """A finite number > 0, written any way Python reads a float (``1e5``, ``0.5``)."""

    name = "number"

    def convert(self, value, param, ctx):
        if isinstance(value, float):
            number = value
        else:
            try:
                number = float(value)
            except (TypeError, ValueError):
                self.fail(f"'{value}' is not a number", param, ctx)
        if not (math.isfinite(number) and number > 0.0):
            self.fail(f"'{value}' must be a finite number greater than 0", param, ctx)
        return number


POSITIVE = PositiveNumber()

_D = DEFAULT_LIMITS


def limit_options(function):
    """The machine-limit options shared by commands that plan."""
    options = [
        click.option("--profile", "family", type=click.Choice(FAMILIES), default="smooth",
                     show_default=True, help="Profile family: smooth (15 phases, snap-limited), "
                     "scurve (7 phases, jerk-limited) or trapezoid (acceleration-limited)."),
        click.option("--max-feed", type=POSITIVE, metavar="MM_PER_MIN",
                     help=f"Highest path feed in mm/min [default: {_D.feed * 60:g}]."),
        click.option("--max-accel", type=POSITIVE, metavar="MM_S2",
                     help=f"Highest path acceleration in mm/s^2 [default: {_D.accel:g}]."),
        click.option("--max-jerk", type=POSITIVE, metavar="MM_S3",
                     help=f"Highest path jerk in mm/s^3 [default: {_D.jerk:g}]."),
        click.option("--max-snap", type=POSITIVE, metavar="MM_S4",
                     help=f"Highest path snap in mm/s^4 [default: {_D.snap:g}]."),
        click.option("--rapid", type=POSITIVE, metavar="MM_PER_MIN",
                     help=f"Feed of G0 moves in mm/min [default: {_D.rapid * 60:g}]."),
    ]
    for option in reversed(options):
        function = option(function)
    return function


def limits_from_options(max_feed, max_accel, max_jerk, max_snap, rapid) -> Limits:
    return DEFAULT_LIMITS.with_overrides(
        feed=max_feed / 60.0 if max_feed else None,
        accel=max_accel,
        jerk=max_jerk,
        snap=max_snap,
        rapid=rapid / 60.0 if rapid else None,
    )


def load_program(path: Path):
    """Parse ``path``, turning failures into ``Failure`` and printing warnings."""
    try:
        program = gcode.parse_file(path)
    except gcode.GCodeError as error:
        raise Failure("", EXIT_PROGRAM, error.diagnostics) from error
    except UnicodeDecodeError as error:
        raise Failure(f"{path}: not a text file ({error.reason})", EXIT_IO) from error
    except OSError as error:
        raise Failure(f"cannot read {path}: {error.strerror or error}", EXIT_IO) from error
    for warning in program.warnings:
        click.echo(render_diagnostic(warning, sys.stderr), err=True, nl=False)
    return program


@click.command("plan")
@click.argument("program", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("-o", "--output", "output", metavar="OUT.csv",
              help="Setpoint CSV to write ('-' for stdout) [default: PROGRAM with suffix .csv].")
@click.option("--rrd", type=click.Path(dir_okay=False, path_type=Path), metavar="OUT.rrd",
              help="Also write a rerun recording of the toolpath and of feed, "
              "acceleration, jerk and snap over time.")
@click.option("--period", type=POSITIVE, default=DEFAULT_PERIOD, show_default=True,
              metavar="SECONDS", help="Sampling period of the setpoints.")
@limit_options
def plan_command(program, output, rrd, period, family, max_feed, max_accel, max_jerk,
                 max_snap, rapid):
    """Plan PROGRAM and write its setpoints on a uniform time grid.

    The CSV has the columns t,x,y,z,feed,accel,jerk,snap,line (s, mm, mm/s, mm/s^2,
    mm/s^3, mm/s^4, source line). A one-line summary goes to stderr.
    """
    limits = limits_from_options(max_feed, max_accel, max_jerk, max_snap, rapid)
    parsed = load_program(program)
    planned = plan(parsed.segments, limits, family)

    keep = [] if rrd else None

    def chunks():
        for chunk in sample(planned, period):
            if keep is not None:
                keep.append(chunk)
            yield chunk

    target = Path(program).with_suffix(".csv") if output is None else output
    try:
        with contextlib.ExitStack() as stack:
            if target == "-":
                rows = write_csv(sys.stdout.buffer, chunks())
                sys.stdout.buffer.flush()
            else:
                tmp = stack.enter_context(atomic_output(Path(target)))
                with open(tmp, "wb") as stream:
                    rows = write_csv(stream, chunks())
            if rrd is not None:
                from .rerun_log import write_recording

                tmp_rrd = stack.enter_context(atomic_output(rrd))
                write_recording(tmp_rrd, Samples.concat(keep), name=Path(program).name,
                                limits={"feed": limits.feed, "accel": limits.accel,
                                        "jerk": limits.jerk, "snap": limits.snap})
    except OSError as error:
        raise Failure(f"cannot write output: {error.strerror or error}", EXIT_IO) from error

    moving = sum(1 for b in planned.blocks if b.profile is not None)
    click.echo(
        f"jounce: {Path(program).name}: {_count(len(planned.blocks), 'block')} "
        f"({_count(moving, 'move')}), "
        f"cycle time {planned.duration:.3f} s, highest feed {planned.peak_feed:.3f} mm/s "
        f"({planned.peak_feed * 60:.1f} mm/min), {rows} rows at {period:g} s",
        err=True,
    )
