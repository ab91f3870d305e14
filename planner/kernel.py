"""The compiled kernel, or None: ``planner/_kernel.c`` built at install (optional, see
pyproject.toml), unless ``JOUNCE_KERNEL=numpy`` asks for the numpy code alone.

What lives here: the choice, ``piece``, the tuple ``_kernel.within`` reads for a piece
of programmed path, and ``segment``, the one ``_kernel.blend_distance`` reads for a line
or arc. What does not: the numeric functions (each in the module of its Python
or numpy twin, which calls the kernel where it is there: ``planner.blend._within``,
``_shape``, ``_chord_deviation``, ``_arc_distance``, ``_checked``, ``Blend._arc_table``
and ``Blend.point``,
``planner.arcfit._Fits`` and ``_Runs._longest_in``, ``planner.transition.reach`` and
``_solve``, ``planner.smooth.duration``, ``planner.caps._varying_caps`` and
``_path_caps``, ``planner.lookahead.rest_to_rest_time`` (corner blending's trial runs,
their runs and junctions included) and ``line_corner_times`` (those of a corner between
two lines, the cut lines included), ``planner.trajectory._blend_points`` and
``_sample_pieces``). The CSV text
has its own extension, ``cli/_csvtext.c`` (``cli.output``), which ``JOUNCE_KERNEL=numpy``
turns off too.

The scalar ones (feed changes, trial runs, curve and helix caps) give the Python code's
very floats. The geometric ones follow numpy's formulas in the same order and agree to
rounding;
where a program's plan hangs on a comparison at the last bit (a fit exactly at its
budget, a blend exactly at its tolerance), the two can choose differently. A curvature
jump of rounding size, where a blend meets what it leaves of an arc, was one such place
until ``planner.junction.SAME_CURVATURE`` made it none.
"""

from __future__ import annotations

import math
import os

from gcode.segments import Line

def wanted() -> bool:
    """Whether the compiled extensions may be used: not under ``JOUNCE_KERNEL=numpy``
    (``cli.output`` asks it for the CSV text's)."""
    return os.environ.get("JOUNCE_KERNEL", "").lower() != "numpy"


if not wanted():
    kernel = None
else:
    try:
        from . import _kernel as kernel
    except ImportError:  # built without a C compiler: numpy alone
        kernel = None


def name() -> str:
    """Which code plans: "compiled" or "numpy"."""
    return "compiled" if kernel is not None else "numpy"


def piece(seg, s0: float, s1: float) -> tuple:
    """``seg`` (a ``Line`` or ``Arc``) between arc lengths s0 < s1 as ``_kernel.within``
    reads it: (0.0, a, b) for a line from a to b, else (1.0, p, q, n, centre p and q,
    length, sweep, start angle, start and end radius, rise, the normal coordinates of
    start and end, the end point, s0, s1), the quantities of
    ``planner.blend._distance_to_piece``."""
    if isinstance(seg, Line):
        a, b = seg.point([s0, s1]).tolist()
        return (0.0, *a, *b)
    p, q, n = seg.axes
    theta0 = math.atan2(seg.start[q] - seg.center[q], seg.start[p] - seg.center[p])
    end = seg.end.tolist()
    return (1.0, float(p), float(q), float(n), float(seg.center[p]), float(seg.center[q]),
            seg.length, seg.sweep, theta0, seg.start_radius, seg.end_radius, seg.rise,
            float(seg.start[n]), float(seg.end[n]), *end, float(s0), float(s1))


def segment(seg) -> tuple | None:
    """``seg`` as ``_kernel.blend_distance`` and ``blend_check`` read it (the quantities of
    ``planner.blend._local`` and ``piece``): (0.0, start, end, length) for a line, or
    (1.0, p, q, n, centre p and q, length, sweep, start angle, start and end radius, rise,
    start, end) for an arc; None for a line of no length or of auxiliary axes alone, which
    the numpy code takes."""
    if isinstance(seg, Line):
        L = seg.length
        if L == 0.0 or seg.pure_rotary:
            return None
        return (0.0, *seg.start.tolist(), *seg.end.tolist(), L)
    p, q, n = seg.axes
    theta0 = math.atan2(seg.start[q] - seg.center[q], seg.start[p] - seg.center[p])
    return (1.0, float(p), float(q), float(n), float(seg.center[p]), float(seg.center[q]),
            seg.length, seg.sweep, theta0, seg.start_radius, seg.end_radius, seg.rise,
            *seg.start.tolist(), *seg.end.tolist())
