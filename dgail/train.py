"""Library entry points for learning from demonstrations (`dgail train`)."""

from __future__ import annotations

import os
from pathlib import Path

from dgail.algos.dgail import DGAIL, DGAILConfig
from dgail.data import load_demos
from dgail.training import Callbacks, launch


def demo_cache_dir() -> Path:
    root = os.environ.get("DGAIL_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "dgail")
    return Path(root) / "demos"


def default_demos(task: str, n: int = 1000, seed: int = 0, on_batch=None) -> Path:
    """Demonstrations from the builtin expert, recorded on first use and cached."""
    from dgail.data.record import RecordConfig, parts_dir, record_demos

    path = demo_cache_dir() / f"{task}-builtin-n{n}-s{seed}.h5"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        kwargs = {"on_batch": on_batch} if on_batch else {}
        record_demos(RecordConfig(task=task, n=n, seed=seed), path,
                     resume=parts_dir(path).exists(), **kwargs)
    return path


def train_dgail(config: DGAILConfig, demos: str | Path, out: str | Path = "runs",
                run_dir: str | Path | None = None, resume: str | Path | None = None,
                callbacks: Callbacks = Callbacks(), command: str | None = None):
    """Train DGAIL on `demos` (an .h5 file or LeRobot directory); returns (run, metrics rows)."""
    demo_data = load_demos(demos, task=config.loop.task)
    config = config.resolved()

    def make(cfg, run):
        return DGAIL(cfg, run, demo_data)

    return launch(make, config, "dgail", out, run_dir, resume, callbacks, command)
