"""A long program's reading and first planning stages in a second process (``cli.stages``):
the same plan, bit for bit, as in one process; the reader's errors and warnings as they
are in one process; nothing left running after an error or an interrupt."""

from __future__ import annotations

import math
import multiprocessing
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import cli.stages as stages
import gcode
from cli.main import EXIT_PROGRAM, jounce
from planner.blend import LATER, _Candidate
from planner.limits import Limits, Machine
from planner.lookahead import lookahead, prepare
from planner.trajectory import plan_blocks
from test_csv_process import default_sigint, descendants, interrupt

CORPUS = Path(__file__).resolve().parents[2] / "shared" / "corpus"
SAMPLES = Path(__file__).resolve().parents[1] / "samples"
EXE = Path(sys.executable).with_name("jounce")


def _cam_program(path: Path, lines: int = 3000, tail: str = "M2\n") -> Path:
    """Short CAM-like lines, 0.05-0.5 mm, turning a few degrees at random at every end
    (some merged, some fitted to arcs, the rest blended), with a sharp corner now and
    then."""
    import math
    import random

    rng = random.Random(5)
    out = ["G21 G90 G64 P0.01", "G1 X0 Y0 F1200"]
    x = y = heading = 0.0
    for i in range(lines):
        heading += math.radians(rng.gauss(2.0, 3.0) if i % 97 else 80.0)
        step = 0.05 * 10.0 ** rng.random()
        x, y = x + step * math.cos(heading), y + step * math.sin(heading)
        out.append(f"G1 X{x:.4f} Y{y:.4f}")
    path.write_text("\n".join(out) + "\n" + tail)
    return path


def _fingerprint(blocks) -> list[tuple]:
    return [(b.start.hex(), b.duration.hex(), b.v0.hex(), b.v1.hex(), len(b.segments),
             b.line) for b in blocks]


def _programs(tmp_path: Path, corpus: bool = False) -> list[Path]:
    found = [_cam_program(tmp_path / "cam.ngc"), SAMPLES / "part.ngc"]
    found += sorted(SAMPLES.glob("*.ngc"))[:6]
    if corpus:
        found += sorted(CORPUS.rglob("3D_Chips.ngc"))[:1]
    return list(dict.fromkeys(found))


def _alternate():
    state = [False]

    def now() -> bool:
        state[0] = not state[0]
        return state[0]

    return now


@pytest.mark.parametrize("policy", ["all ahead", "none ahead", "every other"])
def test_prepare_then_lookahead_is_the_lookahead(tmp_path, policy):
    """Whichever corners' candidates ``prepare`` finds ahead (the rest are found by the
    lookahead itself), and across a pickle of what it made, the plan is the same."""
    machine = Machine()
    now = {"all ahead": None, "none ahead": lambda: False, "every other": _alternate()}[policy]
    for program in _programs(tmp_path, corpus=True):
        segments = list(gcode.parse_file(program).segments)
        args = (machine.limits, "smooth", machine.period)
        whole = list(lookahead(iter(segments), *args))
        items = pickle.loads(pickle.dumps(list(prepare(iter(segments), *args, now=now))))
        staged = list(lookahead(iter(items), *args, prepared=True))
        assert [(u.length, v0, v1) for u, v0, v1 in staged] == \
            [(u.length, v0, v1) for u, v0, v1 in whole], program.name
        if program.name == "cam.ngc":
            marks = [c for _, _, c in items if c is LATER or isinstance(c, _Candidate)]
            assert len(marks) > 100
            later = sum(c is LATER for c in marks)
            assert later == {"all ahead": 0, "none ahead": len(marks)}.get(policy, later)
            assert 0 < later < len(marks) or policy != "every other"


def test_an_arc_keeps_its_caps_across_a_pickle(monkeypatch):
    """The caps an arc keeps (``KeptCaps``) are kept for limits equal to those they were
    made for, so a fitted arc made in the second process does not compute them again."""
    import planner.caps
    from planner.arcfit import ArcFit

    machine = Machine()
    arc = ArcFit(start=np.array([1.0, 0.0, 0.0]), end=np.array([0.0, 1.0, 0.0]),
                 center=np.array([0.0, 0.0, 0.0]), sweep=math.pi / 2, plane=17, feed=20.0,
                 line=3)
    caps = arc.caps(machine.limits)
    copy = pickle.loads(pickle.dumps((arc, machine.limits)))

    def never(*args):
        raise AssertionError("segment_caps asked again")

    monkeypatch.setattr(planner.caps, "segment_caps", never)
    assert copy[0].caps(machine.limits) == caps  # equal limits, another object
    assert copy[0].caps(copy[1]) == caps
    assert Limits(accel=500.0) != machine.limits
    with pytest.raises(AssertionError, match="asked again"):
        copy[0].caps(Limits(accel=500.0))


def test_the_plan_from_the_second_process_is_the_plan_of_one_process(tmp_path):
    machine = Machine()
    for program in _programs(tmp_path):
        with gcode.open_program(program) as reader:
            here = _fingerprint(plan_blocks(reader.segments(), machine.limits,
                                            machine.profile, **machine.planning()))
        elsewhere = stages.PreparedElsewhere(program, machine.settings, machine.limits,
                                             machine.profile, machine.planning())
        there = _fingerprint(plan_blocks(elsewhere, machine.limits, machine.profile,
                                         prepared=True, **machine.planning()))
        assert there == here, program.name
        if program.name == "cam.ngc":
            assert len(here) > 200
    assert [p for p in multiprocessing.active_children() if p.name == "jounce-reader"] == []


def test_only_a_long_program_is_read_elsewhere(tmp_path):
    machine = Machine()
    short = _cam_program(tmp_path / "short.ngc", lines=100)
    long = _cam_program(tmp_path / "long.ngc", lines=14_000)
    assert short.stat().st_size < stages.ELSEWHERE_BYTES <= long.stat().st_size
    args = (machine.settings, machine.limits, machine.profile, machine.planning())
    assert stages.prepared_elsewhere(short, *args) is None
    assert stages.prepared_elsewhere(tmp_path / "missing.ngc", *args) is None
    far = stages.prepared_elsewhere(long, *args)
    assert isinstance(far, stages.PreparedElsewhere)
    far.close()
    assert not far._process.is_alive()


def _run(args, monkeypatch, elsewhere: bool):
    monkeypatch.setattr(stages, "ELSEWHERE_BYTES", 0 if elsewhere else 1 << 60)
    return CliRunner().invoke(jounce, list(map(str, args)), catch_exceptions=False)


@pytest.mark.parametrize("bad, code", [("G1 X1 W3", "E202"), ("G1 X[1+]", "E1")])
def test_an_error_late_in_the_program_reads_as_in_one_process(tmp_path, monkeypatch, bad, code):
    program = _cam_program(tmp_path / "bad.ngc", lines=2000, tail=bad + "\nM2\n")
    target = tmp_path / "bad.csv"
    runs = [_run(["plan", program, "-q", "-o", target], monkeypatch, far) for far in (False, True)]
    for run in runs:
        assert run.exit_code == EXIT_PROGRAM
        assert "bad.ngc:2003:" in run.output and f"error[{code}" in run.output
        assert "^" in run.output and "Traceback" not in run.output
    assert runs[0].output == runs[1].output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.ngc"]  # nothing half-written


def test_the_readers_warnings_come_back_from_the_second_process(tmp_path, monkeypatch):
    program = _cam_program(tmp_path / "open.ngc", lines=500, tail="")  # no M2: W103
    runs = [_run(["plan", program, "-o", tmp_path / "open.csv"], monkeypatch, far)
            for far in (False, True)]
    for run in runs:
        assert run.exit_code == 0
        assert "W103" in run.output
    assert runs[0].output == runs[1].output


def test_a_reading_process_that_dies_is_reported(tmp_path):
    machine = Machine()
    program = _cam_program(tmp_path / "long.ngc", lines=60_000)
    far = stages.PreparedElsewhere(program, machine.settings, machine.limits, machine.profile,
                                   machine.planning())
    items = iter(far)
    next(items)
    far._process.kill()
    with pytest.raises(RuntimeError, match="reading process ended with exit code -9"):
        for _ in items:
            pass
    assert not far._process.is_alive()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_while_both_processes_run_leaves_no_file_and_no_process(tmp_path, sig):
    if not EXE.exists():
        pytest.skip("console script not installed next to the interpreter")
    # 30,000 slow exact-stop moves: a program read elsewhere, and a file written elsewhere
    program = tmp_path / "slow.ngc"
    program.write_text("G21 G61 F60\n" + "".join(f"G1 X{i % 2} Y{(i // 2) % 2}\n"
                                                  for i in range(1, 30_000)) + "M2\n")
    assert program.stat().st_size >= stages.ELSEWHERE_BYTES
    proc = subprocess.Popen([str(EXE), "plan", str(program), "-q", "-o", str(tmp_path / "s.csv")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=default_sigint)
    deadline = time.monotonic() + 60
    children: list[str] = []
    while time.monotonic() < deadline and proc.poll() is None:
        # the forkserver, the reader and the CSV writer
        children = descendants(proc.pid)
        if len(children) >= 3:
            break
        time.sleep(0.05)
    interrupt(proc, sig, children, 3, tmp_path, ["slow.ngc"])
