"""Whole `dgail train` runs, eager against `--compile`, from start to policy.

Run by hand; the times are measured in this run, the two runs one after the other on the same
machine, so run it with nothing else running beside it.

    .venv/bin/python bench/bench_compile_runs.py DEMOS.h5 [--epochs N] [--seed 0] [-- OPTIONS]

Each variant is `dgail train --demos DEMOS.h5 --seed S [--epochs N] OPTIONS` at the defaults
dgail chooses for the file (the success bonus's 20 epochs on a keyboard-style push file, say),
then with `--compile` (the eager run is given `--no-compile`: runs of 20 epochs or more compile
by default). Printed per variant: the wall time from the command's start to its policy,
the median epoch (metrics.csv's time/wall_s steps; epoch 0 holds the compilation), the last
epoch's monitor; and compiled / eager, the ratio that decides whether compiling pays for itself
on runs of that length (docs/results/bench/README.md).
"""

from __future__ import annotations

import argparse
import csv
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_once(demos: str, run_dir: Path, seed: int, epochs: int | None, options: list[str],
             compiled: bool) -> dict:
    cmd = [sys.executable, "-m", "dgail", "train", "--demos", demos, "--seed", str(seed),
           "--run-dir", str(run_dir), *options]
    if epochs is not None:
        cmd += ["--epochs", str(epochs)]
    cmd.append("--compile" if compiled else "--no-compile")  # not the length's default
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    rows = list(csv.DictReader(open(run_dir / "metrics.csv")))
    ends = [float(r["time/wall_s"]) for r in rows]
    steps = [b - a for a, b in zip(ends, ends[1:])]
    return {"wall_s": wall, "epochs": len(rows), "first_epoch_s": ends[0] if ends else 0.0,
            "median_epoch_s": statistics.median(steps) if steps else float("nan"),
            "monitor": float(rows[-1]["eval/success_rate"]) if rows else float("nan")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("demos")
    parser.add_argument("--epochs", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)
    args = parser.parse_args(argv[:cut])  # after --: more `dgail train` options
    args.options = argv[cut + 1:]
    if not Path(args.demos).is_file():
        parser.error(f"{args.demos}: no such file")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, compiled in (("eager", False), ("compiled", True)):
            results[name] = run_once(args.demos, Path(tmp) / name, args.seed, args.epochs,
                                     args.options, compiled)
            r = results[name]
            print(f"{name:9s} {r['wall_s'] / 60:6.2f} min to the policy, {r['epochs']} epochs, "
                  f"epoch 0 {r['first_epoch_s']:.1f} s, median epoch {r['median_epoch_s']:.1f} s, "
                  f"last monitor {r['monitor']:.2f}", flush=True)
    e, c = results["eager"], results["compiled"]
    print(f"compiled / eager: {c['wall_s'] / e['wall_s']:.3f} whole run, "
          f"{c['median_epoch_s'] / e['median_epoch_s']:.3f} per epoch")


if __name__ == "__main__":
    main()
