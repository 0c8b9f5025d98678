"""The paper's experiments at the configuration that reproduces it (docs/RESULTS.md, "The paper's
experiments at its configuration"): every run, in the order they are worth running.

    python runner.py ROOT status              # every run: done / partial / to do, hours left
    python runner.py ROOT run                 # run what is left, in order, one run at a time;
                                              # start it twice for two cores: each takes the
                                              # next run the other has not claimed
    python runner.py ROOT run NAME [NAME ...] # these runs only
    python runner.py ROOT sync [--dest DIR]   # copy config.json, metrics.csv, eval/ and the
                                              # finished policies into the repository
    python runner.py ROOT table [GROUP]       # a markdown row per run (default group 1-seeds)
    python runner.py --records DIR ROOT ...   # read (and sync into) the committed records in DIR

ROOT/demos/ holds the demonstrations (recorded on first use), ROOT/runs/<name>/ the runs. Each
step skips what is done and resumes what was interrupted (`dgail train --resume`), so rerunning
the same command continues. A run is claimed by a lock file while an invocation works on it.
dgail is called as `python -m dgail` with this interpreter: set PYTHONPATH to a worktree at a
fixed commit to run that commit's code. One torch thread per process (OMP_NUM_THREADS=1).
A run finished in the committed records (docs/results/paper-configuration/<name>, where `sync`
copies) is done wherever ROOT is; run from such a worktree, pass `--records` with the main
checkout's docs/results/paper-configuration, so that runs committed since the worktree's
commit count as done there too.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEST = REPO / "docs" / "results" / "paper-configuration"
COMMON = ["--workers", "0", "--snapshot-every", "10"]
TASKS = {"push": "push", "pick-and-place": "pnp"}
SEC_PER_EPOCH = {"dgail": 95, "ddpg-gail": 95, "ddpgfd": 60, "ddpg-her": 55, "sgail": 60}
"""Seconds per epoch of a method with no epoch measured here yet, two runs sharing a 2-core AMD
EPYC: dgail 94 (the compiled paper-plus push run, docs/results/paper-preset/readings), ddpg-her
55 (docs/results/paper-preset/runs); ddpg-gail taken as dgail's, ddpgfd and sgail guesses. The
status replaces each with the mean of the method's measured runs as soon as one has epochs."""


@dataclass
class Run:
    name: str
    group: str
    method: str
    task: str
    preset: str
    seed: int
    epochs: int
    options: list[str] = field(default_factory=list)
    heldout_seeds: tuple[int, ...] = (0,)
    mse: bool = False

    @property
    def n_demos(self) -> int:
        return 10_000 if self.preset == "paper-plus" or "--num-demos" in self.options else 1000

    @property
    def demos(self) -> str | None:
        if self.method == "ddpg-her":
            return None
        return f"{TASKS[self.task]}-clean-n{self.n_demos}-s0.h5"

    def train_args(self, epochs: int) -> list[str]:
        args = ["--method", self.method, "--preset", self.preset, "--env", self.task,
                "--epochs", str(epochs), "--seed", str(self.seed), *COMMON, *self.options]
        if self.method != "sgail":  # SB3's PPO: no matmul dtype, no compiled update
            args += ["--matmul-dtype", "float32", "--compile"]
        return args


ZETAS = [(20, 1.0), (0, 1.0)] + [(z2, 1.0) for z2 in (50, 10, 5, 1, 0.5)] + [
    (20, z3) for z3 in (10, 5, 0.5, 0)]
"""Tables 1-2's cells (zeta2, zeta3): the base cell (20, 1) first (it reruns seed 0 of section 9,
a reproducibility check), then zeta2 = 0 (the paper's claim that it fails), then the rest."""


def runs() -> list[Run]:
    """Every run, in the order they are worth running: 3. Tables 1-2 (push, then pick-and-place),
    2. Fig. 4's other methods, 1. seed 3 of pick-and-place, 4. Figs 6-7's remaining seeds.
    Each run fits one machine's life (at most 50 epochs of dgail); the runs finished at 100
    epochs stay listed at 100."""
    out = []
    for task in TASKS:  # 3. Tables 1-2: the zeta ablation, 50 epochs (the paper: 100)
        for z2, z3 in ZETAS:
            out.append(Run(f"dgail-{task}-paper-plus-z2-{z2:g}-z3-{z3:g}-s0", "3-zeta", "dgail",
                           task, "paper-plus", 0, 50, ["--zeta2", f"{z2:g}", "--zeta3", f"{z3:g}"],
                           mse=True))
    # 2. Fig. 4 at the paper's configuration: the runs finished at 100 epochs, then the rest
    out.append(Run("ddpgfd-push-paper-s0", "2-methods", "ddpgfd", "push", "paper", 0, 100))
    out.append(Run("sgail-push-paper-s0", "2-methods", "sgail", "push", "paper", 0, 100))
    out.append(Run("sgail-pick-and-place-paper-s0", "2-methods", "sgail", "pick-and-place",
                   "paper", 0, 100))
    out.append(Run("ddpgfd-pick-and-place-paper-s0", "2-methods", "ddpgfd", "pick-and-place",
                   "paper", 0, 100))
    for task in TASKS:
        out.append(Run(f"ddpg-gail-{task}-paper-s0", "2-methods", "ddpg-gail", task, "paper", 0,
                       50))
    for seed in (2, 3):  # 1. the out-of-sample seeds of paper-plus, also on a fresh task set
        for task in TASKS:
            epochs = 50 if (task, seed) == ("pick-and-place", 3) else 100
            out.append(Run(f"dgail-{task}-paper-plus-s{seed}", "1-seeds", "dgail", task,
                           "paper-plus", seed, epochs, heldout_seeds=(0, 1)))
    for task in TASKS:  # ddpg-gail is DGAIL's family: the departures of paper-plus that apply
        out.append(Run(f"ddpg-gail-{task}-paper-departures-s0", "2-methods", "ddpg-gail", task,
                       "paper", 0, 50, ["--input-frame", "relative", "--num-demos", "10000",
                                        "--reward-form", "logit", "--noise", "0.1"]))
    for seed in (1, 2, 3):  # 4. Figs 6-7's remaining seeds
        for task in TASKS:
            for method in ("ddpg-gail", "ddpg-her"):
                out.append(Run(f"{method}-{task}-paper-s{seed}", "4-seeds", method, task,
                               "paper", seed, 50))
    return out


# ---------------------------------------------------------------------- state of a run
def epochs_done(run_dir: Path) -> int:
    path = run_dir / "metrics.csv"
    if not path.exists():
        return 0
    with path.open() as f:
        return sum(1 for _ in csv.DictReader(f))


def epoch_seconds(run_dir: Path) -> float | None:
    path = run_dir / "metrics.csv"
    if not path.exists():
        return None
    rows = list(csv.DictReader(path.open()))
    if len(rows) < 2:
        return None
    return (float(rows[-1]["time/wall_s"]) - float(rows[0]["time/wall_s"])) / (len(rows) - 1)


def evals_needed(run: Run, run_dir: Path) -> list[Path]:
    files = [run_dir / "eval" / f"heldout-last-n500-s{s}.json" for s in run.heldout_seeds]
    if run.mse:
        files.append(run_dir / "eval" / f"mse-{run.demos.removesuffix('.h5')}-n500-last.json")
    return files


def finished_in(run: Run, run_dir: Path) -> bool:
    """Whether run_dir holds the whole of `run`: every epoch, its evals and its policy."""
    return (epochs_done(run_dir) >= run.epochs and (run_dir / "policy.safetensors").exists()
            and all(p.exists() for p in evals_needed(run, run_dir)))


def source_of(run: Run, root: Path) -> Path:
    """Where a run's record is read from: ROOT/runs/<name>, or the repository's copy
    (DEST/<name>) where that has more epochs (a run finished on another machine, or one that
    ROOT restarted from epoch 0 after a lost machine)."""
    here, kept = root / "runs" / run.name, DEST / run.name
    return kept if epochs_done(kept) > epochs_done(here) else here


def status_of(run: Run, root: Path, all_runs: list[Run]) -> tuple[str, int, int]:
    """(state, epochs done, epochs wanted now). A run finished in the repository's copy
    (docs/results/paper-configuration/<name>) is done wherever ROOT is."""
    if finished_in(run, DEST / run.name):
        return "done", run.epochs, run.epochs
    run_dir = root / "runs" / run.name
    done, want = epochs_done(run_dir), run.epochs
    if done >= run.epochs and all(p.exists() for p in evals_needed(run, run_dir)):
        return "done", done, run.epochs
    if done == 0 and not (run_dir / "config.json").exists():
        return "to do", 0, want
    return "partial", done, want


# ---------------------------------------------------------------------- doing a run
def dgail(*args: str) -> None:
    command = [sys.executable, "-m", "dgail", *args]
    print("+ dgail " + " ".join(args), flush=True)
    env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    subprocess.run(command, check=True, env=env)


def record(root: Path, file: str) -> Path:
    path = root / "demos" / file
    if not path.exists():
        task = next(t for t, short in TASKS.items() if file.startswith(short + "-"))
        n = file.split("-n")[1].split("-")[0]
        path.parent.mkdir(parents=True, exist_ok=True)
        resume = ["--resume"] if path.with_name(path.name + ".parts").exists() else []
        dgail("demos", "record", "--env", task, "--n", n, "--seed", "0", "--out", str(path), *resume)
    return path


def do_run(run: Run, root: Path, all_runs: list[Run]) -> None:
    run_dir = root / "runs" / run.name
    want = run.epochs
    demos = record(root, run.demos) if run.demos else None
    if not (run_dir / "config.json").exists():
        dgail("train", *run.train_args(want), *(["--demos", str(demos)] if demos else []),
              "--run-dir", str(run_dir))
    elif epochs_done(run_dir) < want:
        dgail("train", "--resume", str(run_dir), "--epochs", str(want))
    if epochs_done(run_dir) < run.epochs:
        return  # evaluated once it has all its epochs
    for seed in run.heldout_seeds:
        if not (run_dir / "eval" / f"heldout-last-n500-s{seed}.json").exists():
            dgail("eval", str(run_dir), "--checkpoint", "last", "--episodes", "500",
                  "--seed", str(seed), "--workers", "1")
    if run.mse and not evals_needed(run, run_dir)[-1].exists():
        dgail("eval", str(run_dir), "--checkpoint", "last", "--demos", str(demos), "--mse",
              "--episodes", "500", "--workers", "1")
    policy = run_dir / "policy.safetensors"
    if not policy.exists():
        dgail("export", str(run_dir), str(policy), "--checkpoint", "last", "--episodes", "100")


def claim(root: Path, run: Run) -> Path | None:
    """A lock file for `run`, or None if another invocation holds it (its process alive)."""
    lock = root / "locks" / f"{run.name}.lock"
    lock.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        try:
            pid = int(lock.read_text().strip() or 0)
            os.kill(pid, 0)
            return None  # alive: someone else's
        except (ValueError, ProcessLookupError, PermissionError):
            lock.unlink(missing_ok=True)  # a dead invocation's: take it over
            return claim(root, run)
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    return lock


def run_all(root: Path, names: list[str]) -> None:
    everything = runs()
    chosen = [r for r in everything if not names or r.name in names]
    unknown = set(names) - {r.name for r in everything}
    if unknown:
        sys.exit(f"unknown run(s): {', '.join(sorted(unknown))} (`status` lists them)")
    def needs_work(r: Run) -> bool:  # epochs to train now, or all trained and evals to make
        state, done, want = status_of(r, root, everything)
        return state != "done" and (done < want or done >= r.epochs)

    while True:
        for run in [r for r in chosen if needs_work(r)]:
            lock = claim(root, run)
            if lock is None:
                continue
            try:
                do_run(run, root, everything)
            finally:
                lock.unlink(missing_ok=True)
            break
        else:
            print("nothing left that another invocation is not already running")
            return


# ---------------------------------------------------------------------- status and sync
def show_status(root: Path) -> None:
    everything = runs()
    measured = {}
    for r in everything:
        sec = epoch_seconds(root / "runs" / r.name)
        if sec:
            measured.setdefault(r.method, []).append(sec)
    hours = 0.0
    print(f"{'run':58s} {'state':8s} {'epochs':>9s} {'h left':>7s}")
    for r in everything:
        state, done, _ = status_of(r, root, everything)
        sec = epoch_seconds(root / "runs" / r.name) or (
            sum(measured[r.method]) / len(measured[r.method]) if r.method in measured
            else SEC_PER_EPOCH[r.method])
        left = max(0, r.epochs - done) * sec / 3600
        hours += left
        print(f"{r.name:58s} {state:8s} {done:4d}/{r.epochs:<4d} {left:7.1f}")
    print(f"left: {sum(status_of(r, root, everything)[0] != 'done' for r in everything)} runs, "
          f"{hours:.1f} core-hours at the epoch times above (two runs at a time: "
          f"{hours / 2:.1f} h)")


def sync(root: Path, dest: Path) -> None:
    """Copy each run's config.json, metrics.csv, eval/*.json and policy into dest/<name>/."""
    for r in runs():
        src = root / "runs" / r.name
        if not (src / "config.json").exists():
            continue
        out = dest / r.name
        if epochs_done(out) > epochs_done(src):  # never replace a longer record with a shorter
            print(f"{r.name}: kept the copy's {epochs_done(out)} epochs "
                  f"({epochs_done(src)} under {root})")
            continue
        (out / "eval").mkdir(parents=True, exist_ok=True)
        for f in ("config.json", "metrics.csv", "policy.safetensors"):
            if (src / f).exists():
                shutil.copy2(src / f, out / f)
        for f in (src / "eval").glob("*.json") if (src / "eval").exists() else []:
            shutil.copy2(f, out / "eval" / f.name)
        print(f"{r.name}: {epochs_done(src)} epochs")


def first_sustained(ewma: list[float], level: float = 0.95) -> int | None:
    """The 1-based epoch from which the EWMA stays >= level to the last epoch (None: never)."""
    start = None
    for i, value in enumerate(ewma):
        if value >= level:
            start = i + 1 if start is None else start
        else:
            start = None
    return start


def table_rows(root: Path, group: str) -> list[str]:
    """Per run of `group`: epochs so far, the last EWMA, the epoch the EWMA is >= 95 % from,
    and the held-out success of its last checkpoint on each task seed evaluated."""
    rows = []
    for r in runs():
        if r.group != group:
            continue
        run_dir = source_of(r, root)
        path = run_dir / "metrics.csv"
        if not path.exists():
            rows.append(f"| {r.name} | 0 / {r.epochs} | | | not started |")
            continue
        ewma = [float(x["eval/success_ewma"]) for x in csv.DictReader(path.open())]
        held = []
        for seed in r.heldout_seeds:
            f = run_dir / "eval" / f"heldout-last-n500-s{seed}.json"
            if f.exists():
                held.append(f"{100 * json.loads(f.read_text())['success_rate']:.1f} % "
                            f"(task seed {seed})")
        start = first_sustained(ewma)
        if start is None:  # a finished run that never got there: how close it came
            best = max(range(len(ewma)), key=lambda e: ewma[e])
            start = (f"never (highest {ewma[best]:.3f}, epoch {best + 1})" if len(ewma) >= r.epochs
                     else "not yet")
        rows.append(f"| {r.name} | {len(ewma)} / {r.epochs} | {ewma[-1]:.3f} | "
                    f"{start} | {', '.join(held) or 'not yet'} |")
    return rows


def main() -> None:
    global DEST
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--records", type=Path, default=None,
                        help=f"the committed records (default {DEST}): a run finished there is "
                             f"done; `sync` copies into it unless --dest says otherwise")
    parser.add_argument("root", type=Path)
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("status")
    run = sub.add_parser("run")
    run.add_argument("names", nargs="*")
    s = sub.add_parser("sync")
    s.add_argument("--dest", type=Path, default=None)
    t = sub.add_parser("table")
    t.add_argument("group", nargs="?", default="1-seeds")
    args = parser.parse_args()
    if args.records is not None:
        records = args.records.expanduser().resolve()
        if not records.is_dir():
            parser.error(f"--records {args.records}: not a directory")
        DEST = records
    root = args.root.expanduser().resolve()
    if args.what == "status":
        show_status(root)
    elif args.what == "run":
        run_all(root, args.names)
    elif args.what == "table":
        print("\n".join(table_rows(root, args.group)))
    else:
        sync(root, args.dest or DEST)


if __name__ == "__main__":
    main()
