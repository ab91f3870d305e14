"""Parquet writer settings side by side: rows/s and bytes per row (issue 7).

What lives here: one measurement of pyarrow's ``ParquetWriter`` options (codec and level,
dictionary encoding, statistics, BYTE_STREAM_SPLIT for the float columns) on the setpoints
of ``run.py``'s CAM program, sampled once and kept in memory, each setting writing the
same chunks the way ``cli.output.write_parquet`` does (one row group per chunk), the
settings interleaved over the repeats. What does not: the choice itself
(``cli.output.write_parquet``), or anything the package imports.

    python bench/parquet_settings.py --lines 10000 --repeat 3
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

FLOATS = ["t", "x", "y", "z", "feed", "accel", "jerk", "snap"]
SETTINGS = {
    "zstd, dictionary (before)": dict(compression="zstd"),
    "zstd-1, no float dictionary": dict(compression="zstd", compression_level=1, use_dictionary=["line"]),
    "zstd-1, no dictionary, no statistics": dict(compression="zstd", compression_level=1,
                                                 use_dictionary=["line"], write_statistics=False),
    "zstd-1, byte_stream_split (chosen)": dict(compression="zstd", compression_level=1,
                                               use_dictionary=["line"], use_byte_stream_split=FLOATS),
    "zstd-3, byte_stream_split": dict(compression="zstd", compression_level=3,
                                      use_dictionary=["line"], use_byte_stream_split=FLOATS),
    "lz4, no float dictionary": dict(compression="lz4", use_dictionary=["line"]),
    "lz4, byte_stream_split": dict(compression="lz4", use_dictionary=["line"],
                                   use_byte_stream_split=FLOATS),
    "snappy, no float dictionary": dict(compression="snappy", use_dictionary=["line"]),
    "uncompressed, no float dictionary": dict(compression="none", use_dictionary=["line"]),
}


def main() -> int:
    import pyarrow.parquet as pq

    import gcode
    from cli.output import _raw_table
    from planner.limits import DEFAULT_MACHINE
    from planner.trajectory import plan_blocks, sample_blocks
    from run import write_cam_program

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    machine = DEFAULT_MACHINE
    with tempfile.TemporaryDirectory() as tmp:
        program = Path(tmp) / "cam.ngc"
        write_cam_program(program, args.lines)
        blocks = plan_blocks(gcode.parse_file(program).segments, machine.limits, "smooth",
                             period=machine.period)
        chunks = list(sample_blocks(blocks, machine.period))
        rows = sum(len(c) for c in chunks)
        whole_x = np.concatenate([c.position[:, 0] for c in chunks])
        target = Path(tmp) / "out.parquet"
        results: dict[str, list] = {name: [] for name in SETTINGS}
        for _ in range(args.repeat):
            for name, options in SETTINGS.items():
                wall, cpu = time.perf_counter(), time.process_time()
                writer = None
                for chunk in chunks:
                    table = _raw_table(chunk)
                    if writer is None:
                        writer = pq.ParquetWriter(str(target), table.schema, **options)
                    writer.write_table(table)
                writer.close()
                results[name].append((time.perf_counter() - wall, time.process_time() - cpu,
                                      target.stat().st_size))
                assert np.array_equal(pq.read_table(target, columns=["x"]).column("x").to_numpy(), whole_x)
    print(f"{rows} rows of a {args.lines}-line CAM program; medians of {args.repeat} "
          "(rows / wall s, rows / CPU s of the process)")
    print(f"{'setting':40s} {'M rows/s wall':>13s} {'M rows/s CPU':>12s} {'bytes/row':>9s}")
    for name, runs in results.items():
        wall = statistics.median(r[0] for r in runs)
        cpu = statistics.median(r[1] for r in runs)
        print(f"{name:40s} {rows / wall / 1e6:13.2f} {rows / cpu / 1e6:12.2f} {runs[0][2] / rows:9.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
