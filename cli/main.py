"""The ``jounce`` command: a click group and its exit codes.

Exit codes (documented in the README):

* 0: success
* 1: the program could not be planned (G-code errors, printed as
  ``file:line:col: error[CODE]: message`` with the source line and a caret)
* 2: bad command-line usage (unknown option, a value out of range)
* 3: an input could not be read or an output could not be written
* 130: interrupted (Ctrl-C or SIGTERM); no partial output is left behind

Batch runs (``jounce plan`` with several programs) exit with the worst code of their
programs; ``jounce check`` exits 1 when the setpoints violate a limit.

What lives here: the group, its global options (``--debug``, ``--version``) and the
translation of failures into messages and exit codes. Each command lives in its own
module.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from importlib.metadata import PackageNotFoundError, version

import click

from .errors import (EXIT_INTERRUPTED, EXIT_IO, EXIT_OK, EXIT_PROGRAM, EXIT_USAGE,  # noqa: F401
                     Failure)
from .process import collect_rarely
from .render import render_diagnostic, render_error


def _version() -> str:
    try:
        return version("jounce")
    except PackageNotFoundError:  # running from a source tree without installing
        return "0+unknown"


def compiled_parts() -> str:
    """Which compiled extensions are in use: the planner's kernel (``planner.kernel``) and
    the CSV text (``cli.output``); each falls back to numpy where it was not built."""
    from planner.kernel import name  # numpy's import, only when asked

    from .output import _csvtext

    planner, text = name() == "compiled", _csvtext is not None
    if planner and text:
        return "compiled planner kernel and CSV text"
    if planner:
        return "compiled planner kernel; CSV text with numpy"
    if text:
        return "compiled CSV text; no compiled planner kernel: numpy alone, slower"
    return "no compiled planner kernel: numpy alone, slower"


def _show_version(ctx: click.Context, value: bool) -> None:
    if not value or ctx.resilient_parsing:
        return
    click.echo(f"jounce, version {_version()} ({compiled_parts()})")
    ctx.exit()


class JounceGroup(click.Group):
    """Runs commands with the failure handling described in the module docstring."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except Failure as failure:
            if ctx.obj and ctx.obj.get("debug"):
                raise
            for diag in failure.diagnostics:
                click.echo(render_diagnostic(diag, sys.stderr), err=True, nl=False)
            if str(failure):
                click.echo(render_error(str(failure), sys.stderr), err=True, nl=False)
            ctx.exit(failure.code)
        except KeyboardInterrupt:
            click.echo(render_error("interrupted", sys.stderr), err=True, nl=False)
            ctx.exit(EXIT_INTERRUPTED)
        except BrokenPipeError:
            # the reader went away (``jounce segments ... | head``): nothing more to say
            with contextlib.suppress(OSError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            ctx.exit(EXIT_IO)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except Exception as error:  # a bug, or input nobody foresaw: no traceback unless asked
            if ctx.obj and ctx.obj.get("debug"):
                raise
            click.echo(render_error(f"internal error: {type(error).__name__}: {error} (run with "
                                    "--debug for the traceback)", sys.stderr), err=True, nl=False)
            ctx.exit(EXIT_PROGRAM)


@click.group(cls=JounceGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--version", is_flag=True, expose_value=False, is_eager=True,
              callback=lambda ctx, param, value: _show_version(ctx, value),
              help="Show the version (and which compiled parts are there: the planner kernel, "
              "the CSV text) "
              "and exit.")
@click.option("--debug", is_flag=True, help="Show Python tracebacks for failures.")
@click.pass_context
def jounce(ctx: click.Context, debug: bool) -> None:
    """Turn G-code part programs into time-stamped, jerk-continuous axis setpoints."""
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


def _register() -> None:
    from .check import check_command
    from .info import info_command, segments_command
    from .machine import machine_command
    from .plan import plan_command
    from .view import view_command

    for command in (plan_command, info_command, segments_command, check_command, machine_command,
                    view_command):
        jounce.add_command(command)


def _terminate(signum, frame):
    # SIGTERM (kill) gets the same clean-up as Ctrl-C: temporary outputs are removed.
    raise KeyboardInterrupt


_register()


def main() -> None:
    signal.signal(signal.SIGTERM, _terminate)
    collect_rarely()
    jounce(prog_name="jounce")
