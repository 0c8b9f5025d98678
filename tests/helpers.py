"""What several test files share: the real CLI invoked in-process, a run's metrics.csv and its
held-out result, a file's digest, tiny training settings and a tiny DGAIL trainer. The fixtures
(`cli`, `demo_file`) are in conftest.py."""

import csv
import hashlib
import json
from pathlib import Path

from typer.testing import CliRunner

import dgail.__main__  # noqa: F401  the cli/ beside this dgail, as dgail_cli
from dgail_cli.main import app

ROOT = Path(__file__).resolve().parent.parent
"""The repository."""

TINY = {"cycles": 2, "n_envs": 2, "test_episodes": 2, "buffer_episodes": 20, "workers": 0}
"""A tiny run's loop options, as dgail.methods.build_config takes them."""
TINY_FLAGS = ["--cycles", "2", "--n-envs", "2", "--test-episodes", "2", "--workers", "0"]
"""The same as `dgail train` options (the buffer aside)."""


def invoke(*args):
    """The real `dgail` Typer app on `args` (each as str), exceptions raised; the click Result."""
    return CliRunner().invoke(app, [str(a) for a in args], catch_exceptions=False)


def metrics_rows(run) -> list[dict]:
    """RUN/metrics.csv's rows (every value a string)."""
    with open(Path(run) / "metrics.csv") as f:
        return list(csv.DictReader(f))


def without_wall(rows: list[dict]) -> list[dict]:
    """The rows without their wall-clock column, which differs between any two runs."""
    return [{k: v for k, v in r.items() if k != "time/wall_s"} for r in rows]


def write_heldout(run, doc: dict, checkpoint: str = "last") -> None:
    """`doc` where `dgail eval RUN --checkpoint C --episodes 500` writes its result (seed 0)."""
    (Path(run) / "eval").mkdir(exist_ok=True)
    (Path(run) / "eval" / f"heldout-{checkpoint}-n500-s0.json").write_text(json.dumps(doc))


def digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def tiny_config(ddpg=None, **kw):
    """A DGAIL config of 2 cycles of 2 envs, 3 updates of 32 rows per cycle, on push."""
    from dgail.algos.dgail import DGAILConfig
    from dgail.loop import LoopConfig
    from dgail.offpolicy import DDPGConfig

    loop = LoopConfig(task="push", epochs=1, cycles_per_epoch=2, n_envs=2, workers=0,
                      test_episodes=2, buffer_episodes=50,
                      ddpg=DDPGConfig() if ddpg is None else ddpg)
    return DGAILConfig(loop=loop, updates_per_cycle=3, batch_size=32, **kw).resolved()


def make_trainer(tmp_path, demo_file, name="run", **kw):
    """A DGAIL trainer of tiny_config(**kw) on `demo_file`, its run in tmp_path/name."""
    from dgail.algos.dgail import DGAIL
    from dgail.configs import to_dict
    from dgail.data import read_demos
    from dgail.runs import RunDir

    config = tiny_config(**kw)
    return DGAIL(config, RunDir.create(tmp_path / name, to_dict(config)), read_demos(demo_file))


def gen_and_demo(trainer, demo_file, n=16):
    """A batch of `n` generator rows (two demonstration episodes stored in the replay) and one of
    `n` demonstration rows, as the trainer's agent batches them."""
    import numpy as np

    from dgail.data import read_demos

    rng = np.random.default_rng(0)
    trainer.replay.store({k: v[:2] for k, v in read_demos(demo_file).episode_arrays().items()})
    return (trainer.agent.to_batch(trainer.replay.sample(n, rng)),
            trainer.agent.to_batch(trainer.demo_buffer.sample(n, rng)))
