"""Grids of training runs: methods x tasks x seeds x zeta values x numbers of demonstrations, run
locally or on Ray.

Each job is one `dgail train` run in a fixed directory `<root>/<method>/<task>/<tag>-s<seed>`
(tag: the training preset, the zeta values and n<num_demos>, or 'default'), optionally followed by `dgail eval` of its
last checkpoint on held-out tasks; so a second call finds what is done (metrics.csv holds all
epochs, or it stopped early: skipped), what was interrupted (resumed with --resume) and what is new. Jobs run as
`python -m dgail train ...` subprocesses: locally, up to `parallel` at once (one torch/OpenMP
thread each when more than one runs), or as one Ray task per run (`ray_address`: an existing
cluster; None starts a local Ray instance). On a cluster every node needs dgail installed and
the output root on a shared filesystem.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from dgail.errors import DgailError

ZETA_KEYS = ("zeta2", "zeta3")


@dataclass(frozen=True)
class Job:
    method: str
    task: str
    seed: int
    zetas: tuple[tuple[str, float], ...] = ()
    num_demos: int | None = None
    preset: str | None = None
    """The `dgail train --preset` of the job (None: the method's defaults)."""

    @property
    def tag(self) -> str:
        parts = [self.preset] if self.preset else []
        parts += [f"{k}={v:g}" for k, v in self.zetas]
        if self.num_demos is not None:
            parts.append(f"n{self.num_demos}")
        return "-".join(parts) or "default"

    @property
    def name(self) -> str:
        return f"{self.method}/{self.task}/{self.tag}-s{self.seed}"

    def run_dir(self, root: Path) -> Path:
        return Path(root) / self.method / self.task / f"{self.tag}-s{self.seed}"


def ablation_grid(zeta2s=(50, 20, 10, 5, 1, 0.5, 0), zeta3s=(10, 5, 1, 0.5, 0)):
    """The paper's Tables 1-2: zeta2 varied at zeta3 = 1, zeta3 varied at zeta2 = 20."""
    pairs = [(float(z2), 1.0) for z2 in zeta2s] + [(20.0, float(z3)) for z3 in zeta3s]
    return list(dict.fromkeys(pairs))


GRIDS = {
    "ablation": {"methods": ["dgail"], "zetas": ablation_grid()},
    "seeds": {"methods": ["dgail", "ddpg-gail", "ddpg-her"], "seeds": [0, 1, 2, 3]},
    "methods": {"methods": ["dgail", "ddpg-her", "ddpgfd", "ddpg-gail", "sgail"]},
    "demos": {"methods": ["bc", "dgail", "ddpgfd"], "num_demos": [10, 25, 100, 1000, 10000]},
}


def make_grid(methods: Sequence[str], tasks: Sequence[str], seeds: Sequence[int],
              zetas: Sequence[tuple[float, float]] | None = None,
              num_demos: Sequence[int] | None = None, preset: str | None = None) -> list[Job]:
    """Every combination; zeta settings apply to methods that have them (dgail), numbers of
    demonstrations to the methods that learn from demonstrations; every job trains with
    `preset` (a `dgail train --preset`)."""
    from dgail.methods import get_method

    jobs = []
    for method in methods:
        spec = get_method(method)
        has_zeta = all(k in spec.options for k in ZETA_KEYS)
        settings = [tuple(zip(ZETA_KEYS, z)) for z in zetas] if (zetas and has_zeta) else [()]
        counts = list(num_demos) if (num_demos and spec.needs_demos) else [None]
        for task in tasks:
            for seed in seeds:
                for z in settings:
                    for n in counts:
                        jobs.append(Job(method, task, int(seed), z, n, preset))
    return list(dict.fromkeys(jobs))


def epochs_done(run_dir: Path) -> int:
    path = Path(run_dir) / "metrics.csv"
    if not path.is_file():
        return 0
    with open(path) as f:
        return sum(1 for _ in csv.DictReader(f))


def stopped_early(run_dir: Path) -> bool:
    """Whether the run ended at its early stop (`--until-success`; config.json's 'stopped')."""
    from dgail.runs import RunDir

    run = RunDir(run_dir)
    return run.config_path.is_file() and "stopped" in run.config()


def job_state(job: Job, root: Path, epochs: int) -> str:
    """'done' (all epochs, or stopped early), 'partial' (a run exists: resume it) or 'new'."""
    run = job.run_dir(root)
    if epochs_done(run) >= epochs or stopped_early(run):
        return "done"
    return "partial" if (run / "config.json").is_file() else "new"


def job_argv(job: Job, root: Path, epochs: int, demos: dict[str, str],
             extra: Sequence[str] = ()) -> list[str]:
    """The `dgail train` arguments of a job (a resume if its run directory exists)."""
    from dgail.methods import get_method

    run = job.run_dir(root)
    if job_state(job, root, epochs) == "partial":
        return ["train", "--resume", str(run), "--epochs", str(epochs)]
    argv = ["train", "--method", job.method, "--env", job.task, "--seed", str(job.seed),
            "--epochs", str(epochs), "--run-dir", str(run), *extra]
    if job.preset is not None:
        argv += ["--preset", job.preset]
    for key, value in job.zetas:
        argv += [f"--{key}", f"{value:g}"]
    if get_method(job.method).needs_demos:
        argv += ["--demos", demos[job.task]]
    if job.num_demos is not None:
        argv += ["--num-demos", str(job.num_demos)]
    return argv


def heldout_argv(job: Job, root: Path, episodes: int) -> list[str]:
    """`dgail eval` of the job's last checkpoint on `episodes` held-out tasks (seed 0), kept in
    the run's eval/ folder where `dgail report` reads it."""
    return ["eval", str(job.run_dir(root)), "--checkpoint", "last", "--episodes", str(episodes)]


def _log_path(job: Job, root: Path) -> Path:
    path = Path(root) / "logs" / (job.name.replace("/", "_") + ".log")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def run_job(argvs: list[list[str]], log: str, threads: int | None) -> int:
    """Run a job's `dgail` commands (train, then eval) in subprocesses, one after the other
    while they succeed, output appended to `log`; the first non-zero exit code, else 0."""
    env = dict(os.environ)
    if threads:
        env.update(OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    with open(log, "a") as out:
        for argv in argvs:
            out.write(f"\n$ dgail {' '.join(argv)}\n")
            out.flush()
            code = subprocess.run([sys.executable, "-m", "dgail", *argv], stdout=out,
                                  stderr=subprocess.STDOUT, env=env).returncode
            if code != 0:
                return code
    return 0


@dataclass
class Outcome:
    job: Job
    state: str
    """'skipped' (already done), 'done', or 'failed'."""
    returncode: int = 0
    log: str = ""


def run_sweep(jobs: Sequence[Job], root: str | Path, epochs: int, demos: dict[str, str],
              extra: Sequence[str] = (), parallel: int = 1, ray: bool = False,
              ray_address: str | None = None,
              on_event: Callable[[Outcome], None] = lambda o: None,
              heldout: int = 0) -> list[Outcome]:
    """Run the jobs not yet done (and with `heldout` > 0, evaluate each one's last checkpoint on
    that many held-out tasks after it trains)."""
    from dgail.evaluation import heldout_json_path

    root = Path(root)
    outcomes, todo = [], []
    for job in jobs:
        evaluated = heldout == 0 or heldout_json_path(job.run_dir(root), "last", heldout,
                                                      0).is_file()
        trained = job_state(job, root, epochs) == "done"
        if trained and evaluated:
            outcomes.append(Outcome(job, "skipped"))
            on_event(outcomes[-1])
        else:
            argvs = [] if trained else [job_argv(job, root, epochs, demos, extra)]
            if heldout:
                argvs.append(heldout_argv(job, root, heldout))
            todo.append((job, argvs, str(_log_path(job, root))))
    if not todo:
        return outcomes
    runner = _run_ray if ray else _run_local
    for job, code, log in runner(todo, parallel, ray_address):
        state = "done" if code == 0 and job_state(job, root, epochs) == "done" else "failed"
        outcomes.append(Outcome(job, state, code, log))
        on_event(outcomes[-1])
    return outcomes


def _run_local(todo, parallel: int, _address):
    from concurrent.futures import ThreadPoolExecutor, as_completed

    parallel = max(1, parallel)
    threads = 1 if parallel > 1 else None
    with ThreadPoolExecutor(parallel) as pool:
        futures = {pool.submit(run_job, argv, log, threads): (job, log) for job, argv, log in todo}
        for future in as_completed(futures):
            job, log = futures[future]
            yield job, future.result(), log


def _run_ray(todo, parallel: int, address: str | None):
    try:
        import ray
    except ImportError:
        raise DgailError("--ray needs Ray: pip install 'dgail[sweep]'") from None
    started = not ray.is_initialized()
    if started:
        kwargs = {"address": address} if address else {"num_cpus": max(1, parallel)}
        ray.init(include_dashboard=False, log_to_driver=False, **kwargs)
    try:
        remote = ray.remote(num_cpus=1)(run_job)
        refs = {remote.remote(argv, log, 1): (job, log) for job, argv, log in todo}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            job, log = refs.pop(ready[0])
            yield job, int(ray.get(ready[0])), log
    finally:
        if started:
            ray.shutdown()
