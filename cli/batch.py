"""Running ``jounce plan`` on one program or many: jobs, worker processes, progress.

What lives here: ``Job`` (one program and where its outputs go), ``run_job`` (plan,
sample, write; never raises for a bad program, it returns an ``Outcome``), ``run_jobs``
(all jobs, in this process or in N worker processes, with a progress bar), and the
``Progress`` bar itself. What does not: option parsing, finding programs, or the summary
table (``plan``).

Interrupts: the main process turns SIGTERM into ``KeyboardInterrupt`` (``cli.main``). On
an interrupt ``run_jobs`` terminates its workers (each turns SIGTERM into
``KeyboardInterrupt`` too, so ``atomic_output`` removes its temporary files), waits for
them, removes any temporary file a worker could not, and re-raises. Workers ignore SIGINT:
Ctrl-C reaches the whole process group, and the main process decides what happens.
"""

from __future__ import annotations

import contextlib
import io
import multiprocessing
import os
import queue
import signal
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from planner.limits import Machine

from .errors import EXIT_INTERRUPTED, EXIT_IO, EXIT_PROGRAM, Failure
from .output import (HAND_OVER_CHUNKS, atomic_output, partial_files, write_csv,
                     write_csv_file, write_parquet_file)
from .process import collect_rarely
from .stages import prepared_elsewhere


@dataclass
class Job:
    """One program to plan. ``output`` None means stdout (CSV only)."""

    program: Path
    output: Path | None
    fmt: str
    rrd: Path | None
    machine: Machine
    debug: bool = False
    make_parents: bool = False  # create the outputs' directories (batch --out-dir)

    def targets(self) -> list[Path]:
        return [p for p in (self.output, self.rrd) if p is not None]


@dataclass
class Outcome:
    """What became of one job. ``code`` is the exit code it would have alone (0 on success)."""

    program: str
    ok: bool = False
    code: int = 0
    blocks: int = 0
    moves: int = 0
    duration: float = 0.0
    peak_feed: float = 0.0
    rows: int = 0
    warnings: list = field(default_factory=list)
    diagnostics: list = field(default_factory=list)
    error: str = ""
    outputs: list[str] = field(default_factory=list)


def _count_lines(path: Path) -> int:
    """Number of lines of ``path`` (for the progress bar; about 20 ms for 25 MB)."""
    lines = 0
    with open(path, "rb") as handle:
        while chunk := handle.read(1 << 20):
            lines += chunk.count(b"\n")
    return max(lines, 1)


def _rotary_start(machine: Machine):
    """Where the rotary axes are when a program starts (degrees, (3,))."""
    import numpy as np

    start = machine.settings.start
    return np.array(start[3:6] if len(start) == 6 else (0.0, 0.0, 0.0), dtype=float)


def run_job(job: Job, progress: Callable[[int, int], None] | None = None) -> Outcome:
    """Plan ``job.program`` and write its outputs; failures come back in the ``Outcome``.

    ``progress(line, lines)`` (the source line being sampled, of the file's lines) is
    called once per sampled chunk.
    """
    import gcode
    from planner.samples import Samples
    from planner.trajectory import Summary, plan_blocks, sample_blocks

    outcome = Outcome(str(job.program))
    machine = job.machine
    try:
        try:
            reader = gcode.open_program(job.program, machine.settings)
            # their columns go in the header, before the program runs
            rotary = gcode.rotary_axes(job.program,
                                       search_path=machine.settings.subroutine_path,
                                       extruder=machine.extruder)
        except OSError as error:
            raise Failure(f"cannot read {job.program}: {error.strerror or error}", EXIT_IO) from error
        # The program streams: read, planned and sampled a piece at a time, so memory does
        # not grow with its length. Its cycle time is known only at the end, so the
        # progress bar follows the source line being sampled.
        summary = Summary()
        # A long program is read (and its first planning stages run) in a second process
        # beside a lone job: ``cli.stages``.
        elsewhere = None if _IN_JOB else prepared_elsewhere(
            job.program, machine.settings, machine.limits, machine.profile, machine.planning())
        if elsewhere is not None:
            blocks = plan_blocks(elsewhere, machine.limits, machine.profile, prepared=True,
                                 **machine.planning())
        else:
            blocks = plan_blocks(reader.segments(), machine.limits, machine.profile,
                                 **machine.planning())
        keep = [] if job.rrd is not None else None
        total_lines = _count_lines(job.program) if progress is not None else 0

        # A file's rows are made by its writer process where they can be (the main
        # process packs what the sampler reads of the blocks: ``PackedSamples``).
        packed = keep is None and job.output is not None and not _IN_JOB

        def chunks():
            turns = any(c in rotary for c in "abc")
            for chunk in sample_blocks(blocks, machine.period, summary=summary,
                                       rotary=_rotary_start(machine) if turns else None,
                                       extrude=0.0 if "e" in rotary else None, packed=packed):
                if keep is not None:
                    keep.append(chunk)
                if progress is not None:
                    progress(chunk.last_line, total_lines)
                yield chunk

        try:
            if job.make_parents:
                for target in job.targets():
                    target.parent.mkdir(parents=True, exist_ok=True)
            with contextlib.ExitStack() as stack:
                if job.output is None:
                    outcome.rows = write_csv(sys.stdout.buffer, chunks(), rotary)
                    sys.stdout.buffer.flush()
                else:
                    tmp = stack.enter_context(atomic_output(job.output))
                    # a second process writes a long file, beside a lone job
                    if job.fmt == "parquet":
                        outcome.rows = write_parquet_file(tmp, chunks(), rotary,
                                                          None if _IN_JOB else HAND_OVER_CHUNKS)
                    else:
                        outcome.rows = write_csv_file(tmp, chunks(), rotary,
                                                      None if _IN_JOB else HAND_OVER_CHUNKS)
                    outcome.outputs.append(str(job.output))
                if job.rrd is not None:
                    from .rerun_log import write_recording

                    tmp_rrd = stack.enter_context(atomic_output(job.rrd))
                    write_recording(tmp_rrd, Samples.concat(keep), name=job.program.name,
                                    rotary=rotary,
                                    limits={"feed": machine.limits.feed, "accel": machine.limits.accel,
                                            "jerk": machine.limits.jerk, "snap": machine.limits.snap})
                    outcome.outputs.append(str(job.rrd))
        except gcode.GCodeError as error:
            raise Failure("", EXIT_PROGRAM, error.diagnostics) from error
        except BrokenPipeError:
            raise  # stdout's reader went away: the command ends quietly
        except OSError as error:
            raise Failure(f"cannot write output: {error.strerror or error}", EXIT_IO) from error
        finally:
            if elsewhere is not None:
                elsewhere.close()
        outcome.warnings = list(elsewhere.warnings if elsewhere is not None else reader.warnings)
        outcome.blocks, outcome.moves = summary.blocks, summary.moves
        outcome.duration, outcome.peak_feed = summary.duration, summary.peak_feed
        outcome.ok = True
    except Failure as failure:
        outcome.code, outcome.error, outcome.diagnostics = failure.code, str(failure), failure.diagnostics
    except (KeyboardInterrupt, SystemExit, BrokenPipeError):
        raise
    except Exception as error:  # a bug or an unplannable program: report it, go on
        outcome.code = EXIT_PROGRAM
        outcome.error = f"cannot plan {job.program}: {type(error).__name__}: {error}"
        if job.debug:
            outcome.error += "\n" + traceback.format_exc()
    return outcome


# ---------------------------------------------------------------------------- progress


class Progress:
    """A one-line progress bar on ``stream``, drawn only when it is a terminal.

    Redrawn at most ``rate_hz`` times a second, so calling ``update`` per chunk costs
    nothing. ``message`` prints a line above the bar.
    """

    def __init__(self, total_jobs: int, stream=None, enabled: bool | None = None, rate_hz: float = 10.0):
        self.stream = stream or sys.stderr
        isatty = getattr(self.stream, "isatty", lambda: False)()
        self.enabled = isatty if enabled is None else enabled
        self.total = total_jobs
        self.finished = 0
        self.current: dict[int, tuple[str, float]] = {}  # job index -> (name, fraction)
        self._interval = 1.0 / rate_hz
        self._last = 0.0
        self._drawn = False

    def _width(self) -> int:
        try:
            columns = os.get_terminal_size(self.stream.fileno()).columns
        except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
            columns = 0
        return columns if columns > 20 else 80  # a pseudo-terminal may report 0

    def _line(self) -> str:
        fraction = (self.finished + sum(f for _, f in self.current.values())) / max(self.total, 1)
        bar_width = 24
        filled = int(round(fraction * bar_width))
        names = ", ".join(f"{name} {f * 100:3.0f}%" for name, f in list(self.current.values())[:3])
        text = f"[{'#' * filled}{'.' * (bar_width - filled)}] {self.finished}/{self.total}"
        if names:
            text += f"  {names}"
        return text[: self._width() - 1]

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < self._interval:
            return
        self._last = now
        self.stream.write("\r\x1b[2K" + self._line())
        self.stream.flush()
        self._drawn = True

    def clear(self) -> None:
        if self.enabled and self._drawn:
            self.stream.write("\r\x1b[2K")
            self.stream.flush()
            self._drawn = False

    def start(self, index: int, name: str) -> None:
        self.current[index] = (name, 0.0)
        self._draw(force=True)

    def update(self, index: int, done: int, total: int) -> None:
        name = self.current.get(index, ("", 0.0))[0]
        self.current[index] = (name, min(done / max(total, 1), 1.0))
        self._draw()

    def finish(self, index: int) -> None:
        self.current.pop(index, None)
        self.finished += 1
        self._draw(force=True)

    def message(self, text: str) -> None:
        self.clear()
        self.stream.write(text)
        self.stream.flush()
        self._draw(force=True)


# ---------------------------------------------------------------------------- running


_IN_JOB = False  # in a worker process: whether a job is running (its files need cleaning)
_INTERRUPTED = False  # in a worker process: whether SIGTERM came during a job


def _raise_interrupt(signum, frame):
    """SIGTERM in a worker: unwind a running job (its temporary files are removed on the
    way out); between jobs, or while the process winds down, leave at once and quietly."""
    global _INTERRUPTED
    if _IN_JOB:
        _INTERRUPTED = True
        raise KeyboardInterrupt
    os._exit(EXIT_INTERRUPTED)


def _worker(tasks, results) -> None:
    """Worker process: run jobs from ``tasks`` until ``None``; report to ``results``."""
    global _IN_JOB
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    # the forkserver may have been started while the main process held signals back
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
    collect_rarely()
    try:
        while True:
            task = tasks.get()
            if task is None:
                return
            index, job = task
            results.put(("start", index, os.getpid()))
            last = [0.0]

            def progress(done, total, index=index):
                now = time.monotonic()
                if now - last[0] >= 0.1 or done >= total:
                    last[0] = now
                    results.put(("progress", index, done, total))

            _IN_JOB = True
            try:
                outcome = run_job(job, progress)
            finally:
                _IN_JOB = False
            results.put(("done", index, outcome))
    except KeyboardInterrupt:
        return
    except BaseException:
        # the interrupt raised inside code that wraps what it catches (a class body
        # importing, whose __set_name__ turns it into a RuntimeError): as quiet
        if _INTERRUPTED:
            return
        raise


def _sweep(jobs: list[Job], indices) -> None:
    for i in indices:
        for target in jobs[i].targets():
            for leftover in partial_files(target):
                with contextlib.suppress(OSError):
                    leftover.unlink()


def run_jobs(jobs: list[Job], workers: int, progress: Progress,
             report: Callable[[int, Outcome], None]) -> list[Outcome]:
    """Run every job, ``workers`` at a time; ``report(index, outcome)`` as each finishes.

    Returns the outcomes in job order. On ``KeyboardInterrupt`` (Ctrl-C, SIGTERM) no
    temporary file is left behind and the interrupt propagates.
    """
    outcomes: list[Outcome | None] = [None] * len(jobs)
    if workers <= 1 or len(jobs) <= 1:
        for i, job in enumerate(jobs):
            progress.start(i, job.program.name)
            outcomes[i] = run_job(job, lambda done, total, i=i: progress.update(i, done, total))
            progress.finish(i)
            report(i, outcomes[i])
        return outcomes

    context = multiprocessing.get_context("forkserver")
    tasks, results = context.Queue(), context.Queue()
    for item in enumerate(jobs):
        tasks.put(item)
    processes = [context.Process(target=_worker, args=(tasks, results), daemon=True)
                 for _ in range(min(workers, len(jobs)))]
    for _ in processes:
        tasks.put(None)
    running: dict[int, int] = {}  # job index -> worker pid
    started: list = []
    try:
        # an interrupt is held back while the workers start, so that none is left unknown
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        try:
            for p in processes:
                p.start()
                started.append(p)
        finally:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
        remaining = len(jobs)
        while remaining:
            try:
                message = results.get(timeout=0.2)
            except queue.Empty:
                dead = {p.pid for p in processes if not p.is_alive() and p.exitcode not in (0, None)}
                for index, pid in list(running.items()):
                    if pid in dead:  # a worker died (killed, out of memory) mid-job
                        running.pop(index)
                        outcomes[index] = Outcome(str(jobs[index].program), code=EXIT_PROGRAM,
                                                  error=f"{jobs[index].program}: worker process died")
                        _sweep(jobs, [index])
                        progress.finish(index)
                        report(index, outcomes[index])
                        remaining -= 1
                if not any(p.is_alive() for p in processes) and remaining:
                    for index, job in enumerate(jobs):
                        if outcomes[index] is None:
                            outcomes[index] = Outcome(str(job.program), code=EXIT_PROGRAM,
                                                      error=f"{job.program}: not run (workers died)")
                            report(index, outcomes[index])
                    break
                continue
            kind, index = message[0], message[1]
            if kind == "start":
                running[index] = message[2]
                progress.start(index, jobs[index].program.name)
            elif kind == "progress":
                progress.update(index, message[2], message[3])
            elif kind == "done" and outcomes[index] is None:
                running.pop(index, None)
                outcomes[index] = message[2]
                progress.finish(index)
                report(index, outcomes[index])
                remaining -= 1
        for p in processes:
            p.join()
    except BaseException:
        for p in started:
            if p.is_alive():
                p.terminate()
        deadline = time.monotonic() + 5.0
        for p in started:
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join()
        _sweep(jobs, [i for i in range(len(jobs)) if outcomes[i] is None])
        raise
    finally:
        tasks.close()
        results.close()
    return outcomes
