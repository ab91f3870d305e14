"""``jounce view``: open a program (planned on the fly) or a recording in the rerun viewer.

What lives here: the command, ``viewer_command`` (the exact command line it runs, which the
tests check instead of opening a window) and ``build_recording`` (the .rrd it opens).
What does not: the recording's layout (``rerun_log``).

The viewer runs in the foreground; when it closes, the temporary recording of a program is
removed (keep it with ``--save``). It binds to 127.0.0.1 only: by default the rerun viewer
listens on every interface.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import click

from planner.limits import FAMILIES, Machine

from .errors import EXIT_IO, EXIT_USAGE, Failure
from .options import load_program, machine_options, pop_machine_options, path_options
from .output import atomic_output


def viewer_executable() -> list[str]:
    """The rerun viewer that came with rerun-sdk: beside this Python, else on PATH, else
    ``python -m rerun``."""
    beside = Path(sys.executable).with_name("rerun")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("rerun")
    return [found] if found else [sys.executable, "-m", "rerun"]


def viewer_command(recording: Path) -> list[str]:
    """The command that opens ``recording``."""
    return viewer_executable() + ["--bind", "127.0.0.1", str(recording)]


def parse_families(text: str | None) -> list[str]:
    if text is None:
        return []
    families = [f.strip() for f in text.split(",") if f.strip()]
    unknown = [f for f in families if f not in FAMILIES]
    if unknown or not families:
        raise Failure(f"--compare takes a comma-separated list of {', '.join(FAMILIES)}; "
                      f"got {text!r}", EXIT_USAGE)
    return list(dict.fromkeys(families))


def build_recording(program: Path, machine: Machine, families: list[str], target: Path,
                    max_rate_hz: float | None = None) -> None:
    """Plan ``program`` and write the recording ``view`` opens: one family (the machine's
    profile) as ``plan --rrd`` writes it, or several overlaid (``families``)."""
    from planner import api

    from .rerun_log import write_comparison, write_recording

    import gcode

    parsed = load_program(program, settings=machine.settings)
    rotary = gcode.rotary_axes(program, search_path=machine.settings.subroutine_path,
                               extruder=machine.extruder)
    lim = machine.limits
    limits = {"feed": lim.feed, "accel": lim.accel, "jerk": lim.jerk, "snap": lim.snap}
    if not families:
        samples = api.setpoints(api.plan(parsed, machine), machine.period)
        write_recording(target, samples, name=program.name, limits=limits, max_rate_hz=max_rate_hz,
                        rotary=rotary)
        return
    runs = {f: api.setpoints(api.plan(parsed, machine, f), machine.period) for f in families}
    write_comparison(target, runs, name=program.name, limits=limits, max_rate_hz=max_rate_hz)


def spawn_viewer(command: list[str]) -> int:
    """Run the viewer and wait for it to close; its exit status."""
    try:
        return subprocess.call(command)
    except OSError as error:
        raise Failure(f"cannot start the rerun viewer {command[0]}: {error.strerror or error}",
                      EXIT_IO) from error


@click.command("view")
@click.argument("source", type=click.Path(exists=True, dir_okay=False, path_type=Path),
                metavar="PROGRAM|RECORDING.rrd")
@click.option("--compare", metavar="FAMILIES",
              help="Plan PROGRAM with several profile families and overlay them in one "
              "recording, e.g. smooth,scurve,trapezoid.")
@click.option("--save", type=click.Path(dir_okay=False, path_type=Path), metavar="OUT.rrd",
              help="Keep the recording of PROGRAM in OUT.rrd.")
@click.option("--no-viewer", is_flag=True, help="Only write the recording (needs --save).")
@click.option("--max-rate", type=click.FloatRange(min=0.0, min_open=True), metavar="HZ",
              help="Log the time series at most this often (long programs) [default: every sample].")
@machine_options
@path_options
def view_command(source, compare, save, no_viewer, max_rate, **options):
    """Open PROGRAM (planned now) or a recording in the rerun viewer.

    With --compare the families are logged into one recording under /motion/<quantity>/<family>
    and /path/<family>, so that their feed, acceleration, jerk and snap overlay like the
    paper's Figs. 6-14.
    """
    machine = pop_machine_options(options)
    families = parse_families(compare)
    if no_viewer and save is None:
        raise Failure("--no-viewer needs --save OUT.rrd: otherwise nothing would be kept", EXIT_USAGE)
    if source.suffix.lower() == ".rrd":
        if families or save is not None:
            raise Failure("--compare and --save plan a PROGRAM; a recording opens as it is",
                          EXIT_USAGE)
        if not no_viewer:
            spawn_viewer(viewer_command(source))
        return
    if save is not None:
        try:
            with atomic_output(save) as tmp:
                build_recording(source, machine, families, tmp, max_rate)
        except OSError as error:
            raise Failure(f"cannot write {save}: {error.strerror or error}", EXIT_IO) from error
        click.echo(f"jounce: wrote {save}", err=True)
        if not no_viewer:
            spawn_viewer(viewer_command(save))
        return
    with tempfile.TemporaryDirectory(prefix="jounce-view-") as folder:
        recording = Path(folder) / (source.stem + ".rrd")
        build_recording(source, machine, families, recording, max_rate)
        spawn_viewer(viewer_command(recording))
