"""The Python API: the three steps of the flow as functions, each the library call behind a CLI
command (`dgail demos record`, `dgail train`, `dgail eval`), with the same defaults.

    import dgail
    demos = dgail.record("push", n=100, out="push100.h5")
    result = dgail.train(demos=demos, epochs=20)            # dgail on push, as `dgail train`
    print(result.choices)                                   # what was chosen for you, and why
    print(dgail.evaluate(result.run_dir, episodes=500, checkpoint="last")["success_rate"])
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from dgail.loop import Callbacks
from dgail.options import OPTIONS


@dataclass
class TrainResult:
    run_dir: Path
    """The run directory (config.json, metrics.csv, checkpoints/)."""
    metrics: list[dict]
    """One row per epoch, as in metrics.csv."""
    choices: list[str]
    """What was chosen for the inputs given (as `dgail train` prints it)."""


def record(env: str = "push", n: int = 1000, out: str | Path = "demos.h5",
           expert: str = "builtin", seed: int = 0, noise: float = 0.0,
           only_success: bool = False, force: bool = False, **options: Any) -> Path:
    """Record `n` demonstration episodes of `expert` ('builtin', 'keyboard' or a checkpoint) on
    `env` into the HDF5 file `out` (as `dgail demos record`); returns its path. `options`: the
    other fields of dgail.recording.experts.RecordConfig (n_envs, workers, cameras, image_size)."""
    from dgail.recording.experts import RecordConfig, record_demos

    config = RecordConfig(task=env, n=n, expert=expert, seed=seed, noise=noise,
                          only_success=only_success, **options)
    return record_demos(config, out, force=force)


def train(method: str = "dgail", demos: str | Path | None = None, env: str | None = None,
          preset: str | None = None, *, seed: int = 0, out: str | Path = "runs",
          run_dir: str | Path | None = None, resume: str | Path | None = None,
          callbacks: Callbacks = Callbacks(), say=print, **options: Any) -> TrainResult:
    """Train as `dgail train` does with the same arguments (its options by their Python names:
    epochs=50, zeta2=5.0, num_demos=100, bc_weight=..., see `dgail train --help`): the same
    config (dgail.resolve.resolve_training) and run directory. `say` gets each choice made for
    you as it is made (None: silent)."""
    from dgail.methods import train as train_method
    from dgail.resolve import resolve_training

    plan = resolve_training(method, demos, env, preset, resume, say=say or (lambda line: None),
                            seed=seed, **options)
    run, rows = train_method(plan.method, plan.config, plan.demos, out=out, run_dir=run_dir,
                             resume=resume, callbacks=callbacks, command="dgail.train()",
                             demo_data=plan.demo_data)
    return TrainResult(run.path, rows, plan.choices)


def _train_signature():
    """dgail.train's signature: its own parameters, then every config option of `dgail train`
    as a keyword (dgail.options: None = not given, the method's or the table's default)."""
    own = inspect.signature(train).parameters
    options = [inspect.Parameter(o.name, inspect.Parameter.KEYWORD_ONLY, default=None,
                                 annotation=Optional[o.type])
               for o in OPTIONS if o.config and o.name not in own]
    params = [p for p in own.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
    return inspect.Signature(params + options)


train.__signature__ = _train_signature()
train.__doc__ += "\n\n    Options (dgail.options; `dgail train --help` has each one's default):\n" + \
    "\n".join(f"    {o.name} ({o.type.__name__}; {', '.join(o.methods)}): {o.help}"
              for o in OPTIONS if o.config and o.name != "seed")


def evaluate(policy: str | Path, episodes: int = 100, seed: int = 0,
             checkpoint: str | None = None, **options: Any) -> dict:
    """Success statistics of a policy (a run directory, a checkpoint file or 'builtin:NAME') on
    `episodes` held-out tasks, as `dgail eval` (for a run directory its `checkpoint`: 'best',
    the default, 'last' or 'epoch-N'). `options`: task, n_envs, workers, device."""
    from dgail.checkpoints import resolve_policy_path
    from dgail.evaluation import evaluate_checkpoint

    path = resolve_policy_path(policy, checkpoint) if checkpoint is not None else policy
    return evaluate_checkpoint(str(path), episodes, seed, **options)
