"""Demonstration recording speed (run by hand on an idle machine).

    .venv/bin/python bench/bench_record.py [--n 1000] [--task push]

Records --n episodes with the builtin expert through `dgail.recording.experts` (end to end: expert
inference, 2 worker processes, writing the HDF5 file) and prints env steps/s next to the raw
single-process env rate measured in the same run. Issue target: 1000 push demos in <= 40 s.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bench_core import raw_env_rate

from dgail.data import validate_demos
from dgail.recording.experts import RecordConfig, record_demos


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--task", default="push")
    parser.add_argument("--n-envs", type=int, default=20)
    args = parser.parse_args()
    raw = raw_env_rate()
    print(f"raw env (1 process, random actions): {raw:8.0f} steps/s")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "demos.h5"
        start = time.perf_counter()
        record_demos(RecordConfig(task=args.task, n=args.n, n_envs=args.n_envs), out)
        elapsed = time.perf_counter() - start
        assert validate_demos(out) == []
    steps = args.n * 50
    print(f"record {args.n} {args.task} demos:       {elapsed:8.1f} s  = {steps / elapsed:.0f} "
          f"steps/s = {steps / elapsed / raw:.2f}x raw (target <= 40 s for 1000)")


if __name__ == "__main__":
    main()
