"""``jounce check``: verify a setpoint file (CSV or Parquet, from jounce or any tool)
against machine limits.

What lives here: ``SetpointCheck``, which reads a setpoint file in chunks (bounded
memory) and keeps the largest value of every checked quantity with where it occurred,
and the command that prints them. What does not: planning.

What is checked (``h`` the sampling period, the median time step of the first chunk):

* the time grid: every step equals ``h`` (within the time column's rounding); time
  increases;
* per axis x, y, z (and a, b, c, the rotary axes in degrees, and e, the extruder axis in
  mm against the machine's [axis.e] limits, when the file has those columns): velocity, acceleration, jerk and snap from forward differences of the
  positions, Delta^n p / h^n (n = 1..4), against the machine file's axis limits; the path
  (resultant of x, y, z) speed, acceleration, jerk and snap likewise against the path
  limits (speed against the larger of the feed limit and the rapid rate). Where no
  machine file or option gives a limit, the embedded defaults apply, as for planning
  (``planner.limits``): the path limits always, per-axis limits only where a machine file
  sets them (the resultant bounds every axis's component). The snap rows need positions
  to many decimals: a fourth difference of values rounded to q may be off by 8 q, which
  is 8e-10 / h^4 = 800 mm/s^4 at jounce's 10 decimals and 1 kHz, but 8e6 mm/s^4 (more
  than a typical snap limit) for positions written to 6 decimals;
* when the file has them, the tangential columns: 0 <= feed <= limit, |accel|, |jerk|,
  |snap| within their limits, their steps between rows within limit * h (continuity), and
  the feed against the speed the positions show (during a pure-rotary move, where X, Y, Z
  stand still, the feed is the speed of a, b, c (and e) together, as jounce plans it),
  within ``_feed_gap`` (A h / 4; A h / 2 for the trapezoid family, whose acceleration
  steps and which can stop at a corner between two samples).
  During a move of e alone (x, y, z, a, b, c still, e moving: a 3-D printer's retract)
  the tangential columns are e's and are held against e's limits; in a period that holds
  the end of one move and the start of the other, their speeds may add.

A forward difference Delta^n p / h^n is an average of the n-th derivative over n
periods (with a non-negative B-spline weight), so it never exceeds the derivative's
largest value: anything above a limit is a real violation. Each comparison allows for
the rounding of the file's numbers (the decimals a CSV was written with; float64 for
Parquet): the n-th difference of values rounded to q can be off by 2^(n-1) q; and a
relative ``--rtol`` (default 1e-6) covers the float rounding of positions the writer
computed (a position far along a long run carries the rounding of its arc length). Time
stamps t = k h in float64 are exact to a few ulps of t, so a position sampled at speed v
late in a long program is off by about v * 4 eps t; that too is allowed for (at 4.6 hours
and 250 mm/s it is 4e-9 mm, 30 mm/s^3 of third-difference jerk at 1 kHz). The
profile family decides what is limited: jerk not for ``trapezoid``, snap only for
``smooth``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass
from pathlib import Path

import click
import numpy as np

from planner.limits import EXTRUDER_AXIS, LINEAR_AXES, ROTARY_AXES, Machine

from .errors import EXIT_IO, EXIT_PROGRAM, Failure
from .options import machine_options, pop_machine_options
from .output import format_of

REQUIRED = ("t", "x", "y", "z")
TANGENTIAL = ("feed", "accel", "jerk", "snap")
_AUXILIARY = ROTARY_AXES + (EXTRUDER_AXIS,)  # the columns after z, when present
_EPS = float(np.finfo(float).eps)
_CARRY = 4  # rows kept from one chunk for the differences that reach into the next


@dataclass
class Finding:
    """The largest value of one checked quantity and where it was (``row`` 1 is the first
    data row; for a difference, the first of the rows it spans)."""

    quantity: str
    unit: str
    largest: float = 0.0
    limit: float | None = None
    allowance: float = 0.0
    row: int | None = None
    t: float | None = None
    line: int | None = None
    broken: bool = False  # the file itself is wrong here (a value that is not finite)

    rtol: float = 0.0

    @property
    def violated(self) -> bool:
        if self.broken:
            return True
        return self.limit is not None and not (
            self.largest <= self.limit * (1.0 + self.rtol) + self.allowance)


def _quantum_of_csv(path: Path, columns: list[str]) -> dict[str, float]:
    """Rounding step of each column: 10^-d for the most decimals d seen in rows sampled
    across the whole file (a file at rest at X1 for its first thousand rows still shows
    its precision later; ``1.2345e-06`` counts as 10 decimals), 0 for numbers written at
    full float precision (only float rounding is assumed then). The position columns
    share the finest step of the three."""
    decimals = {c: 0 for c in columns}
    size = path.stat().st_size
    with open(path, "rb") as handle:
        for k in range(20):
            handle.seek(size * k // 20)
            if k:
                handle.readline()  # the rest of a line cut by the seek
            elif handle.readline() is None:
                break
            for _ in range(200):
                raw = handle.readline()
                if not raw:
                    break
                for name, cell in zip(columns, raw.decode("utf-8", "replace").rstrip("\r\n").split(",")):
                    decimals[name] = max(decimals[name], _decimals(cell))
    quantum = {c: 0.0 if decimals[c] > 16 else 10.0 ** -decimals[c] for c in columns}
    axes = [a for a in LINEAR_AXES if a in quantum]
    quantum.update({a: min(quantum[a] for a in axes) for a in axes})
    return quantum


def _decimals(cell: str) -> int:
    """Decimal places of a number as written: 3 for ``1.250``, 10 for ``1.2345e-06``
    (its last digit is in the 10th place); more than 16 means full float precision."""
    cell = cell.strip()
    mantissa, _, exponent = cell.lower().partition("e")
    places = len(mantissa) - mantissa.index(".") - 1 if "." in mantissa else 0
    try:
        places -= int(exponent) if exponent else 0
    except ValueError:
        return 0
    return max(places, 0)


def _batches(path: Path):
    """(column names, quantum per column, iterator of {name: float array})."""
    if format_of(path) == "parquet":
        import pyarrow.parquet as pq

        # without pre-buffering: it reads whole row groups ahead (400 MB for a 17 M-row file)
        reader = pq.ParquetFile(path, pre_buffer=False)
        names = reader.schema_arrow.names
        quantum = {c: 0.0 for c in names}
        batches = reader.iter_batches(batch_size=262_144)
    else:
        import pyarrow.csv as pacsv

        import pyarrow as pa

        # Every column is read as float64 (line as int64): a type inferred from the first
        # block fails on a column that holds whole numbers only there (an axis at rest).
        with open(path, "rb") as handle:
            header = handle.readline().decode("utf-8", "replace").strip().split(",")
        types = {name: pa.int64() if name == "line" else pa.float64() for name in header}
        # 1 MB blocks: the reader keeps dozens of blocks in flight (450 MB RSS at 8 MB)
        reader = pacsv.open_csv(path, read_options=pacsv.ReadOptions(block_size=1 << 20),
                                convert_options=pacsv.ConvertOptions(column_types=types))
        names = reader.schema.names
        quantum = _quantum_of_csv(path, names)
        batches = reader
    return names, quantum, batches


class SetpointCheck:
    """Accumulates the findings of one setpoint file, chunk by chunk."""

    def __init__(self, machine: Machine, columns: list[str], quantum: dict[str, float],
                 rtol: float = 1e-6):
        self.machine = machine
        self.rtol = rtol
        self.family = machine.profile
        self.columns = columns
        self.quantum = quantum
        self.rows = 0
        self.period: float | None = None
        self.t_first = self.t_last = None
        self.findings: dict[str, Finding] = {}
        self.nonfinite: Finding | None = None
        self._carry: dict[str, np.ndarray] | None = None
        self._base = 0
        self._pos_scale = 0.0
        self._rot_scale = 0.0
        self.rotary = [a for a in _AUXILIARY if a in columns]

    # -- helpers

    def _finding(self, key: str, unit: str, limit: float | None, allowance: float = 0.0) -> Finding:
        f = self.findings.get(key)
        if f is None:
            f = self.findings[key] = Finding(key, unit)
        f.limit = None if limit is None or math.isinf(limit) else float(limit)
        f.rtol = self.rtol
        f.allowance = max(f.allowance, allowance)
        return f

    def _update(self, key, unit, values, limit, allowance, data, offset=0):
        """Track max |values|; values[i] belongs to row base + i + offset."""
        f = self._finding(key, unit, limit, allowance)
        if len(values) == 0:
            return
        i = int(np.argmax(values))
        if values[i] > f.largest or f.row is None:
            f.largest = float(values[i])
            f.row = self._base + i + offset + 1
            f.t = float(data["t"][i + offset])
            if "line" in data:
                f.line = int(data["line"][i + offset])

    # -- per chunk

    def add(self, chunk: dict[str, np.ndarray]) -> None:
        n_new = len(chunk["t"])
        if n_new == 0:
            return
        if self.nonfinite is None:
            for name, values in chunk.items():
                bad = np.flatnonzero(~np.isfinite(values))
                if len(bad):
                    row = self.rows + int(bad[0]) + 1
                    self.nonfinite = Finding(f"non-finite {name}", "", None, None, 0.0, row,
                                             broken=True)
                    break
        if self.t_first is None:
            self.t_first = float(chunk["t"][0])
        self.t_last = float(chunk["t"][-1])
        if self._carry is not None:
            data = {k: np.concatenate([self._carry[k], chunk[k]]) for k in chunk}
            self._base = self.rows - len(self._carry["t"])
        else:
            data = chunk
            self._base = 0
        self.rows += n_new
        self._pos_scale = max(self._pos_scale, float(np.nanmax(np.abs(
            np.column_stack([data[a] for a in LINEAR_AXES])))) if len(data["t"]) else 0.0)
        if self.rotary and len(data["t"]):
            self._rot_scale = max(self._rot_scale, float(np.nanmax(np.abs(
                np.column_stack([data[a] for a in self.rotary])))))
        if self.period is None:
            steps = np.diff(data["t"][:10_001])
            if len(steps) == 0:
                self._carry = {k: v[-_CARRY:] for k, v in data.items()}
                return
            self.period = float(np.median(steps))
            if not self.period > 0:
                raise Failure("the time column does not increase: not a time grid", EXIT_PROGRAM)
        self._check(data)
        self._carry = {k: v[-_CARRY:] for k, v in data.items()}

    def _check(self, data: dict[str, np.ndarray]) -> None:
        h = self.period
        lim = self.machine.limits
        # highest derivative the family limits: 2 acceleration, 3 jerk, 4 snap
        top = {"trapezoid": 2, "scurve": 3, "smooth": 4}[self.family]
        # the time column's rounding, but never more than 1 % of a period: a file whose
        # times are rounded more coarsely cannot show a uniform grid (3-decimal times of a
        # 1 kHz grid are exact)
        qt = min(self.quantum.get("t", 0.0), 0.01 * h)
        step_tol = qt + 8 * _EPS * max(abs(self.t_last or 0.0), h)
        steps = np.abs(np.diff(data["t"]) - h)
        self._update("time step deviation", "s", steps, step_tol, 0.0, data)

        position = np.column_stack([data[a] for a in LINEAR_AXES])
        qp = max(self.quantum.get(a, 0.0) for a in LINEAR_AXES)
        names = {1: "velocity", 2: "acceleration", 3: "jerk", 4: "snap"}
        units = {1: "mm/s", 2: "mm/s^2", 3: "mm/s^3", 4: "mm/s^4"}
        path_limits = {1: max(lim.feed, lim.rapid), 2: lim.accel, 3: lim.jerk, 4: lim.snap}
        for order in (1, 2, 3, 4):
            if len(position) <= order:
                break
            diff = np.diff(position, n=order, axis=0) / h ** order
            # rounding to qp: up to 2^(n-1) qp; float: a few ulps of each of 2^n values, and
            # the time stamps: t = k h in float64 is exact to a few ulps of t, which puts a
            # position sampled at speed v off by v * 4 eps t (long programs)
            timing = max(lim.feed, lim.rapid) * 4 * _EPS * abs(float(data["t"][-1]))
            allowance = (2 ** (order - 1) * qp + 2 ** order * (4 * _EPS * self._pos_scale + timing)) \
                / h ** order
            limited = order <= top
            for i, axis in enumerate(LINEAR_AXES):
                axis_limit = getattr(lim.axes[i], names[order]) if limited else None
                self._update(f"{axis} {names[order]}", units[order], np.abs(diff[:, i]), axis_limit,
                             allowance, data)
            self._update(f"path {names[order]}", units[order], np.linalg.norm(diff, axis=1),
                         path_limits[order] if limited else None, allowance * math.sqrt(3),
                         data)
            for axis in self.rotary:
                values = np.diff(data[axis], n=order) / h ** order
                q = self.quantum.get(axis, 0.0)
                allowance = (2 ** (order - 1) * q + 2 ** order * (
                    4 * _EPS * self._rot_scale + timing)) / h ** order
                limits = lim.extruder if axis == EXTRUDER_AXIS else \
                    lim.rotary[ROTARY_AXES.index(axis)]
                limit = getattr(limits, names[order]) if limited else None
                unit = units[order] if axis == EXTRUDER_AXIS else units[order].replace("mm", "deg")
                self._update(f"{axis} {names[order]}", unit, np.abs(values), limit, allowance,
                             data)

        self._columns(data, top)
        if "feed" in data:
            self._update("negative feed", "mm/s", np.maximum(-data["feed"], 0.0), 0.0,
                         self.quantum.get("feed", 0.0) / 2, data)
            if len(position) > 1:
                xyz_speed = np.linalg.norm(np.diff(position, axis=0), axis=1) / h
                speed = xyz_speed
                if self.rotary:
                    # X, Y, Z still: a pure-rotary move (or one of e alone), whose feed is
                    # that of those axes; still within the rounding (an interpolation
                    # between equal ends may round)
                    turning = np.column_stack([data[a] for a in self.rotary])
                    angular = np.linalg.norm(np.diff(turning, axis=0), axis=1) / h
                    still = 2.0 * (qp + 8 * _EPS * self._pos_scale) / h
                    speed = np.where(xyz_speed <= still, angular, xyz_speed)
                mean_feed = 0.5 * (data["feed"][1:] + data["feed"][:-1])
                # the trapezoid rule on the feed, and a stop at a corner (``_feed_gap``)
                rounding = (2 * qp + 8 * _EPS * self._pos_scale) / h \
                    + self.quantum.get("feed", 0.0)
                deviation = np.abs(speed - mean_feed)
                pair = np.zeros(len(deviation), dtype=bool)
                if EXTRUDER_AXIS in data:
                    # next to a move of e alone: the period may hold the end of one move
                    # and the start of the other, whose path parameters add
                    alone = self._e_alone(data)
                    pair = alone[1:] | alone[:-1]
                    pair[-1] = True  # the last step's move shows in the next chunk
                    joined = np.minimum(deviation, np.abs(xyz_speed + angular - mean_feed))
                    a_e = max(lim.accel, lim.extruder.acceleration)
                    self._update("feed column vs positions (e alone)", "mm/s",
                                 np.where(pair, joined, 0.0),
                                 _feed_gap(self.family, a_e, h) + rounding, 0.0, data)
                self._update("feed column vs positions", "mm/s", np.where(pair, 0.0, deviation),
                             _feed_gap(self.family, lim.accel, h) + rounding, 0.0,
                             data)

    def _columns(self, data: dict[str, np.ndarray], top: int, final: bool = False) -> None:
        """The tangential columns against their limits and their continuity; during a move
        of e alone (``_e_alone``) against e's. Which move the last row belongs to shows
        only in the next chunk (which carries it): unless ``final``, it waits."""
        h = self.period
        lim = self.machine.limits
        column_limits = {"feed": max(lim.feed, lim.rapid), "accel": lim.accel, "jerk": lim.jerk,
                         "snap": lim.snap}
        column_units = {"feed": "mm/s", "accel": "mm/s^2", "jerk": "mm/s^3", "snap": "mm/s^4"}
        alone = self._e_alone(data)
        judged = np.ones(len(alone), dtype=bool)
        if EXTRUDER_AXIS in data and not final and len(judged):
            judged[-1] = False
        e = lim.extruder
        e_limits = {"feed": max(e.velocity, e.rapid_velocity), "accel": e.acceleration,
                    "jerk": e.jerk, "snap": e.snap}
        for level, name in enumerate(TANGENTIAL, 1):
            if name not in data:
                continue
            limited = level <= top
            # during a move of e alone its columns are e's, within e's limits
            for part, limits, rows in (("", column_limits, ~alone & judged),
                                       (" (e alone)", e_limits, alone & judged)):
                if part and not rows.any():
                    continue
                values = np.where(rows, data[name], 0.0)
                q = self.quantum.get(name, 0.0)
                tol = q / 2 + 4 * _EPS * limits[name]
                self._update(f"{name} column{part}", column_units[name], np.abs(values),
                             limits[name] if limited else None, tol, data)
                # continuity: one step of this column is at most the next limit times h
                if level < len(TANGENTIAL) and level + 1 <= top:
                    next_limit = limits[TANGENTIAL[level]]
                    # a step next to a row of a move of e alone is e's
                    pair = alone[1:] | alone[:-1]
                    steps = np.where((pair if part else ~pair) & judged[1:],
                                     np.abs(np.diff(data[name])), 0.0)
                    self._update(f"{name} column step{part}", column_units[name], steps,
                                 next_limit * h, q + 8 * _EPS * limits[name], data)

    def _e_alone(self, data: dict[str, np.ndarray]) -> np.ndarray:
        """Rows of a move of e alone: those next to a step in which e moves and x, y, z
        (and a, b, c) do not (such a move starts and ends at rest, where the rows on
        either side of the boundary are small in both moves)."""
        n = len(data["t"])
        alone = np.zeros(n, dtype=bool)
        if EXTRUDER_AXIS not in data or n < 2:
            return alone
        step = np.diff(data[EXTRUDER_AXIS]) != 0.0  # between row i and i + 1
        for axis in LINEAR_AXES + tuple(a for a in self.rotary if a != EXTRUDER_AXIS):
            # still: within the file's rounding and a few ulps (an interpolation
            # between equal ends may round)
            scale = self._pos_scale if axis in LINEAR_AXES else self._rot_scale
            step &= np.abs(np.diff(data[axis])) <= self.quantum.get(axis, 0.0) + 8 * _EPS * scale
        alone[:-1] |= step
        alone[1:] |= step
        return alone

    def result(self) -> list[Finding]:
        if self._carry is not None and self.period is not None and \
                EXTRUDER_AXIS in self._carry:  # the last row, which waited for the next chunk
            self._base = self.rows - len(self._carry["t"])
            self._columns(self._carry, {"trapezoid": 2, "scurve": 3, "smooth": 4}[self.family],
                          final=True)
        findings = list(self.findings.values())
        if self.nonfinite is not None:
            findings.insert(0, self.nonfinite)
        return findings


def _feed_gap(family: str, accel: float, h: float) -> float:
    """How far the mean of two consecutive feed values may lie from the chord speed
    |p(t + h) - p(t)| / h of a correct trajectory with acceleration limit ``accel``.

    The mean is the trapezoid rule for the path length over the period, exact where the
    acceleration is constant. Where it steps by dA at tau into the period the feed has a
    kink there and the rule is off by dA tau (h - tau) / (2 h) <= dA h / 8: A h / 4 for
    a step from -A to +A. A trapezoid profile (acceleration steps) can also stop at a
    corner between two samples: the feed falls to zero at tau and rises again, so the
    mean is A tau / 2 + A (h - tau) / 2 = A h / 2 whatever tau, while the chord cuts the
    corner, down to zero at a reversal (path length A (tau^2 + (h - tau)^2) / 2 each way
    and back): the gap is then up to A h / 2. The S-curve and smooth families have a
    continuous acceleration and stop with a feed of order J h^2 within the last period,
    so A h / 4 covers them with room (their rule error is at most J h^2 / 12)."""
    return accel * h / (2.0 if family == "trapezoid" else 4.0)


def check_file(path: Path, machine: Machine, rtol: float = 1e-6) -> SetpointCheck:
    """Read ``path`` (CSV or Parquet) and check it; raises ``Failure`` for an unusable file."""
    try:
        names, quantum, batches = _batches(path)
    except (OSError, ValueError) as error:
        raise Failure(f"cannot read {path}: {_reason(error)}", EXIT_IO) from error
    missing = [c for c in REQUIRED if c not in names]
    if missing:
        raise Failure(f"{path}: no column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                      f"(a setpoint file needs at least t, x, y, z; it has {', '.join(names)})", EXIT_IO)
    wanted = [c for c in REQUIRED + _AUXILIARY + TANGENTIAL + ("line",) if c in names]
    check = SetpointCheck(machine, names, quantum, rtol)
    try:
        for batch in batches:
            chunk = {}
            for name in wanted:
                column = batch.column(batch.schema.get_field_index(name))
                dtype = np.int64 if name == "line" else np.float64
                try:
                    chunk[name] = column.to_numpy(zero_copy_only=False).astype(dtype)
                except (TypeError, ValueError) as error:
                    raise Failure(f"{path}: column {name} is not numeric", EXIT_IO) from error
            check.add(chunk)
    except (OSError, ValueError) as error:
        raise Failure(f"cannot read {path}: {_reason(error)}", EXIT_IO) from error
    if check.rows < 2:
        raise Failure(f"{path}: fewer than two rows: nothing to check", EXIT_IO)
    return check


def _reason(error: Exception) -> str:
    text = getattr(error, "strerror", None) or str(error)
    return re.sub(r"\s+", " ", text).strip()


def _fmt(value: float | None, unit: str) -> str:
    if value is None:
        return "-"
    return f"{value:.6g} {unit}".rstrip()


def render(path: Path, check: SetpointCheck, findings: list[Finding]) -> str:
    m = check.machine
    source = m.source or "embedded defaults"
    lines = [f"check: {path}: {check.rows} rows, t {check.t_first:g} .. {check.t_last:g} s, "
             f"period {check.period:g} s",
             f"limits: {source}, profile {m.profile}"]
    header = ("quantity", "largest", "limit", "where", "")
    rows = []
    for f in findings:
        where = "" if f.row is None else f"row {f.row}" + (
            f", t {f.t:.6g} s" if f.t is not None else "") + (
            f", line {f.line}" if f.line is not None else "")
        rows.append((f.quantity, _fmt(f.largest, f.unit), _fmt(f.limit, f.unit), where,
                     "VIOLATION" if f.violated else ""))
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
    for r in [header] + rows:
        lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    bad = [f.quantity for f in findings if f.violated]
    lines.append(f"result: {len(bad)} violation{'s' if len(bad) != 1 else ''}: {', '.join(bad)}"
                 if bad else "result: ok, every checked quantity within its limit")
    return "\n".join(lines) + "\n"


@click.command("check")
@click.argument("setpoints", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the findings as JSON.")
@click.option("--rtol", type=click.FloatRange(min=0.0), default=1e-6, show_default=True,
              help="Relative tolerance on every limit (floating-point rounding of positions "
              "computed far from the origin of their segment).")
@machine_options
@click.pass_context
def check_command(ctx, setpoints, as_json, rtol, **options):
    """Verify SETPOINTS (CSV or Parquet with at least t, x, y, z columns; a, b, c, e, feed,
    accel, jerk, snap and line are used when present) against the limits (e, the extruder
    axis, against the machine file's [axis.e] or the default extruder limits).

    Checks the uniform time grid, per-axis and path velocity, acceleration and jerk from
    the positions, and the tangential columns with their continuity. Prints the largest
    value of each quantity, its limit and where it occurred; exits 1 on a violation.
    """
    machine = pop_machine_options(options)
    check = check_file(setpoints, machine, rtol)
    findings = check.result()
    bad = [f for f in findings if f.violated]
    if as_json:
        click.echo(json.dumps({
            "file": str(setpoints), "rows": check.rows, "period": check.period,
            "profile": machine.profile, "ok": not bad,
            "findings": [{**asdict(f), "violated": f.violated} for f in findings],
        }, indent=2))
    else:
        click.echo(render(setpoints, check, findings), nl=False)
    if bad:
        ctx.exit(EXIT_PROGRAM)

