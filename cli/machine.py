"""``jounce machine``: the effective machine settings, as a machine file or as JSON.

What lives here: the command and the TOML rendering of a ``planner.limits.Machine``
(the output is itself a valid machine file: ``jounce machine > mill.toml`` starts one).
What does not: reading machine files (``planner.limits``).
"""

from __future__ import annotations

import json
import math

import click

from planner.limits import EXTRUDER_AXIS, LINEAR_AXES, Machine

from .options import machine_options, pop_machine_options

_AXIS_UNITS = {"max_velocity": "/s", "max_acceleration": "/s^2", "max_jerk": "/s^3",
               "max_snap": "/s^4", "rapid_velocity": "/s"}


def _number(value: float) -> str:
    """Shortest text that reads back as ``value`` (TOML float or integer)."""
    text = repr(float(value))
    if text.endswith(".0"):
        text = text[:-2]
    return text


def _comment(value: float, unit: str, per_minute: bool = False) -> str:
    extra = f", {value * 60:g} {unit.split('/')[0]}/min" if per_minute else ""
    return f"# {unit}{extra}"


def render_toml(machine: Machine) -> str:
    """``machine`` as a machine file with units in comments."""
    data = machine.as_dict()
    source = machine.source or "embedded defaults (no machine file)"
    out = [f"# jounce machine settings: {source}",
           "# command-line options, when given, are already applied", ""]
    m = data["machine"]
    out += ["[machine]", f"name = {json.dumps(m['name'])}", f"profile = {json.dumps(m['profile'])}",
            f"period = {_number(m['period'])}  # s"]
    if m.get("extruder"):
        out.append("extruder = true  # E words move the extruder axis [axis.e]")
    out.append("")
    p = data["path"]
    out += ["[path]",
            f"max_velocity = {_number(p['max_velocity'])}  {_comment(p['max_velocity'], 'mm/s', True)}",
            f"max_acceleration = {_number(p['max_acceleration'])}  # mm/s^2",
            f"max_jerk = {_number(p['max_jerk'])}  # mm/s^3",
            f"max_snap = {_number(p['max_snap'])}  # mm/s^4",
            f"rapid_velocity = {_number(p['rapid_velocity'])}  "
            f"{_comment(p['rapid_velocity'], 'mm/s', True)}", ""]
    t = data["tolerance"]
    out += ["[tolerance]  # read and stored; corner blending and curve approximation will use them",
            f"blend = {_number(t['blend'])}  # mm", f"chord = {_number(t['chord'])}  # mm", ""]
    axes = {name: values for name, values in data["axis"].items()
            if any(v is not None for v in values.values())}
    if not axes:
        out += ["# no [axis.*] tables: the axes are limited only through the path limits", ""]
    for name, values in axes.items():
        unit = "mm" if name in LINEAR_AXES or name == EXTRUDER_AXIS else "deg"
        note = ""
        out.append(f"[axis.{name}]{note}")
        for key, value in values.items():
            if value is None:
                out.append(f"# {key}: unlimited")
            elif key == "rapid_velocity" and value == values["max_velocity"]:
                out.append(f"# {key} = {_number(value)}  (as max_velocity)")
            else:
                out.append(f"{key} = {_number(value)}  # {unit}{_AXIS_UNITS[key]}")
        out.append("")
    setup = data.get("setup") or {}
    if setup:
        out.append("[setup]  # what programs are read against")
        for key, value in setup.items():
            out.append(f"{key} = {json.dumps(value)}")
        out.append("")
    return "\n".join(out)


def render_json(machine: Machine) -> str:
    def clean(value):
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        return value

    return json.dumps(clean(machine.as_dict()), indent=2) + "\n"


@click.command("machine")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a machine file.")
@machine_options
def machine_command(as_json, **options):
    """Print the effective machine settings: the machine file (or the embedded defaults)
    with the command-line options applied.

    The output is a valid machine file: `jounce machine > mill.toml` starts one. Infinite
    (unset) axis limits appear as comments.
    """
    machine = pop_machine_options(options)
    click.echo(render_json(machine) if as_json else render_toml(machine), nl=False)
