"""Benchmark jounce against its peers and print one table (issue 7).

What lives here: generators for the synthetic inputs (a CAM-like G1 program, a chain of
arcs in all three planes, the butterfly NURBS repeated), the timed measurements (parse,
plan, sample and write, the real command line end to end, its peak memory), the same
measurements for the peers (gcodeparser, pygcode, ruckig), and an optional pyinstrument
profile of the end-to-end run. What does not: anything jounce itself needs; nothing here
is imported by the package.

Run ``python bench/run.py --help``; ``bench/README.md`` says what each row means.
Every generated file goes to a temporary directory that is removed at the end; corpus
programs are read where they are (``--corpus``, default ``../shared/corpus``).
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DEFAULT_CORPUS = REPO.parent / "shared" / "corpus"
NURBS_PROGRAM = REPO.parent / "shared" / "reference" / "nurbs" / "programs" / "butterfly_linuxcnc_g6_2.ngc"
CORPUS_PROGRAMS = {
    "tiger.nc": "CauldronDevelopmentLLC_CAMotics/examples/tiger/tiger.nc",
    "linuxcnc_sample.ngc": "dillonhuff_gpr/gcode_samples/linuxcnc_sample.ngc",
    "circle_small_segments_ncd.ngc": "LinuxCNC_linuxcnc/tests/trajectory-planner/circular-arcs/"
                                     "nc_files/performance/circle_small_segments_ncd.ngc",
}

# Targets of issue 7 (ratios are jounce / peer, medians of the same run).
TARGET_PARSE_VS_GCODEPARSER = 5.0
TARGET_PLAN_VS_RUCKIG = 1.0
TARGET_RTF_CSV = 1000.0
TARGET_PEAK_MB = 500.0


# ------------------------------------------------------------------------ generators


def write_cam_program(path: Path, lines: int, seed: int = 7) -> None:
    """A CAM-like 3-axis finishing program of exactly ``lines`` lines.

    Mostly ``G1 X Y Z`` moves 0.01-1 mm long (log-uniform) whose heading turns by a few
    degrees per move, over a smooth surface z(x, y); about one move in 500 is a sharp
    corner, one in 1000 changes F, one in 5000 is a retract, rapid and plunge.
    Every line carries its G word, as most CAM posts write it (and as gcodeparser needs).
    """
    rng = np.random.default_rng(seed)
    header = ["(jounce bench: CAM-like G1 program, seed %d)" % seed, "G21 G90 G94 G17",
              "G0 X100.0000 Y100.0000 Z5.0000", "G1 Z0.0000 F1200"]
    body_lines = max(lines - len(header) - 1, 0)
    step = 10.0 ** rng.uniform(-2.0, 0.0, body_lines)
    turn = rng.normal(0.0, math.radians(2.0), body_lines)
    corner = rng.random(body_lines) < 0.002
    turn[corner] += rng.uniform(-math.pi / 2, math.pi / 2, int(corner.sum()))
    feed_change = rng.random(body_lines) < 0.001
    feeds = rng.choice([600, 1200, 1800, 2400, 3000, 4800, 6000], body_lines)
    rapid = rng.random(body_lines) < 0.0002
    jump = rng.uniform(10.0, 190.0, (body_lines, 2))

    def z_of(x: float, y: float) -> float:
        return 0.8 * math.sin(x / 17.0) * math.cos(y / 23.0) - 1.0

    out = header[:]
    x, y, heading = 100.0, 100.0, 0.0
    cos, sin = math.cos, math.sin
    i = 0
    while len(out) < lines - 1:
        if rapid[i] and len(out) + 3 < lines - 1:
            x, y = jump[i]
            out.append("G0 Z5.0000")
            out.append(f"G0 X{x:.4f} Y{y:.4f}")
            out.append(f"G1 Z{z_of(x, y):.4f} F300")
            i += 1
            continue
        heading += turn[i]
        nx, ny = x + step[i] * cos(heading), y + step[i] * sin(heading)
        if not (0.0 < nx < 200.0 and 0.0 < ny < 200.0):
            heading += math.pi  # turn back at the edge of the stock
            nx, ny = x + step[i] * cos(heading), y + step[i] * sin(heading)
        x, y = nx, ny
        line = f"G1 X{x:.4f} Y{y:.4f} Z{z_of(x, y):.4f}"
        if feed_change[i]:
            line += f" F{feeds[i]}"
        out.append(line)
        i += 1
    out.append("M30")
    path.write_text("\n".join(out[:lines]) + "\n")


_PLANES = {17: (0, 1, 2, "I", "J"), 18: (2, 0, 1, "K", "I"), 19: (1, 2, 0, "J", "K")}


def write_arc_program(path: Path, arcs: int, seed: int = 11) -> None:
    """``arcs`` G2/G3 moves in IJK form, in chains of tangent arcs of 0.5-5 mm radius.

    The plane changes every 1000 arcs (G17, G18, G19 in turn, so XY, ZX and YZ arcs);
    one arc in ten is a helix (the normal axis rises or falls by up to 0.2 mm). A chain
    breaks (a corner) when it leaves the 100 mm cube, turning back towards its centre.
    """
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.5, 5.0, arcs)
    sweep = np.radians(rng.uniform(10.0, 120.0, arcs))
    flip = rng.random(arcs) < 0.3
    helix = np.where(rng.random(arcs) < 0.1, rng.uniform(-0.2, 0.2, arcs), 0.0)
    feed_change = rng.random(arcs) < 0.002
    feeds = rng.choice([600, 1200, 2400, 3000, 4800], arcs)
    out = ["(jounce bench: arcs in all planes, seed %d)" % seed, "G21 G90 G94 G17",
           "G0 X50.0000 Y50.0000 Z50.0000", "G1 X51.0000 F2400"]
    pos = [51.0, 50.0, 50.0]
    u = (1.0, 0.0)  # in-plane unit vector from the last centre to the current point
    ccw = True
    plane = 17
    for i in range(arcs):
        prefix = ""
        if i and i % 1000 == 0:
            plane = {17: 18, 18: 19, 19: 17}[plane]
            prefix = f"G{plane} "
            u = None  # a new plane: the chain starts again
        p, q, n, l1, l2 = _PLANES[plane]
        s1, s2 = pos[p], pos[q]
        r = float(radius[i])
        if u is None or not all(5.0 < pos[k] < 95.0 for k in (p, q)):
            # A corner: the centre lies towards the middle of the cube.
            a = math.atan2(50.0 - s2, 50.0 - s1) + rng.uniform(-1.0, 1.0)
            c1, c2 = s1 + r * math.cos(a), s2 + r * math.sin(a)
        else:
            if flip[i]:
                ccw = not ccw  # an S bend: the centre moves to the other side
                c1, c2 = s1 + r * u[0], s2 + r * u[1]
            else:
                c1, c2 = s1 - r * u[0], s2 - r * u[1]
        i_off, j_off = round(c1 - s1, 4), round(c2 - s2, 4)
        c1, c2 = s1 + i_off, s2 + j_off
        r = math.hypot(s1 - c1, s2 - c2)
        a0 = math.atan2(s2 - c2, s1 - c1)
        a1 = a0 + (sweep[i] if ccw else -sweep[i])
        e1, e2 = round(c1 + r * math.cos(a1), 4), round(c2 + r * math.sin(a1), 4)
        en = round(pos[n] + float(helix[i]), 4)
        end = [0.0, 0.0, 0.0]
        end[p], end[q], end[n] = e1, e2, en
        words = f"{prefix}G{3 if ccw else 2} X{end[0]:.4f} Y{end[1]:.4f} Z{end[2]:.4f} " \
                f"{l1}{i_off:.4f} {l2}{j_off:.4f}"
        if feed_change[i]:
            words += f" F{feeds[i]}"
        out.append(words)
        u = ((e1 - c1) / r, (e2 - c2) / r)
        pos = end
    out.append("M30")
    path.write_text("\n".join(out) + "\n")


def write_nurbs_program(path: Path, repeat: int, source: Path = NURBS_PROGRAM) -> bool:
    """The butterfly's G6.2 curve ``repeat`` times (LinuxCNC dialect); False if no source.

    Only the motion is repeated: the rapid to the start, the feed, the curve and the closing
    G1. The preamble keeps its units, plane and modes and drops G54 (work offsets are not
    what this row measures).
    """
    if not source.is_file():
        return False
    lines = source.read_text().splitlines()
    start = next(i for i, t in enumerate(lines) if t.startswith("G0"))
    end = next(i for i in range(len(lines) - 1, -1, -1) if lines[i].startswith("G1"))
    body = lines[start:end + 1]
    out = ["(jounce bench: butterfly NURBS x%d)" % repeat, "G21 G17 G40 G90 G94"]
    for _ in range(repeat):
        out.extend(body)
    out.append("M2")
    path.write_text("\n".join(out) + "\n")
    return True


def count_lines(path: Path) -> int:
    with open(path, "rb") as handle:
        data = handle.read()
    return data.count(b"\n") + (0 if data.endswith(b"\n") or not data else 1)


# ------------------------------------------------------------------------ measuring


@dataclass
class Row:
    """One measured quantity over the repeats (``values``), or a note instead."""

    input: str
    measure: str
    unit: str
    values: list[float] = field(default_factory=list)
    note: str = ""
    higher_is_better: bool = True

    @property
    def median(self) -> float | None:
        return statistics.median(self.values) if self.values else None


class Bench:
    def __init__(self, args: argparse.Namespace, tmp: Path):
        self.args = args
        self.tmp = tmp
        self.rows: list[Row] = []
        self.info: dict[str, dict] = {}

    def row(self, input_name: str, measure: str, unit: str, **kw) -> Row:
        for r in self.rows:
            if r.input == input_name and r.measure == measure:
                return r
        r = Row(input_name, measure, unit, **kw)
        self.rows.append(r)
        return r

    def get(self, input_name: str, measure: str) -> Row | None:
        return next((r for r in self.rows if r.input == input_name and r.measure == measure), None)

    def checkpoint(self, records=(), profiles=()) -> None:
        """Write everything measured so far to ``--json`` (so an interrupted run keeps it)."""
        if not self.args.json:
            return
        Path(self.args.json).write_text(json.dumps({
            "machine": machine_name(), "source": getattr(self.args, "source", ""),
            "repeat": self.args.repeat, "plan_repeat": self.args.plan_repeat,
            "e2e_repeat": self.args.e2e_repeat, "sample_rows": self.args.sample_rows,
            "inputs": self.info,
            "rows": [{"input": r.input, "measure": r.measure, "unit": r.unit, "values": r.values,
                      "median": r.median, "note": r.note} for r in self.rows],
            "targets": list(records), "profiles": list(profiles)}, indent=1))

    def log(self, text: str) -> None:
        if not self.args.quiet:
            print(f"[{time.strftime('%H:%M:%S')}] {text}", file=sys.stderr, flush=True)


def _clear() -> None:
    gc.collect()


def _timed(fn):
    t0 = time.perf_counter()
    result = fn()
    return time.perf_counter() - t0, result


def streaming_api(gcode_module):
    """The gcode package's streaming reader, if it has one, as (label, path -> iterator of
    segments): ``open_program(path).segments()``, else a public callable whose name says
    it streams or iterates."""
    if callable(getattr(gcode_module, "open_program", None)):
        def read(path):
            with gcode_module.open_program(path) as reader:
                yield from reader.segments()

        return "open_program().segments()", read
    names = getattr(gcode_module, "__all__", dir(gcode_module))
    for name in names:
        if re.search(r"stream|iter", name, re.I) and callable(getattr(gcode_module, name, None)):
            return f"{name}()", getattr(gcode_module, name)
    return None, None


def jounce_command() -> list[str]:
    """The installed ``jounce`` script beside this interpreter, else the one on PATH."""
    beside = Path(sys.executable).with_name("jounce")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("jounce")
    if found:
        return [found]
    return [sys.executable, "-c", "from cli.main import main; main()"]


class TimedOut(Exception):
    """The command line did not finish within ``--e2e-timeout``."""

    def __init__(self, seconds: float, rss_mb: float):
        super().__init__(f"did not finish in {seconds:.0f} s")
        self.seconds, self.rss_mb = seconds, rss_mb


# The command line runs under this small watcher, itself a fresh interpreter: a child's
# ru_maxrss also counts the memory of the process it was forked from (Linux carries the
# old address space's high-water mark over exec), so measuring straight from this
# process, which may hold a few hundred MB by then, would overstate the peak.
# ``jounce plan`` runs up to two more processes beside its own (``cli.stages``, the CSV
# writer of ``cli.output``), so the watcher also polls the resident memory of the whole
# process tree every 0.1 s and reports its largest sum ("tree_kib").
_WATCHER = r"""
import json, os, signal, subprocess, sys, time
report, command = sys.argv[1], sys.argv[2:]
t0 = time.perf_counter()
child = subprocess.Popen(command)
stopped = False
def stop(signum, frame):
    global stopped
    stopped = True
    child.terminate()
signal.signal(signal.SIGTERM, stop)
page_kib = os.sysconf("SC_PAGE_SIZE") // 1024
def tree_kib(root):
    parents, rss = {}, {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(name)] = int(fields[1])
        rss[int(name)] = int(fields[21]) * page_kib
    total, todo = 0, [root]
    while todo:
        pid = todo.pop()
        total += rss.get(pid, 0)
        todo += [p for p, parent in parents.items() if parent == pid]
    return total
peak = 0
while True:
    try:
        pid, status, usage = os.wait4(child.pid, os.WNOHANG)
    except InterruptedError:
        continue
    if pid:
        break
    peak = max(peak, tree_kib(child.pid))
    time.sleep(0.1)
with open(report, "w") as out:
    json.dump({"wall": time.perf_counter() - t0, "code": os.waitstatus_to_exitcode(status),
               "maxrss_kib": usage.ru_maxrss, "tree_kib": peak, "stopped": stopped}, out)
"""


def run_cli(args: list[str], stderr_path: Path, timeout: float | None = None
            ) -> tuple[float, int, float, str]:
    """Run ``jounce`` with ``args``; (wall s, exit code, max RSS MB of all its processes
    together, stderr text).

    The wall time is taken around the command alone (by the watcher). With ``timeout``
    the run is stopped (SIGTERM, which the command line cleans up after) once it has
    taken that long, and ``TimedOut`` carries the peak RSS it had reached.
    """
    report = stderr_path.with_suffix(".rusage.json")
    with open(stderr_path, "wb") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-c", _WATCHER, str(report)] + jounce_command()
                                + args, stdout=subprocess.DEVNULL, stderr=err)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.terminate()
            proc.wait()
        waited = time.perf_counter() - t0
    result = json.loads(report.read_text())
    # the largest sum over its processes, at least the main process's own peak (KiB)
    rss = max(result["maxrss_kib"], result["tree_kib"]) / 1024.0
    if result["stopped"]:
        raise TimedOut(waited, rss)
    text = stderr_path.read_text(errors="replace")
    return result["wall"], result["code"], rss, text


_CYCLE = re.compile(r"cycle time ([0-9.eE+-]+) s")


def bench_jounce(bench: Bench, name: str, path: Path, *, peers: bool) -> None:
    """Every jounce measurement of one input (and, with ``peers``, the peers')."""
    import gcode

    args = bench.args
    lines = count_lines(path)
    info = bench.info.setdefault(name, {"path": str(path), "lines": lines,
                                        "bytes": path.stat().st_size})
    bench.log(f"{name}: {lines} lines")

    # -- parse (whole file, and streaming if the package has it), peers interleaved
    try:
        program = gcode.parse_file(path)
    except gcode.GCodeError as error:
        d = error.diagnostics[0]
        note = f"not supported yet ({d.code}: {d.message[:60]})"
        bench.row(name, "parse (gcode.parse_file)", "lines/s", note=note)
        info["error"] = f"{d.code} line {d.line}: {d.message}"
        return
    info["segments"] = len(program.segments)
    del program
    _clear()
    stream_name, stream_fn = streaming_api(gcode)
    peer_fns = peer_parsers() if peers else {}
    for rep in range(args.repeat):
        dt, program = _timed(lambda: gcode.parse_file(path))
        del program
        _clear()
        bench.row(name, "parse (gcode.parse_file)", "lines/s").values.append(lines / dt)
        if stream_fn is not None:
            dt, n = _timed(lambda: sum(1 for _ in stream_fn(path)))
            bench.row(name, f"parse streaming ({stream_name})", "lines/s").values.append(lines / dt)
            _clear()
        for peer, fn in list(peer_fns.items()):
            try:
                dt, n = _timed(lambda: fn(path))
            except Exception as error:  # a peer that cannot read this input: no row
                bench.log(f"{name}: peer {peer} failed ({type(error).__name__}: {error})")
                del peer_fns[peer]
                continue
            bench.row(name, f"peer {peer} parse", "lines/s").values.append(lines / dt)
            info[f"{peer}_items"] = n
            _clear()
        bench.log(f"{name}: parse repeat {rep + 1}/{args.repeat}")
        bench.checkpoint()
    if stream_fn is None:
        bench.row(name, "parse streaming", "lines/s",
                  note="no streaming API in gcode/__init__.py yet")

    # -- plan: smooth family with lookahead, streaming blocks, segments already read
    duration = info.get("motion_s", args.motion or 0.0)
    if args.plan_repeat == 0:
        bench.log(f"{name}: planning skipped (--plan-repeat 0)")
    else:
        duration = _bench_plan(bench, name, path, info, peers)
    _bench_e2e(bench, name, path, info, duration)


def _bench_plan(bench: Bench, name: str, path: Path, info: dict, peers: bool) -> float:
    """Plan, the ruckig peer and in-process sampling/writing; returns the motion duration."""
    import gcode
    from cli.output import write_csv, write_parquet
    from planner.limits import DEFAULT_MACHINE
    from planner.trajectory import plan_blocks, sample_blocks

    args = bench.args
    machine = DEFAULT_MACHINE
    period = machine.period
    program = gcode.parse_file(path)
    segments = program.segments
    blocks = None
    for rep in range(args.plan_repeat):
        blocks = None
        _clear()
        dt, blocks = _timed(lambda: list(plan_blocks(segments, machine.limits, "smooth",
                                                     period=period)))
        bench.row(name, "plan (plan_blocks, smooth, lookahead)", "blocks/s").values.append(len(blocks) / dt)
        bench.row(name, "plan, per segment", "segments/s").values.append(len(segments) / dt)
        bench.log(f"{name}: plan repeat {rep + 1}/{args.plan_repeat}: {len(blocks)} blocks in {dt:.2f} s")
        bench.checkpoint()
    try:
        from cli.stages import PreparedElsewhere
    except ImportError:  # an older revision (--rev) reads in one process only
        PreparedElsewhere = None
    for rep in range(args.plan_repeat if PreparedElsewhere is not None else 0):
        _clear()
        # as ``jounce plan`` does for a long program: read, fitted and noise-merged in a
        # second process, the corners' candidates shared (parsing included)
        dt, staged = _timed(lambda: sum(1 for _ in plan_blocks(
            PreparedElsewhere(path, machine.settings, machine.limits, "smooth",
                              machine.planning()),
            machine.limits, "smooth", prepared=True, **machine.planning())))
        bench.row(name, "parse + plan, two processes (cli.stages)", "blocks/s").values.append(staged / dt)
        bench.log(f"{name}: two-process plan repeat {rep + 1}/{args.plan_repeat}: {staged} blocks in {dt:.2f} s")
        bench.checkpoint()
    moves = [b for b in blocks if b.profile is not None]
    duration = blocks[-1].start + blocks[-1].duration if blocks else 0.0
    info.update(blocks=len(blocks), moves=len(moves), motion_s=duration,
                rows=int(math.ceil(duration / period - 1e-9)) + 1)
    if peers:
        problems = [(b.path.length, b.caps.feed, b.caps.accel, b.caps.jerk) for b in moves]
        del moves
        for rep in range(args.repeat):
            dt, (n, errors, total) = _timed(lambda: ruckig_rest_to_rest(problems))
            bench.row(name, "peer ruckig rest-to-rest (7-seg, per block)", "blocks/s").values.append(n / dt)
            info["ruckig_errors"] = errors
            info["ruckig_rest_to_rest_s"] = total
            bench.log(f"{name}: ruckig repeat {rep + 1}/{args.repeat}: {n} profiles in {dt:.2f} s")
        del problems
    else:
        del moves
    del program, segments
    _clear()

    # -- sample, then sample + write (in process, from the kept blocks)
    out_csv = bench.tmp / f"{name}.csv"
    out_pq = bench.tmp / f"{name}.parquet"
    if args.sample_rows and info["rows"] > args.sample_rows:
        # the leading blocks that cover about sample_rows rows: a rate, not a total
        end = args.sample_rows * period
        blocks = [b for b in blocks if b.start < end]
        info["sampled_blocks"] = len(blocks)
    for rep in range(args.repeat):
        dt, rows = _timed(lambda: sum(len(c) for c in sample_blocks(blocks, period)))
        bench.row(name, "sample only (sample_blocks)", "samples/s").values.append(rows / dt)
        _clear()

        def csv():
            with open(out_csv, "wb") as stream:
                return write_csv(stream, sample_blocks(blocks, period))

        dt, rows = _timed(csv)
        bench.row(name, "sample + write CSV (write_csv)", "samples/s").values.append(rows / dt)
        info["csv_bytes"] = out_csv.stat().st_size
        out_csv.unlink()
        _clear()
        dt, rows = _timed(lambda: write_parquet(out_pq, sample_blocks(blocks, period)))
        bench.row(name, "sample + write Parquet (write_parquet)", "samples/s").values.append(rows / dt)
        info["parquet_bytes"] = out_pq.stat().st_size
        out_pq.unlink()
        _clear()
        bench.log(f"{name}: sample/write repeat {rep + 1}/{args.repeat}: {rows} rows")
        bench.checkpoint()

    # -- write only: the same rows sampled beforehand, so the writer alone sets the rate
    chunks = list(sample_blocks(blocks, period))
    del blocks
    _clear()
    for rep in range(args.repeat):
        def csv_only():
            with open(out_csv, "wb") as stream:
                return write_csv(stream, iter(chunks))

        dt, rows = _timed(csv_only)
        bench.row(name, "write CSV only (pre-sampled chunks)", "rows/s").values.append(rows / dt)
        out_csv.unlink()
        _clear()
        dt, rows = _timed(lambda: write_parquet(out_pq, iter(chunks)))
        bench.row(name, "write Parquet only (pre-sampled chunks)", "rows/s").values.append(rows / dt)
        out_pq.unlink()
        _clear()
        bench.checkpoint()
    chunks.clear()
    _clear()
    return duration


def _bench_e2e(bench: Bench, name: str, path: Path, info: dict, duration: float) -> None:
    """The real command line, timed whole, with its peak memory."""
    args = bench.args
    out_csv = bench.tmp / f"{name}.csv"
    out_pq = bench.tmp / f"{name}.parquet"
    if args.no_e2e:
        return
    formats = [("CSV", out_csv), ("Parquet", out_pq)]
    formats = [f for f in formats if f[0].lower() in args.e2e_formats.lower().split(",")]
    for rep in range(args.e2e_repeat):
        for fmt, out in formats:
            try:
                wall, code, rss, err = run_cli(["plan", str(path), "-o", str(out)],
                                               bench.tmp / "stderr.txt", args.e2e_timeout)
            except TimedOut as stop:
                bound = f"; < {duration / stop.seconds:.3g}x real time" if duration else ""
                bench.row(name, f"end to end {fmt} (jounce plan)", "x real time",
                          note=f"stopped: {stop}{bound}")
                bench.row(name, f"peak RSS {fmt} (jounce plan)", "MB",
                          note=f"{stop.rss_mb:.0f} MB when stopped")
                info[f"e2e_{fmt.lower()}_stopped_s"] = stop.seconds
                info[f"e2e_{fmt.lower()}_rss_at_stop_mb"] = stop.rss_mb
                for leftover in out.parent.glob(f".{out.name}.*.part"):
                    leftover.unlink()
                continue
            if code != 0:
                bench.row(name, f"end to end {fmt} (jounce plan)", "x real time",
                          note=f"exit {code}: {err.strip().splitlines()[-1][:70] if err.strip() else ''}")
                continue
            match = _CYCLE.search(err)
            motion = float(match.group(1)) if match else duration
            bench.row(name, f"end to end {fmt} (jounce plan)", "x real time").values.append(motion / wall)
            bench.row(name, f"end to end {fmt}, wall", "s", higher_is_better=False).values.append(wall)
            bench.row(name, f"peak RSS {fmt} (jounce plan)", "MB", higher_is_better=False).values.append(rss)
            if out.exists():
                out.unlink()
        bench.log(f"{name}: end-to-end repeat {rep + 1}/{args.e2e_repeat}")
        bench.checkpoint()


# ------------------------------------------------------------------------ peers


def peer_parsers() -> dict:
    """Parse a whole file with each installed peer; each returns how many items it made."""
    fns = {}
    try:
        from gcodeparser import parse_gcode_lines

        def gcodeparser_parse(path: Path) -> int:
            with open(path) as handle:
                return sum(1 for _ in parse_gcode_lines(handle.read()))

        fns["gcodeparser"] = gcodeparser_parse
    except ImportError:
        pass
    try:
        from pygcode import Line as PyLine

        def pygcode_parse(path: Path) -> int:
            n = 0
            with open(path) as handle:
                for text in handle:
                    PyLine(text)
                    n += 1
            return n

        fns["pygcode"] = pygcode_parse
    except ImportError:
        pass
    return fns


def ruckig_rest_to_rest(problems: list[tuple[float, float, float, float]]):
    """One time-optimal 7-segment (jerk-limited) rest-to-rest profile per block, from
    Python: ``problems`` holds (length mm, feed mm/s, accel mm/s^2, jerk mm/s^3).
    Returns (profiles computed, calls that did not succeed, sum of their durations s).
    The objects are made once and reused, the cheapest way to call ruckig per block."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    otg = Ruckig(1)
    inp = InputParameter(1)
    traj = Trajectory(1)
    inp.current_position = [0.0]
    inp.current_velocity = [0.0]
    inp.current_acceleration = [0.0]
    inp.target_velocity = [0.0]
    inp.target_acceleration = [0.0]
    ok = (Result.Working, Result.Finished)
    errors = 0
    total = 0.0
    for length, feed, accel, jerk in problems:
        inp.target_position = [length]
        inp.max_velocity = [feed]
        inp.max_acceleration = [accel]
        inp.max_jerk = [jerk]
        if otg.calculate(inp, traj) in ok:
            total += traj.duration
        else:
            errors += 1
    return len(problems), errors, total


# ------------------------------------------------------------------------ profile


def profile_end_to_end(bench: Bench, name: str, path: Path, top: int) -> dict:
    """pyinstrument over what ``jounce plan PATH -o out.csv`` runs (``cli.batch.run_job``),
    in this process; the functions with the most self time and the stages' shares."""
    from pyinstrument import Profiler

    from cli.batch import Job, run_job
    from planner.limits import DEFAULT_MACHINE

    out = bench.tmp / f"{name}.profile.csv"
    job = Job(path, out, "csv", None, DEFAULT_MACHINE)
    _clear()
    profiler = Profiler(interval=0.001)
    profiler.start()
    outcome = run_job(job)
    session = profiler.stop()
    if out.exists():
        out.unlink()
    if not outcome.ok:
        return {"input": name, "error": outcome.error}
    root = session.root_frame()
    total = root.time
    self_time: dict[tuple, float] = {}
    inclusive: dict[tuple, float] = {}

    def walk(frame, stack):
        if frame.is_synthetic:  # pyinstrument's [self] and [await]: counted in the parent
            return
        key = (frame.function, frame.file_path_short or "", frame.line_no or 0)
        self_time[key] = self_time.get(key, 0.0) + frame.total_self_time
        if key not in stack:  # count a recursive function once on each path
            inclusive[key] = inclusive.get(key, 0.0) + frame.time
        for child in frame.children:
            walk(child, stack | {key})

    walk(root, frozenset())
    if bench.args.profile_dir:
        target = Path(bench.args.profile_dir)
        target.mkdir(parents=True, exist_ok=True)
        (target / f"{name}.pyinstrument.txt").write_text(
            profiler.output_text(unicode=False, color=False, show_all=False))
        (target / f"{name}.pyinstrument.html").write_text(profiler.output_html())

    def label(key):
        function, file, line = key
        return f"{function} ({file}:{line})"

    hot = sorted(self_time.items(), key=lambda kv: -kv[1])[:top]
    wanted = ("parse_file", "plan", "sample_blocks", "write_csv", "write_parquet",
              "_sample_pieces", "evaluate", "lookahead", "plan_blocks", "plan_profile", "reach",
              "segment_caps", "junction_feed", "blend_corners", "_worth_blending", "close_run",
              "push", "point", "lines", "_table", "execute")
    stages = sorted(((label(k), v) for k, v in inclusive.items() if k[0] in wanted
                     and ("site-packages" not in k[1]) and v > 0.005 * total),
                    key=lambda kv: -kv[1])
    return {"input": name, "wall_s": total, "motion_s": outcome.duration, "rows": outcome.rows,
            "self": [(label(k), v, v / total) for k, v in hot],
            "inclusive": [(k, v, v / total) for k, v in stages]}


# ------------------------------------------------------------------------ report


def si(x: float) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    for div, suffix in ((1e9, " G"), (1e6, " M"), (1e3, " k")):
        if abs(x) >= div:
            return f"{x / div:.3g}{suffix}"
    return f"{x:.3g}"


def machine_name() -> str:
    model = platform.processor() or "unknown CPU"
    try:
        for text in Path("/proc/cpuinfo").read_text().splitlines():
            if text.startswith("model name"):
                model = text.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()}-core {model}, Python {platform.python_version()}, {platform.system()}"


def table(bench: Bench) -> str:
    a = bench.args
    out = [f"jounce bench: {a.source}; {machine_name()}",
           f"medians (min - max) of n runs: parse {a.repeat}, plan {a.plan_repeat}, "
           f"end to end {a.e2e_repeat}", ""]
    widths = (26, 44, 11, 3, 9, 19)
    head = ("input", "measure", "unit", "n", "median", "min - max")
    out.append("  ".join(h.ljust(w) for h, w in zip(head, widths)).rstrip())
    out.append("  ".join("-" * w for w in widths))
    for r in bench.rows:
        if r.values:
            cells = (r.input, r.measure, r.unit, len(r.values), si(r.median),
                     f"{si(min(r.values))} - {si(max(r.values))}")
        else:
            cells = (r.input, r.measure, r.unit, 0, "-", r.note)
        out.append("  ".join(str(c).ljust(w) for c, w in zip(cells, widths)).rstrip())
    out.append("")
    out.append("inputs:")
    for name, info in bench.info.items():
        parts = [f"{info['lines']} lines"]
        for key, label in (("segments", "segments"), ("blocks", "blocks"), ("rows", "rows at 1 ms")):
            if key in info:
                parts.append(f"{info[key]} {label}")
        if "motion_s" in info:
            parts.append(f"motion {info['motion_s']:.1f} s")
        if "ruckig_rest_to_rest_s" in info:
            parts.append(f"ruckig rest-to-rest would take {info['ruckig_rest_to_rest_s']:.1f} s "
                         f"({info['ruckig_errors']} errors)")
        if "error" in info:
            parts.append(f"not read: {info['error'][:90]}")
        out.append(f"  {name}: " + ", ".join(parts))
    return "\n".join(out)


def ratios(bench: Bench, big: str) -> tuple[str, list[dict]]:
    """jounce / peer ratios and the issue's targets for the big CAM program ``big``."""
    lines = ["", f"targets (issue 7), on {big}:"]
    records = []

    def add(what, value, target, passed, detail=""):
        records.append({"what": what, "value": value, "target": target, "pass": passed})
        verdict = "-" if passed is None else ("PASS" if passed else "FAIL")
        shown = "-" if value is None else (f"{value:.3g}" if abs(value) < 1000 else f"{value:,.0f}")
        lines.append(f"  {what:<52} {shown:>10}   target {target:<14} {verdict:<5} {detail}".rstrip())

    def med(measure, input_name=big):
        r = bench.get(input_name, measure)
        return r.median if r and r.values else None

    def paired(a, b):
        """Ratios of the runs made side by side (repeat by repeat): min - max."""
        ra, rb = bench.get(big, a), bench.get(big, b)
        if not (ra and rb and ra.values and len(ra.values) == len(rb.values)):
            return ""
        each = [x / y for x, y in zip(ra.values, rb.values)]
        return f"paired runs {min(each):.2g} - {max(each):.2g}; "

    parse = med("parse (gcode.parse_file)")
    for peer in ("gcodeparser", "pygcode"):
        other = med(f"peer {peer} parse")
        value = parse / other if parse and other else None
        target = f">= {TARGET_PARSE_VS_GCODEPARSER:g}x" if peer == "gcodeparser" else "(info)"
        passed = None if value is None or peer != "gcodeparser" else value >= TARGET_PARSE_VS_GCODEPARSER
        add(f"parse lines/s, jounce / {peer}", value, target, passed,
            f"({paired('parse (gcode.parse_file)', f'peer {peer} parse')}"
            f"{si(parse)} vs {si(other)} lines/s)" if value else "")
    plan = med("plan (plan_blocks, smooth, lookahead)")
    rk = med("peer ruckig rest-to-rest (7-seg, per block)")
    value = plan / rk if plan and rk else None
    add("plan blocks/s, jounce smooth+lookahead / ruckig", value, f">= {TARGET_PLAN_VS_RUCKIG:g}x",
        None if value is None else value >= TARGET_PLAN_VS_RUCKIG,
        f"({si(plan)} vs {si(rk)} blocks/s)" if value else "")
    rtf_csv = med("end to end CSV (jounce plan)")
    rtf_pq = med("end to end Parquet (jounce plan)")
    add("end to end, CSV at 1 kHz (motion / wall)", rtf_csv, f">= {TARGET_RTF_CSV:g}x",
        None if rtf_csv is None else rtf_csv >= TARGET_RTF_CSV)
    add("end to end, Parquet (motion / wall)", rtf_pq, "> CSV",
        None if rtf_pq is None or rtf_csv is None else rtf_pq > rtf_csv,
        f"({rtf_pq / rtf_csv:.2f}x the CSV rate)" if rtf_pq and rtf_csv else "")
    peak = bench.get(big, "peak RSS CSV (jounce plan)")
    peak_pq = bench.get(big, "peak RSS Parquet (jounce plan)")
    worst = max((peak.values if peak else []) + (peak_pq.values if peak_pq else []), default=None)
    add("peak RSS of jounce plan, MB (worst of CSV/Parquet)", worst, f"< {TARGET_PEAK_MB:g} MB",
        None if worst is None else worst < TARGET_PEAK_MB)
    return "\n".join(lines), records


def profile_report(results: list[dict]) -> str:
    out = []
    for res in results:
        if "error" in res:
            out.append(f"\nprofile of {res['input']}: failed: {res['error']}")
            continue
        out.append(f"\nprofile of the end-to-end run on {res['input']} (pyinstrument, "
                   f"{res['wall_s']:.1f} s wall, {res['rows']} rows, "
                   f"{res['motion_s'] / res['wall_s']:.0f}x real time under the profiler)")
        out.append("  self time (top functions):")
        for label, t, share in res["self"]:
            out.append(f"    {share * 100:5.1f} %  {t:7.2f} s  {label}")
        out.append("  inclusive time (stages):")
        for label, t, share in res["inclusive"]:
            out.append(f"    {share * 100:5.1f} %  {t:7.2f} s  {label}")
    return "\n".join(out)


def report_from_json(path: Path) -> str:
    """The table, targets and profiles of a ``--json`` file (also of an interrupted run)."""
    data = json.loads(path.read_text())
    args = argparse.Namespace(repeat=data["repeat"], plan_repeat=data["plan_repeat"],
                              e2e_repeat=data["e2e_repeat"], source=data.get("source", ""),
                              quiet=True, json=None)
    bench = Bench(args, path.parent)
    bench.info = data["inputs"]
    for r in data["rows"]:
        bench.rows.append(Row(r["input"], r["measure"], r["unit"], r["values"], r["note"]))
    text = table(bench).replace(machine_name(), data["machine"])
    cam = [name for name in bench.info if name.startswith("cam-")]
    if cam:
        text += "\n" + ratios(bench, cam[0])[0]
    if data.get("profiles"):
        text += "\n" + profile_report(data["profiles"])
    return text


# ------------------------------------------------------------------------ main


def _git(*words: str) -> str:
    return subprocess.run(["git", "-C", str(REPO), *words], capture_output=True, text=True,
                          check=True).stdout.strip()


def use_source(args: argparse.Namespace, tmp: Path) -> str:
    """Put the sources to measure first on the import path (here and for the command
    line's subprocess); returns what is measured, for the table's heading."""
    src = args.src
    if args.rev:
        rev = _git("rev-parse", "--short", args.rev)
        src = tmp / "src"
        src.mkdir()
        archive = subprocess.run(["git", "-C", str(REPO), "archive", rev], capture_output=True,
                                 check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
        label = f"commit {rev}"
    elif src is not None:
        label = f"sources in {src}"
    else:
        try:
            rev = _git("rev-parse", "--short", "HEAD")
            dirty = _git("status", "--porcelain", "--untracked-files=no", "--", "gcode", "planner", "cli")
            label = f"working tree at {rev}" + (" (with uncommitted changes)" if dirty else "")
        except (OSError, subprocess.CalledProcessError):
            label = "installed package"
        _byte_compile(REPO)
        return label
    src = Path(src).resolve()
    if args.rev:
        _build_kernel(src)
    _byte_compile(src)
    sys.path.insert(0, str(src))
    os.environ["PYTHONPATH"] = os.pathsep.join([str(src)] + [p for p in
                                                 os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])
    return label


def _byte_compile(src: Path) -> None:
    """Byte-compile the packages in ``src``, as ``pip install`` does: every jounce process
    (the reading and writing ones too) would otherwise compile them at start where
    PYTHONDONTWRITEBYTECODE is set, about 0.25 s each."""
    import compileall

    for package in ("cli", "gcode", "planner"):
        if (src / package).is_dir():
            compileall.compile_dir(src / package, quiet=1)


def kernel_name() -> str:
    """Whether the jounce measured plans with its compiled kernel ("compiled") or with
    numpy alone ("numpy"); "no" for a jounce from before the kernel."""
    try:
        from planner.kernel import name
    except ImportError:
        return "no"
    return name()


def _build_kernel(src: Path) -> None:
    """Build the compiled extensions that ``src/pyproject.toml`` names
    (``[tool.setuptools] ext-modules``) in place, with their flags, as ``pip install``
    builds them; one that does not build is left out (jounce then plans with numpy alone,
    which the table's heading says)."""
    import sysconfig
    import tomllib

    project = src / "pyproject.toml"
    if not project.is_file():
        return
    modules = tomllib.loads(project.read_text()).get("tool", {}).get("setuptools", {}) \
        .get("ext-modules", [])
    cc = (sysconfig.get_config_var("CC") or "cc").split()
    for module in modules:
        target = src / (module["name"].replace(".", "/") + sysconfig.get_config_var("EXT_SUFFIX"))
        command = [*cc, "-shared", "-fPIC", *module.get("extra-compile-args", []),
                   "-I" + sysconfig.get_paths()["include"],
                   *(str(src / s) for s in module["sources"]), "-o", str(target), "-lm"]
        subprocess.run(command, check=False, capture_output=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lines", type=int, default=1_000_000,
                        help="lines of the CAM-like G1 program (default 1,000,000)")
    parser.add_argument("--arcs", type=int, default=100_000, help="arcs in the arc program")
    parser.add_argument("--nurbs-repeat", type=int, default=100,
                        help="times the butterfly NURBS is repeated")
    parser.add_argument("--repeat", type=int, default=3, help="timings per measure (medians)")
    parser.add_argument("--plan-repeat", type=int, help="timings of the planner (default --repeat)")
    parser.add_argument("--e2e-repeat", type=int, help="command-line runs per format (default --repeat)")
    parser.add_argument("--e2e-timeout", type=float,
                        help="stop a command-line run after this many seconds (reported with "
                        "the peak RSS it had reached and a bound on its real-time factor)")
    parser.add_argument("--motion", type=float,
                        help="motion duration (s) to bound the real-time factor by when "
                        "planning is skipped (--plan-repeat 0), from an earlier run")
    parser.add_argument("--e2e-formats", default="csv,parquet", help="csv, parquet or both")
    parser.add_argument("--sample-rows", type=int, default=2_000_000,
                        help="sample and write in process only the leading blocks covering about "
                        "this many rows (a rate: default 2,000,000; 0 for every block)")
    parser.add_argument("--rev", help="measure this git revision of the repository (exported "
                        "with git archive into the temporary directory) instead of the installed "
                        "package")
    parser.add_argument("--src", type=Path, help="measure the jounce sources in this directory")
    parser.add_argument("--inputs", default="cam,arcs,nurbs,corpus",
                        help="comma-separated subset of cam, arcs, nurbs, corpus")
    parser.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS,
                        help="the shared corpus directory (rows skipped if absent)")
    parser.add_argument("--no-peers", action="store_true", help="skip gcodeparser, pygcode, ruckig")
    parser.add_argument("--no-e2e", action="store_true", help="skip the command-line runs")
    parser.add_argument("--profile", action="store_true",
                        help="also profile the end-to-end run on tiger.nc and the CAM program")
    parser.add_argument("--profile-only", action="store_true", help="only the profiles")
    parser.add_argument("--profile-dir", help="keep pyinstrument's text and HTML reports here")
    parser.add_argument("--top", type=int, default=12, help="functions listed per profile")
    parser.add_argument("--json", help="also write every value to this JSON file")
    parser.add_argument("--tmp", help="directory for the generated files (default: a new "
                        "temporary directory, removed at the end)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    parser.add_argument("--report", nargs="+", metavar="JSON",
                        help="print the table again from files written by --json, and stop")
    args = parser.parse_args(argv)
    if args.report:
        for path in args.report:
            print(report_from_json(Path(path)), flush=True)
        return 0
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    args.plan_repeat = args.repeat if args.plan_repeat is None else args.plan_repeat
    args.e2e_repeat = args.e2e_repeat or args.repeat
    wanted = {s.strip() for s in args.inputs.split(",") if s.strip()}
    tmp = Path(tempfile.mkdtemp(prefix="jounce-bench-", dir=args.tmp))
    bench = Bench(args, tmp)
    cam_name = f"cam-{si(args.lines).replace(' ', '')}-lines"
    try:
        args.source = use_source(args, tmp)
        args.source += f" ({kernel_name()} kernel)"
        bench.log(f"measuring {args.source}")
        cam = tmp / "cam.ngc"
        if "cam" in wanted or args.profile or args.profile_only:
            bench.log(f"writing {args.lines} CAM lines")
            write_cam_program(cam, args.lines)
        results = []
        if not args.profile_only:
            if "cam" in wanted:
                bench_jounce(bench, cam_name, cam, peers=not args.no_peers)
            if "arcs" in wanted:
                arcs = tmp / "arcs.ngc"
                write_arc_program(arcs, args.arcs)
                bench_jounce(bench, f"arcs-{si(args.arcs).replace(' ', '')}", arcs, peers=False)
            if "nurbs" in wanted:
                nurbs = tmp / "nurbs.ngc"
                if write_nurbs_program(nurbs, args.nurbs_repeat):
                    bench_jounce(bench, f"butterfly-nurbs-x{args.nurbs_repeat}", nurbs, peers=False)
                else:
                    bench.row(f"butterfly-nurbs-x{args.nurbs_repeat}", "parse", "lines/s",
                              note=f"{NURBS_PROGRAM} absent")
            if "corpus" in wanted:
                for name, rel in CORPUS_PROGRAMS.items():
                    path = args.corpus / rel
                    if path.is_file():  # the peers on tiger.nc, the largest CAM program
                        bench_jounce(bench, name, path,
                                     peers=not args.no_peers and name == "tiger.nc")
                    else:
                        bench.row(name, "parse", "lines/s", note="corpus file absent")
            report = table(bench)
            text, records = ratios(bench, cam_name) if "cam" in wanted else ("", [])
            print(report + "\n" + text, flush=True)
        else:
            records = []
        if args.profile or args.profile_only:
            tiger = args.corpus / CORPUS_PROGRAMS["tiger.nc"]
            for name, path in (("tiger.nc", tiger), (cam_name, cam)):
                if path.is_file():
                    bench.log(f"profiling {name}")
                    results.append(profile_end_to_end(bench, name, path, args.top))
            print(profile_report(results), flush=True)
        bench.checkpoint(records, results)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
