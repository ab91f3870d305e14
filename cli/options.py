"""Options shared by the commands that plan or check: machine file, limits, profile, period.

What lives here: the ``PositiveNumber`` parameter type, the ``machine_options`` decorator
(``--machine`` and the limit options of ``jounce plan``), ``machine_from_options``, which
applies the precedence *command line over machine file over embedded defaults*, and
``load_program``, which reads a part program and turns its failures into ``Failure``.
What does not: what each command does with them.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import click

from planner.limits import (DEFAULT_LIMITS, DEFAULT_MACHINE, DEFAULT_PERIOD, FAMILIES, Machine,
                            MachineFileError, load_machine)

from .errors import EXIT_IO, EXIT_PROGRAM, EXIT_USAGE, Failure
from .render import render_diagnostic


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

MACHINE_OPTION_NAMES = ("machine_file", "family", "period", "max_feed", "max_accel", "max_jerk",
                        "max_snap", "rapid", "extruder")


def machine_options(function):
    """``--machine``, ``--profile``, ``--period`` and the path-limit options.

    None of them has a click default: a value not given on the command line comes from
    the machine file, and failing that from the embedded defaults (``jounce machine``
    prints the result).
    """
    options = [
        click.option("--machine", "machine_file", metavar="FILE.toml",
                     type=click.Path(dir_okay=False, path_type=Path),
                     help="Machine file (TOML): per-axis and path limits, profile, period, "
                     "tolerances. Options given here override it."),
        click.option("--profile", "family", type=click.Choice(FAMILIES),
                     help="Profile family: smooth (15 phases, snap-limited), scurve (7 phases, "
                     "jerk-limited) or trapezoid (acceleration-limited) [default: smooth]."),
        click.option("--period", type=POSITIVE, metavar="SECONDS",
                     help=f"Sampling period of the setpoints [default: {DEFAULT_PERIOD:g}]."),
        click.option("--max-feed", type=POSITIVE, metavar="MM_PER_MIN",
                     help=f"Highest path feed in mm/min [default: {_D.feed * 60:g}]."),
        click.option("--max-accel", type=POSITIVE, metavar="MM_S2",
                     help=f"Highest path acceleration in mm/s^2 [default: {_D.accel:g}]."),
        click.option("--max-jerk", type=POSITIVE, metavar="MM_S3",
                     help=f"Highest path jerk in mm/s^3 [default: {_D.jerk:g}]."),
        click.option("--max-snap", type=POSITIVE, metavar="MM_S4",
                     help=f"Highest path snap in mm/s^4 [default: {_D.snap:g}]."),
        click.option("--rapid", type=POSITIVE, metavar="MM_PER_MIN",
                     help=f"Path feed of G0 moves in mm/min [default: {_D.rapid * 60:g}]."),
        click.option("--extruder/--no-extruder", default=None,
                     help="Read E words as a 3-D printer's extruder axis (mm), as Marlin "
                     "does: E moves in proportion along each X, Y, Z move, or alone (F is "
                     "then E's speed); M82 / M83 make E absolute / relative (G90 / G91 "
                     "set both); G92 E sets its position; G20 scales it. Limits from the "
                     "machine file's [axis.e]; setpoint column 'e'. [default: the machine "
                     "file's [machine] extruder, else off: E is an error, as in LinuxCNC]"),
    ]
    for option in reversed(options):
        function = option(function)
    return function


def read_machine(path: Path | None) -> Machine:
    """The machine file at ``path`` (the embedded defaults for None), errors as ``Failure``."""
    if path is None:
        return DEFAULT_MACHINE
    try:
        return load_machine(path)
    except MachineFileError as error:
        raise Failure("", EXIT_USAGE, [error]) from error
    except OSError as error:
        raise Failure(f"cannot read machine file {path}: {error.strerror or error}",
                      EXIT_IO) from error


def machine_from_options(machine_file=None, family=None, period=None, max_feed=None,
                         max_accel=None, max_jerk=None, max_snap=None, rapid=None,
                         blend_tol=None, chord_tol=None, exact_stop=False,
                         extruder=None) -> Machine:
    """The effective machine: the file's settings with the command-line values on top."""
    return read_machine(machine_file).with_overrides(
        extruder=extruder,
        profile=family,
        period=period,
        blend_tol=blend_tol,
        chord_tol=chord_tol,
        exact_stop=True if exact_stop else None,
        feed=max_feed / 60.0 if max_feed else None,
        accel=max_accel,
        jerk=max_jerk,
        snap=max_snap,
        rapid=rapid / 60.0 if rapid else None,
    )


PATH_OPTION_NAMES = ("blend_tol", "chord_tol", "exact_stop")


def path_options(function):
    """``--blend-tol`` and ``--exact-stop``: how the planner treats corners."""
    options = [
        click.option("--blend-tol", type=POSITIVE, metavar="MM",
                     help="Corner-blending tolerance where the program's G64 gives no P "
                     "[default: the machine file's, else 0.01]."),
        click.option("--chord-tol", type=POSITIVE, metavar="MM",
                     help="Chord error allowed per period on NURBS curves "
                     "[default: the machine file's, else 0.001]."),
        click.option("--exact-stop", is_flag=True,
                     help="Stop at the end of every block, as if the whole program were G61 "
                     "(no lookahead through junctions, no blending)."),
    ]
    for option in reversed(options):
        function = option(function)
    return function


def pop_machine_options(kwargs: dict) -> Machine:
    """Remove the ``machine_options`` (and ``path_options``, where the command has them)
    values from a command's ``kwargs``; the machine."""
    values = {name: kwargs.pop(name) for name in MACHINE_OPTION_NAMES}
    values.update({name: kwargs.pop(name) for name in PATH_OPTION_NAMES if name in kwargs})
    return machine_from_options(**values)


def load_program(path: Path, *, echo_warnings: bool = True, settings=None):
    """Parse ``path`` (against ``settings``, a ``gcode.Settings``: the machine file's
    ``[setup]``), turning failures into ``Failure`` and printing its warnings."""
    import gcode  # here, so that check and machine start without the interpreter

    try:
        program = gcode.parse_file(path, settings)
    except gcode.GCodeError as error:
        raise Failure("", EXIT_PROGRAM, error.diagnostics) from error
    except IsADirectoryError as error:
        raise Failure(f"{path}: is a directory", EXIT_IO) from error
    except OSError as error:
        raise Failure(f"cannot read {path}: {error.strerror or error}", EXIT_IO) from error
    if echo_warnings:
        for warning in program.warnings:
            click.echo(render_diagnostic(warning, sys.stderr), err=True, nl=False)
    return program


def count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"
