"""The epoch loop every method shares: collect, learn, evaluate, log, checkpoint, resume.

A method subclasses `Trainer` and writes only what makes it itself: `cycle()` (collect episodes
and run its updates) plus what it keeps beyond its agent (`extra_state`; the loop saves and
restores it). The learner behind a Trainer is an `Agent`: the DDPG agent, or sgail's PPO.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np
import torch

from dgail.versions import __version__
from dgail.configs import from_dict, to_dict
from dgail.checkpoints import (load_module, load_optimizer, policy_meta,
                               read_checkpoint, save_checkpoint)
from dgail.data.imperfect import prepare_demos
from dgail.envs import (EPISODE_STEPS, VecEnv, rollout, success_threshold, task_seeds,
                        task_spec)
from dgail.errors import DgailError
from dgail.evaluation import DemoValidation, evaluate_policy, ewma
from dgail.nets import flush_denormals
from dgail.offpolicy import DDPG, DDPGConfig
from dgail.replay import EpisodeReplay, demo_replay
from dgail.symmetry import draw_angles, rotate_transitions
from dgail.threads import ThreadGovernor
from dgail.runs import RunDir, fork_run, new_run_dir, restore_rng, rng_state, write_json


class Agent(Protocol):
    """What the loop, checkpoints and evaluation use of a learner (offpolicy.DDPG; sgail's
    PPOAgent). A policy checkpoint is `actor` (an MLP ending in `actor_output`: 'tanh' or
    'clip') with `inputs`, described by `spec` and `config.hidden` / `config.clip_obs`."""

    spec: Any
    config: Any
    inputs: Any
    actor: torch.nn.Module
    actor_output: str

    def policy(self, **noise) -> Callable[[np.ndarray, np.ndarray], np.ndarray]: ...

    def update_normalizers(self, obs: np.ndarray, goal: np.ndarray) -> None: ...

    def normalizers(self) -> dict[str, Any]: ...

    def modules(self) -> dict[str, torch.nn.Module]: ...

    def optimizers(self) -> dict[str, torch.optim.Optimizer]: ...

    def apply_config(self) -> None:
        """After a checkpoint is restored: settings a forked run may have changed."""


@dataclass(frozen=True)
class LoopConfig:
    """What every method's run shares."""

    task: str = "push"
    epochs: int = 50
    cycles_per_epoch: int = 10
    n_envs: int = 8
    """Parallel environments; each rollout collects one episode in each."""
    workers: int = 2
    """Processes stepping the environments (0: in the training process)."""
    test_episodes: int = 100
    """Deterministic evaluation episodes per epoch, on fresh 'monitor' seeds."""
    seed: int = 0
    buffer_episodes: int = 20_000
    ewma_beta: float = 0.9
    snapshot_every: int = 0
    """Also keep the policy of every N-th epoch (checkpoints/epoch-<row>.safetensors, named by
    its metrics row; 0: none) to pick from later on validation tasks."""
    device: str = "cpu"
    """Where the networks, optimisers and update batches live ('cpu', 'cuda', 'cuda:N';
    dgail.device); rollouts and normalisers stay on the CPU."""
    threads: int = 0
    """torch's CPU threads for the updates: 0 = as many as the cores other processes leave free,
    re-measured every few seconds (dgail.threads: two jobs on a small machine share it instead
    of stalling each other); N = always N. The numbers do not depend on it."""
    until_success: float | None = None
    """Stop early once the monitor's success EWMA (eq. 17) has been >= this for `patience`
    epochs in a row (None: run all `epochs`). The reason is printed and kept in config.json
    under 'stopped'."""
    patience: int = 3
    """Epochs in a row at or above `until_success` before an early stop."""
    val_demos: str | None = None
    """Held-out demonstrations (any dataset `load_demos` reads): each epoch the policy's action
    error on them and, with a discriminator, D's output on them, beside the same figures on as
    many training demonstrations (`val/*` in metrics.csv: over-fitting shows as their gap)."""
    preset: str | None = None
    """The `dgail train --preset` the config was built from (None: the method's defaults); for
    the record: the fields themselves hold every value."""
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)

    def __post_init__(self):
        at_least = {"epochs": 1, "cycles_per_epoch": 1, "n_envs": 1, "test_episodes": 1,
                    "buffer_episodes": 1, "workers": 0, "seed": 0, "snapshot_every": 0,
                    "patience": 1, "threads": 0}
        for name, low in at_least.items():
            if getattr(self, name) < low:
                raise DgailError(f"{name} must be >= {low}, not {getattr(self, name)}")
        if not 0.0 <= self.ewma_beta < 1.0:
            raise DgailError(f"ewma_beta must be in [0, 1), not {self.ewma_beta}")
        if self.until_success is not None and not 0.0 < self.until_success <= 1.0:
            raise DgailError(f"until_success must be in (0, 1], not {self.until_success}")


class NonFiniteLoss(DgailError):
    pass


@dataclass
class Callbacks:
    on_start: Callable[[int, int], None] = lambda start_epoch, epochs: None
    on_cycle: Callable[[int, int], None] = lambda epoch, cycle: None
    on_epoch: Callable[[dict], None] = lambda row: None
    on_pretrain: Callable[[int, int], None] = lambda step, steps: None


class Trainer:
    method = "base"
    uses_replay = True
    """Off-policy methods keep an episode replay (persisted per epoch for resume); on-policy
    ones (sgail) do not."""
    demo_success_rate: float | None = None
    """Set by methods that learn from demonstrations; reported with every epoch."""

    def __init__(self, config, run: RunDir):
        self.config, self.run = config, run
        flush_denormals()
        loop: LoopConfig = config.loop
        self.loop = loop
        self.spec = task_spec(loop.task)
        torch.manual_seed(loop.seed)
        self.agent = self.make_agent()
        self.rng = np.random.default_rng(loop.seed)
        self.replay = EpisodeReplay(loop.buffer_episodes, EPISODE_STEPS, {
            "observation": self.spec.obs_dim, "achieved_goal": self.spec.goal_dim,
            "desired_goal": self.spec.goal_dim, "action": self.spec.action_dim}) \
            if self.uses_replay else None
        self.epoch = 0
        self.episodes = 0
        self.wall_time = 0.0
        self.ewma_success: float | None = None
        self.best_success = -1.0
        self._new_episodes: list[dict[str, np.ndarray]] = []
        self.venv: VecEnv | None = None
        self.governor = ThreadGovernor(loop.threads)
        self.validation = None if loop.val_demos is None else DemoValidation(loop.val_demos,
                                                                             loop.task)

    # ---------------------------------------------------------------- for subclasses
    def make_agent(self) -> Agent:
        """The learner: a DDPG agent unless a method brings its own."""
        return DDPG(self.spec, self.loop.ddpg, seed=self.loop.seed, device=self.loop.device)

    def cycle(self) -> dict[str, float]:
        raise NotImplementedError

    def extra_state(self) -> tuple[dict, dict, dict]:
        """(modules, optimizers, json) a method keeps besides its agent, e.g. a discriminator:
        saved in every training checkpoint, the modules and optimizers restored by name."""
        return {}, {}, {}

    def restore_extra(self, doc: dict) -> None:
        """After a resume restored every module and optimizer: what else the method derives
        from the checkpoint's JSON (`doc["extra"]` is what extra_state returned)."""

    def pretrain(self, callbacks: Callbacks) -> dict[str, float]:
        """Work before the first epoch (no env interaction); its metrics join epoch 0's row and
        its time the wall clock. Runs only on a fresh start: a run killed before its first
        checkpoint restarts from scratch, so the same seed repeats it exactly."""
        return {}

    # ---------------------------------------------------------------- shared helpers
    def use_demos(self, demos, num_demos: int | None) -> None:
        """Demonstrations as `self.demo_buffer` (checked against the task), prepared as the
        method's config asks (dgail.data.imperfect.prepare_demos), their success rate as
        recorded for the metrics, and their statistics in the agent's input normalisers."""
        learnt, keep = prepare_demos(
            demos, success_threshold(self.loop.task), float(self.spec.max_action),
            failures=getattr(self.config, "demo_failures", "keep"),
            idle=getattr(self.config, "demo_idle", "keep"),
            speed=getattr(self.config, "demo_speed", "keep"))
        steps = EPISODE_STEPS // learnt.attrs.get("time_contracted", 1)
        self.demo_buffer, _ = demo_replay(learnt, self.loop.task, num_demos, steps=steps)
        n = len(self.demo_buffer)
        self.demo_success_rate = float(demos.success[:n].mean())  # as recorded
        # the success after each step, as the buffer holds the episodes (dgail.success)
        self.demo_is_success = np.asarray(learnt.is_success[:n], np.float32)
        if keep is not None:  # learn from the steps that move (and all from the goal's reaching)
            self.demo_buffer.keep_rows(keep[:n])
        data = self.demo_buffer.data
        self.agent.update_normalizers(data["observation"], data["desired_goal"])

    def gather_demos(self, draws, compute_reward=None) -> dict[str, np.ndarray]:
        """The demonstration rows of `draws`, each turned about the vertical axis by an angle
        from self.rng when the method's config asks for it (`demo_rotate`, dgail.symmetry)."""
        return self.turned(self.demo_buffer.gather(draws, compute_reward))

    def turned(self, batch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Demonstration rows gathered, each turned as gather_demos turns them."""
        mode = getattr(self.config, "demo_rotate", "none")
        if mode != "none":
            angles = draw_angles(mode, len(batch["obs"]), self.rng)
            batch = rotate_transitions(batch, angles, self.spec.max_action)
        return batch

    def draw_pairs(self, n: int, batch_size: int, future_p: float, demo_batch: int,
                   demo_p: float, extra: Callable[[], Any] | None = None) -> tuple[list, ...]:
        """The draws of n (exploration, demonstration) batch pairs, in the order n one-pair
        samples would draw them (exploration then demonstrations, pair after pair), so that a
        cycle gathered at once keeps the random stream of sampling pair by pair. With `extra`,
        each pair draws one more thing after its demonstrations (a list of them is returned
        third)."""
        gen_draws, demo_draws, extra_draws = [], [], []
        for _ in range(n):
            gen_draws.append(self.replay.draw(batch_size, self.rng, future_p))
            demo_draws.append(self.demo_buffer.draw(demo_batch, self.rng, demo_p))
            if extra is not None:
                extra_draws.append(extra())
        return (gen_draws, demo_draws) if extra is None else (gen_draws, demo_draws, extra_draws)

    def collect(self, noise_eps: float, random_eps: float) -> dict[str, np.ndarray]:
        """One exploration episode per env, stored in the replay; returns the episodes."""
        seeds = task_seeds("train", self.loop.seed, self.loop.n_envs, start=self.episodes)
        policy = self.agent.policy(noise_eps=noise_eps, random_eps=random_eps, rng=self.rng)
        episodes = rollout(self.venv, policy, seeds)
        self.replay.store(episodes)
        self.episodes += len(seeds)
        self._new_episodes.append({k: episodes[k] for k in self.replay.data})
        return episodes

    def evaluate(self) -> dict[str, float]:
        n = self.loop.test_episodes
        seeds = task_seeds("monitor", self.loop.seed, n, start=self.epoch * n)
        stats = evaluate_policy(self.venv, self.agent.policy(), seeds)
        out = {"eval/success_rate": stats["success_rate"],
               "eval/ever_success_rate": stats["ever_success_rate"],
               "eval/steps_to_success": stats["mean_steps_to_success"]}
        if self.demo_success_rate is not None:
            out["demo/success_rate"] = self.demo_success_rate
        if self.validation is not None:  # on held-out demonstrations (dgail.evaluation)
            out.update(self.validation.metrics(self.agent, getattr(self, "demo_buffer", None),
                                               getattr(self, "disc", None)))
        return out

    # ---------------------------------------------------------------- the loop
    def train(self, callbacks: Callbacks = Callbacks()) -> list[dict]:
        loop = self.loop
        self.run.truncate_metrics(self.epoch)
        self.run.tensorboard(purge_step=self.epoch)
        if self.epoch > 0 and self._reached_target():  # an early-stopped run, resumed as it was
            return self.run.metrics()
        doc = self.run.config()
        if "stopped" in doc and self.epoch < loop.epochs:  # trained on past an early stop
            del doc["stopped"]
            write_json(self.run.config_path, doc)
        self.venv = None
        try:
            self.governor.start()
            pre_metrics: dict[str, float] = {}
            if self.epoch == 0:  # before the envs start: pretraining needs none
                start = time.perf_counter()
                pre_metrics = self.pretrain(callbacks)
                self.wall_time += time.perf_counter() - start
            self.venv = VecEnv(loop.task, loop.n_envs, workers=loop.workers)
            if pre_metrics:  # where pretraining left the policy: epoch 0's monitor tasks
                start = time.perf_counter()
                pre_metrics["pretrain/success_rate"] = self.evaluate()["eval/success_rate"]
                self.wall_time += time.perf_counter() - start
            callbacks.on_start(self.epoch, loop.epochs)
            while self.epoch < loop.epochs:
                start = time.perf_counter()
                cycle_metrics = []
                for c in range(loop.cycles_per_epoch):
                    self.governor.poll()
                    cycle_metrics.append(self.cycle())
                    callbacks.on_cycle(self.epoch, c)
                row = {"epoch": self.epoch, "episodes": self.episodes,
                       "env_steps": self.episodes * EPISODE_STEPS}
                row.update(mean_metrics(cycle_metrics))
                row.update(self._clipped_inputs())
                row.update(pre_metrics)
                pre_metrics = {}
                row.update(self.evaluate())
                success = row["eval/success_rate"]
                self.ewma_success = success if self.ewma_success is None else ewma(
                    self.ewma_success, success, loop.ewma_beta)
                row["eval/success_ewma"] = self.ewma_success
                self.wall_time += time.perf_counter() - start
                row["time/wall_s"] = self.wall_time
                bad = [k for k, v in row.items() if isinstance(v, float) and not math.isfinite(v)
                       and not k.startswith("eval/")]
                if bad:
                    raise NonFiniteLoss(f"non-finite {', '.join(bad)} in epoch {self.epoch}; "
                                        f"stopped; {self.run.last_ckpt} holds the last good epoch")
                # metrics first, checkpoint second: a kill in between leaves a row past the
                # checkpoint, which resume drops and recomputes (never a lost epoch).
                self.run.append_metrics(row)
                self.epoch += 1
                self._persist(success)
                callbacks.on_epoch(row)
                if self._reached_target():
                    break
        finally:
            self.governor.stop()
            if self.venv is not None:
                self.venv.close()
            self.run.close()
        return self.run.metrics()

    def _reached_target(self) -> bool:
        """LoopConfig.until_success: the EWMA at or above it for `patience` epochs in a row
        (counted from metrics.csv, so a resumed run counts its earlier epochs); records why the
        run stopped in config.json."""
        target, patience = self.loop.until_success, self.loop.patience
        if target is None:
            return False
        streak = 0
        for row in reversed(self.run.metrics()):
            if float(row["eval/success_ewma"]) < target:
                break
            streak += 1
        if streak < patience:
            return False
        doc = self.run.config()
        doc["stopped"] = {
            "epoch": self.epoch - 1, "epochs_run": self.epoch, "of_epochs": self.loop.epochs,
            "reason": f"monitor success EWMA >= {target:g} for {patience} epochs in a row "
                      f"(--until-success {target:g} --patience {patience})"}
        write_json(self.run.config_path, doc)
        return True

    def _clipped_inputs(self) -> dict[str, float]:
        """Share of this epoch's exploration states whose observation or goal the input
        normaliser clips (the policy sees them as less extreme than they are)."""
        if not self._new_episodes:
            return {}
        obs = np.concatenate([e["observation"] for e in self._new_episodes])
        goal = np.concatenate([e["desired_goal"] for e in self._new_episodes])
        return {"inputs/clipped_share": float(self.agent.inputs.clipped_rows(obs, goal).mean())}

    # ---------------------------------------------------------------- checkpoints
    def _meta(self, kind: str) -> dict[str, Any]:
        return policy_meta(self.agent, {
            "kind": kind, "method": self.method, "dgail_version": __version__,
            "config": to_dict(self.config), "epoch": self.epoch,
            "episodes": self.episodes, "command": self.run.config().get("command"),
        })

    def _persist(self, success: float) -> None:
        if self._new_episodes:
            self.run.save_replay_chunk(self.epoch - 1, _concat(self._new_episodes))
        self._new_episodes = []
        modules, optimizers, extra_json = self.extra_state()
        meta = self._meta("training")
        meta.update({"wall_time": self.wall_time, "ewma_success": self.ewma_success,
                     "best_success": max(self.best_success, success),
                     "replay_total": 0 if self.replay is None else self.replay.total_stored,
                     "rng": rng_state(self.rng),
                     "extra": extra_json})
        save_checkpoint(self.run.last_ckpt, meta, {**self.agent.modules(), **modules},
                        {**self.agent.optimizers(), **optimizers})
        policy = self._meta("policy")
        policy["measured"] = {"monitor_success_rate": success, "epoch": self.epoch - 1}
        if success > self.best_success:
            self.best_success = success
            save_checkpoint(self.run.best_ckpt, policy, {"actor": self.agent.actor})
        every = self.loop.snapshot_every
        if every > 0 and self.epoch % every == 0:
            save_checkpoint(self.run.snapshot_ckpt(self.epoch - 1), policy,
                            {"actor": self.agent.actor})
        self.run.prune_replay_chunks(self.epoch, self.loop.buffer_episodes)

    def resume(self) -> None:
        tensors, doc = read_checkpoint(self.run.last_ckpt)
        modules, optimizers, _ = self.extra_state()
        for name, module in {**self.agent.modules(), **modules}.items():
            load_module(module, tensors, name, self.run.last_ckpt)
        for name, opt in {**self.agent.optimizers(), **optimizers}.items():
            load_optimizer(opt, tensors, doc, name)
        for name, norm in self.agent.normalizers().items():
            norm.load_state_dict(doc["normalizers"][name])
        self.agent.apply_config()
        self.epoch, self.episodes = int(doc["epoch"]), int(doc["episodes"])
        self.wall_time, self.ewma_success = float(doc["wall_time"]), doc["ewma_success"]
        self.best_success = float(doc["best_success"])
        self.rng = restore_rng(doc["rng"])
        self.restore_extra(doc)
        if self.replay is None:
            return
        chunks = self.run.load_replay_chunks(self.epoch, self.loop.buffer_episodes)
        n = sum(len(c["action"]) for c in chunks)
        self.replay.total_stored = int(doc["replay_total"]) - n
        for chunk in chunks:
            self.replay.store(chunk)


def mean_metrics(rows: list[dict], prefix: str = "") -> dict[str, float]:
    """Per key, the mean over the rows that have it (keys sorted, optionally prefixed). Values
    may be floats or 0-dim tensors (offpolicy.Metrics); the tensors' means are computed where
    they live and read back in one transfer, the cycle's only wait for a GPU."""
    keys = sorted({k for r in rows for k in r})
    values = {k: [r[k] for r in rows if k in r] for k in keys}
    out = {k: float(np.mean(v)) for k, v in values.items() if not torch.is_tensor(v[0])}
    tensor_keys = [k for k in keys if k not in out]
    if tensor_keys:
        means = torch.stack([torch.stack(values[k]).double().mean() for k in tensor_keys])
        out.update(zip(tensor_keys, means.tolist()))
    return {prefix + k: out[k] for k in keys}


def _concat(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def resumed_config(resume: str | Path, config_cls, epochs: int | None = None):
    """The saved config of run `resume` as `config_cls`, with `epochs` (if given) as its new
    total and then no early stop (`until_success`): what `--resume` continues (nothing else of
    a run's config changes; see `fork`). Without `epochs` a run continues to its own length,
    with its own early stop."""
    saved = from_dict(config_cls, RunDir.open(resume).config())
    if epochs is None:
        return saved
    return replace(saved, loop=replace(saved.loop, epochs=epochs, until_success=None))


def launch(make_trainer: Callable[[Any, RunDir], Trainer], config, method: str,
           out: str | Path = "runs", run_dir: str | Path | None = None,
           resume: str | Path | None = None, callbacks: Callbacks = Callbacks(),
           command: str | None = None):
    """Create (or reopen with `resume`) a run directory and train; returns (run, metrics rows).

    On resume the saved config is used, except that `epochs` may be raised to train longer."""
    if resume is not None:
        run = RunDir.open(resume)
        saved = resumed_config(resume, type(config))
        # what the caller may change on a resume: the early stop (dropped with a new --epochs)
        # and the device (a run continues on another device as it would have on its own)
        keep = {"until_success": config.loop.until_success, "device": config.loop.device}
        config = resumed_config(resume, type(config), max(config.loop.epochs, saved.loop.epochs))
        config = replace(config, loop=replace(config.loop, **keep))
        trainer = make_trainer(config, run)
        if run.last_ckpt.exists():
            trainer.resume()
    else:
        path = Path(run_dir or new_run_dir(out, method, config.loop.task, config.loop.seed))
        before = set(path.iterdir()) if path.is_dir() else None
        run = RunDir.create(path, {"method": method, **to_dict(config)}, command)
        try:
            trainer = make_trainer(config, run)
        except DgailError:  # refused before it began (e.g. its demonstrations): leave no run
            remove_created(path, before)
            raise
    return run, trainer.train(callbacks)


def remove_created(path: Path, before: set[Path] | None) -> None:
    """Undo a run directory's creation: all of `path` if it did not exist (`before` None),
    else only the entries that were not in it before."""
    import shutil

    if before is None:
        shutil.rmtree(path, ignore_errors=True)
        return
    for entry in set(path.iterdir()) - before:
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)


FORKABLE = {
    "epochs": "loop.epochs", "lr_actor": "loop.ddpg.lr_actor", "lr_critic": "loop.ddpg.lr_critic",
    "updates": "updates_per_cycle", "batch_size": "batch_size", "noise": "noise_eps",
    "random_eps": "random_eps", "snapshot_every": "loop.snapshot_every",
    "norm_clip": "loop.ddpg.norm_clip",
}
"""Options a fork may change (option name -> config field): what the loop reads afresh every
cycle. Anything else (the task, networks, seeds, buffer) is fixed for a run's life."""


def fork(source: str | Path, dest: str | Path, command: str | None = None,
         **options: Any) -> RunDir:
    """A copy of run `source` in `dest` with some options changed (see FORKABLE), ready for
    `--resume dest`; e.g. fork(run, new, lr_actor=1e-4, lr_critic=1e-4, epochs=500)."""
    unknown = sorted(set(options) - set(FORKABLE))
    if unknown:
        raise DgailError(f"a fork cannot change {', '.join(unknown)}; it can change "
                         f"{', '.join(FORKABLE)}")
    changes = {FORKABLE[k]: v for k, v in options.items() if v is not None}
    src = RunDir.open(source)
    if not src.last_ckpt.is_file():
        raise DgailError(f"{src.last_ckpt}: not found; a run can be forked after its first epoch")
    epoch = int(read_checkpoint(src.last_ckpt)[1]["epoch"])
    if options.get("epochs") is not None and options["epochs"] <= epoch:
        raise DgailError(f"--epochs {options['epochs']}: the fork starts at epoch {epoch}; "
                         f"give a larger total")
    if src.config().get("method") == "sgail" and any(k.startswith("loop.ddpg") for k in changes):
        raise DgailError(f"{source}: an sgail run's PPO generator has no DDPG learning rates or "
                         f"normalisers to change")
    return fork_run(source, dest, changes, epoch, command)

