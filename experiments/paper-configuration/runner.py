"""The paper's experiments at the configuration that reproduces it (docs/RESULTS.md, "The paper's
experiments at its configuration"): every run, in the order they are worth running.

    python runner.py ROOT status              # every run: done / partial / to do, hours left
    python runner.py ROOT run                 # run what is left, in order, one run at a time;
                                              # start it twice for two cores: each takes the
                                              # next run the other has not claimed
    python runner.py ROOT run NAME [NAME ...] # these runs only
    python runner.py ROOT run --until HH:MM   # (or --hours H) start a run only if it can
                                              # finish, evaluated, before then
    python runner.py ROOT run --commit ...    # also `git commit` each finished run's record
    python runner.py ROOT sync [--dest DIR]   # copy config.json, metrics.csv, eval/ and the
                                              # finished policies into the repository
    python runner.py ROOT table [GROUP]       # a markdown row per run (default group 1-seeds);
                                              # table1 / table2: Tables 1-2, the paper's beside ours
    python runner.py ROOT fig4 [--out DIR]    # Fig. 4 per task with the five methods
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
import time
from datetime import datetime, timedelta
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEST = REPO / "docs" / "results" / "paper-configuration"
COMMON = ["--workers", "0", "--snapshot-every", "10"]
TASKS = {"push": "push", "pick-and-place": "pnp"}
EVAL_SECONDS = 900
"""Seconds budgeted for a run's evaluations after its last epoch: one or two held-out
evaluations of 500 tasks, `--mse` on 500 more, the export's 100 (one core each)."""
UNMEASURED_MARGIN = 1.85
"""How much slower than SEC_PER_EPOCH a method is planned while nothing has been measured on
this machine: 175 s / 95 s, the slowest paper-plus epoch seen on these VMs against the figure
below."""
SEC_PER_EPOCH = {"dgail": 95, "ddpg-gail": 95, "ddpgfd": 97, "ddpg-her": 50, "sgail": 29}
"""Seconds per epoch of a method with no epoch measured here yet: the median epoch of committed
runs, two runs sharing a 2-core AMD EPYC. dgail 89-90 (the compiled paper-plus runs of
docs/results/paper-preset/readings; 125-143 for the seeds 2-3 runs here beside test suites),
ddpg-her 47-51 (docs/results/paper-preset/runs), ddpgfd 97 and sgail 29 (the push runs here);
ddpg-gail taken as dgail's. The planner replaces each with this machine's own epochs as soon as
a run has two."""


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
    """The median seconds between consecutive epochs of a run's metrics.csv (a pause or a
    compile start-up is one outlier, not a shift of the mean); None before two epochs."""
    path = run_dir / "metrics.csv"
    if not path.exists():
        return None
    wall = [float(r["time/wall_s"]) for r in csv.DictReader(path.open())]
    steps = sorted(b - a for a, b in zip(wall, wall[1:]))
    return steps[len(steps) // 2] if steps else None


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
    """ROOT/demos/<file>, recorded (with the recorder's two worker processes) unless it is
    there; one invocation records a file while any other waits for it."""
    path = root / "demos" / file
    while not path.exists():
        lock = claim(root, f"demos-{file}")
        if lock is None:  # another invocation is recording it
            time.sleep(5)
            continue
        try:
            if not path.exists():
                task = next(t for t, short in TASKS.items() if file.startswith(short + "-"))
                n = file.split("-n")[1].split("-")[0]
                path.parent.mkdir(parents=True, exist_ok=True)
                resume = ["--resume"] if path.with_name(path.name + ".parts").exists() else []
                dgail("demos", "record", "--env", task, "--n", n, "--seed", "0", "--out",
                      str(path), *resume)
        finally:
            lock.unlink(missing_ok=True)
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


def claim(root: Path, name: str) -> Path | None:
    """A lock file for `name` (a run's, or a demonstration file's), or None if another
    invocation holds it (its process alive)."""
    lock = root / "locks" / f"{name}.lock"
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
            return claim(root, name)
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    return lock


# ---------------------------------------------------------------------- planning by the clock
def measured_seconds(root: Path, everything: list[Run]) -> dict[str, float]:
    """Per method, the mean epoch time of its runs under ROOT (this machine's)."""
    out: dict[str, list[float]] = {}
    for r in everything:
        sec = epoch_seconds(root / "runs" / r.name)
        if sec:
            out.setdefault(r.method, []).append(sec)
    return {m: sum(v) / len(v) for m, v in out.items()}


def planned_epoch_seconds(run: Run, root: Path, measured: dict[str, float]) -> float:
    """The run's own epoch time here; else its method's here; else the table's figure scaled by
    how this machine compares with it on the methods measured; else the table's with a margin."""
    own = epoch_seconds(root / "runs" / run.name)
    if own:
        return own
    if run.method in measured:
        return measured[run.method]
    if measured:
        scale = sum(measured[m] / SEC_PER_EPOCH[m] for m in measured) / len(measured)
        return SEC_PER_EPOCH[run.method] * scale
    return SEC_PER_EPOCH[run.method] * UNMEASURED_MARGIN


def seconds_needed(run: Run, root: Path, measured: dict[str, float]) -> float:
    """Seconds from now until `run` is finished here: its epochs left and its evaluations."""
    left = max(0, run.epochs - epochs_done(root / "runs" / run.name))
    return left * planned_epoch_seconds(run, root, measured) + EVAL_SECONDS


def parse_deadline(until: str | None, hours: float | None, now: datetime) -> datetime | None:
    """--until HH:MM (today) or YYYY-MM-DDTHH:MM, or --hours H from now; ValueError if it is
    malformed or not in the future."""
    if until is None and hours is None:
        return None
    if until is not None and hours is not None:
        raise ValueError("give --until or --hours, not both")
    if hours is not None:
        if not hours > 0:
            raise ValueError(f"--hours {hours:g}: must be more than 0")
        return now + timedelta(hours=hours)
    try:
        if "T" in until or "-" in until:
            deadline = datetime.fromisoformat(until)
        else:
            clock = datetime.strptime(until, "%H:%M")
            deadline = now.replace(hour=clock.hour, minute=clock.minute, second=0, microsecond=0)
    except ValueError:
        raise ValueError(f"--until {until!r}: expected HH:MM (today) or YYYY-MM-DDTHH:MM") from None
    if deadline <= now:
        raise ValueError(f"--until {until}: {deadline:%Y-%m-%d %H:%M} is in the past (now "
                         f"{now:%Y-%m-%d %H:%M}); for a time after midnight give the date, "
                         f"YYYY-MM-DDTHH:MM")
    return deadline


def run_all(root: Path, names: list[str], deadline: datetime | None = None,
            commit: bool = False) -> None:
    """Run what is left of `names` (default: every run), in order, each claimed by a lock.
    With a deadline, a run is started (or resumed) only if its epochs left, at this machine's
    epoch time, and its evaluations end before it; each finished run is synced into DEST
    (committed there with `commit`) as it finishes."""
    everything = runs()
    chosen = [r for r in everything if not names or r.name in names]

    def needs_work(r: Run) -> bool:
        return status_of(r, root, everything)[0] != "done"

    def fits(r: Run) -> bool:
        if deadline is None:
            return True
        need = seconds_needed(r, root, measured_seconds(root, everything))
        left = (deadline - datetime.now()).total_seconds()
        if need > left:
            print(f"not started: {r.name} needs ~{need / 3600:.1f} h here, "
                  f"{max(left, 0) / 3600:.1f} h left to {deadline:%H:%M}", flush=True)
        return need <= left

    # the demonstrations of the runs this invocation may start now, recorded first (while a
    # second invocation waits for them, both cores record)
    for r in [r for r in chosen if needs_work(r) and r.demos][:2]:
        if fits(r):
            record(root, r.demos)
    skipped: set[str] = set()
    while True:
        for run in [r for r in chosen if needs_work(r) and r.name not in skipped]:
            if not fits(run):
                skipped.add(run.name)
                continue
            lock = claim(root, run.name)
            if lock is None:
                continue
            try:
                do_run(run, root, everything)
            finally:
                lock.unlink(missing_ok=True)
            if finished_in(run, root / "runs" / run.name):
                sync(root, DEST, [run.name], commit=commit)
            else:  # stopped short (interrupted): not retried by this invocation
                print(f"not finished: {run.name}; run again to resume it", flush=True)
                skipped.add(run.name)
            break
        else:
            print("nothing left that fits and that another invocation is not already running")
            return


# ---------------------------------------------------------------------- status and sync
def show_status(root: Path) -> None:
    everything = runs()
    measured = measured_seconds(root, everything)
    hours, left_runs = 0.0, 0
    print(f"{'run':58s} {'state':8s} {'epochs':>9s} {'h left':>7s}")
    for r in everything:
        state, done, _ = status_of(r, root, everything)
        left = max(0, r.epochs - done) * planned_epoch_seconds(r, root, measured) / 3600
        hours += left
        left_runs += state != "done"
        print(f"{r.name:58s} {state:8s} {done:4d}/{r.epochs:<4d} {left:7.1f}")
    print(f"left: {left_runs} runs, {hours:.1f} core-hours at the epoch times the planner uses "
          f"(two runs at a time: {hours / 2:.1f} h)")


def sync(root: Path, dest: Path, names: list[str] | None = None, commit: bool = False) -> None:
    """Copy each run's config.json, metrics.csv, eval/*.json and policy into dest/<name>/
    (never over a longer record); with `commit`, `git commit` each copied run's directory
    alone (other changes in that checkout are left as they are)."""
    for r in runs():
        if names is not None and r.name not in names:
            continue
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
        if commit:
            git_commit(out, f"paper-configuration: {r.name}, {epochs_done(src)} of {r.epochs} "
                            f"epochs" + (", finished" if finished_in(r, src) else ""))


def git_commit(path: Path, message: str, tries: int = 5) -> None:
    """`git add` and `git commit` of `path` alone, retried while another git command holds the
    checkout's index lock; a failure is printed, never raised (the run is kept either way)."""
    for attempt in range(tries):
        add = subprocess.run(["git", "add", "--", str(path)], cwd=path.parent,
                             capture_output=True, text=True)
        done = add.returncode == 0 and subprocess.run(
            ["git", "commit", "-q", "-m", message, "--", str(path)], cwd=path.parent,
            capture_output=True, text=True)
        if done and done.returncode == 0:
            print(f"committed: {message}", flush=True)
            return
        err = (add.stderr if add.returncode else done.stderr) or ""
        if "index.lock" not in err and "nothing" not in (done.stdout if done else ""):
            break
        time.sleep(2 + 3 * attempt)
    print(f"not committed ({path}): {err.strip()[:300]}", flush=True)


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


PAPER_TABLES = {  # (zeta2, zeta3) -> (MSE, completion time in steps), the paper's Tables 1-2
    "push": {(50, 1): (3.656, 21.371), (20, 1): (2.101, 18.581), (10, 1): (3.652, 20.867),
             (5, 1): (4.391, 22.463), (1, 1): (2.980, 19.152), (0.5, 1): (3.515, 21.839),
             (0, 1): (8.376, 47.756), (20, 10): (3.405, 19.531), (20, 5): (4.221, 29.202),
             (20, 0.5): (3.260, 18.359), (20, 0): (3.331, 18.551)},
    "pick-and-place": {(50, 1): (2.833, 16.934), (20, 1): (1.741, 13.362),
                       (10, 1): (1.956, 14.365), (5, 1): (2.054, 15.440),
                       (1, 1): (2.428, 15.328), (0.5, 1): (3.563, 15.591),
                       (0, 1): (8.692, 47.440), (20, 10): (1.802, 14.229),
                       (20, 5): (2.214, 14.412), (20, 0.5): (2.301, 15.179),
                       (20, 0): (2.823, 17.069)},
}
"""Table 1 gives zeta3 = 1 twice (its zeta2 = 20 column: 2.101 / 18.581; its zeta3 = 1 column:
2.048 / 17.960), Table 2 likewise (1.741 / 13.362 and 1.614 / 13.081): the zeta2 row's figures
are kept for the base cell."""


def zeta_table(root: Path, task: str) -> list[str]:
    """Table 1 (push) or 2 (pick-and-place): per cell, the paper's MSE and completion time
    beside ours (`dgail eval --mse` on the demonstrations' first 500 tasks, last checkpoint),
    our held-out success (500 other tasks) and the monitor EWMA at the last epoch."""
    rows = ["| zeta2, zeta3 | paper MSE | our MSE (cm^2) | our median task MSE | paper completion "
            "time | our completion time (steps) | success on the demo tasks | held-out (500) | "
            "EWMA, last | epochs |", "|---|---|---|---|---|---|---|---|---|---|"]
    for z2, z3 in sorted(ZETAS, key=lambda z: (z[1] != 1, -z[0] if z[1] == 1 else -z[1])):
        run = next(r for r in runs() if r.group == "3-zeta" and r.task == task
                   and r.name.endswith(f"-z2-{z2:g}-z3-{z3:g}-s0"))
        run_dir = source_of(run, root)
        paper_mse, paper_time = PAPER_TABLES[task][(z2, z3)]
        evals = evals_needed(run, run_dir)
        held_file, mse_file = evals[0], evals[-1]
        mse = json.loads(mse_file.read_text()) if mse_file.exists() else None
        held = json.loads(held_file.read_text()) if held_file.exists() else None
        path = run_dir / "metrics.csv"
        ewma = [float(x["eval/success_ewma"]) for x in csv.DictReader(path.open())] \
            if path.exists() else []
        ours = (f"{mse['mse_cm2']:.3f} | {mse['mse_cm2_median']:.3f} | {paper_time:.3f} | "
                f"{mse['completion_time']:.2f} | {100 * mse['success_rate']:.1f} %") if mse else \
            f"not yet | | {paper_time:.3f} | | "
        held_text = f"{100 * held['success_rate']:.1f} %" if held else ""
        ewma_text = f"{ewma[-1]:.3f}" if ewma else ""
        rows.append(f"| {z2:g}, {z3:g} | {paper_mse:.3f} | {ours} | {held_text} | {ewma_text} | "
                    f"{len(ewma)} / {run.epochs} |")
    return rows


READINGS = REPO / "docs" / "results" / "paper-preset"
"""Sections 8-9's runs: DDPG+HER at --preset paper, and paper-plus's seeds 0-1 (its four
departures spelled out as options, before the preset had a name)."""


def fig4(root: Path, out: Path) -> list[Path]:
    """Fig. 4 per task at the paper's configuration: dgail --preset paper-plus (the seeds with
    the most epochs), ddpgfd, sgail and ddpg-gail --preset paper (seed 0, as far as each has
    run) and ddpg-her --preset paper (section 8); each curve's seeds and epochs in the legend."""
    from dgail.report.plots import plot_methods
    from dgail.report.results import load_curve

    def curve(run_dir: Path):
        return load_curve(run_dir) if epochs_done(run_dir) else None

    written = []
    for task in TASKS:
        readings = [READINGS / "readings" / f"dgail-{task}-paper-relative-demos10k-logit-noise0.1-s{s}"
                    for s in (0, 1)]
        seeds = [c for c in map(curve, readings + [source_of(r, root) for r in runs()
                 if r.group == "1-seeds" and r.task == task]) if c is not None]
        longest = max((len(c.epochs) for c in seeds), default=0)
        groups = {"dgail --preset paper-plus": [c for c in seeds if len(c.epochs) == longest]}
        for method in ("ddpgfd", "sgail", "ddpg-gail"):
            run = next(r for r in runs() if r.name == f"{method}-{task}-paper-s0")
            c = curve(source_of(run, root))
            if c is not None:
                groups[f"{method} --preset paper"] = [c]
        her = curve(READINGS / "runs" / f"ddpg-her-{task}-paper-k1.5-s0")
        if her is not None:
            groups["ddpg-her --preset paper"] = [her]
        groups = {k: v for k, v in groups.items() if v}
        if groups:  # a task nothing has run on yet has no figure
            written.append(plot_methods(groups, out / f"fig4_{task}.png",
                                        f"{task}: success per epoch"))
    return written


def fail(message: str) -> None:
    print(f"runner.py: error: {message}", file=sys.stderr)
    sys.exit(2)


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
    run.add_argument("--until", default=None, help="HH:MM today, or YYYY-MM-DDTHH:MM: start a "
                     "run only if it can finish, evaluated, before then")
    run.add_argument("--hours", type=float, default=None, help="the same, H hours from now")
    run.add_argument("--commit", action="store_true", help="git commit each finished run's "
                     "record in the records' checkout")
    s = sub.add_parser("sync")
    s.add_argument("--dest", type=Path, default=None)
    t = sub.add_parser("table")
    t.add_argument("group", nargs="?", default="1-seeds",
                   help="1-seeds, 2-methods, 4-seeds; or table1 / table2: Tables 1-2 from 3-zeta")
    f = sub.add_parser("fig4")
    f.add_argument("--out", type=Path, default=None, help="default: the records' directory")
    args = parser.parse_args()
    if args.records is not None:
        records = args.records.expanduser().resolve()
        if not records.is_dir():
            parser.error(f"--records {args.records}: not a directory")
        DEST = records
    root = args.root.expanduser().resolve()
    if root.exists() and not root.is_dir():
        fail(f"ROOT {args.root}: a file, not a directory (ROOT holds demos/ and runs/)")
    if args.what == "status":
        show_status(root)
    elif args.what == "run":
        unknown = sorted(set(args.names) - {r.name for r in runs()})
        if unknown:
            fail(f"unknown run(s): {', '.join(unknown)} (`status` lists the runs)")
        try:
            deadline = parse_deadline(args.until, args.hours, datetime.now())
        except ValueError as e:
            fail(str(e))
        if deadline is not None:
            print(f"planning to {deadline:%Y-%m-%d %H:%M}", flush=True)
        run_all(root, args.names, deadline, args.commit)
    elif args.what == "table":
        tables = {"table1": "push", "table2": "pick-and-place"}
        print("\n".join(zeta_table(root, tables[args.group]) if args.group in tables
                        else table_rows(root, args.group)))
    elif args.what == "fig4":
        print("wrote " + ", ".join(map(str, fig4(root, args.out or DEST))))
    else:
        sync(root, args.dest or DEST)


if __name__ == "__main__":
    main()
