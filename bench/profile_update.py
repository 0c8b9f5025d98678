"""Where one learning update's time goes (run by hand on an idle machine).

    .venv/bin/python bench/profile_update.py [--iterations 300] [--batch 256]

Times the real code paths of one learning iteration, DDPG+HER (`DDPGHER.sample_batch` +
`DDPG.update`) and DGAIL (`DGAIL` sampling + `learn`: D step, critic step, actor step), at
batch 256 per buffer, float32, on a replay of expert push episodes. Each part is timed by
wrapping the function that does it, *exclusive* of the parts inside it (a stack of timers), so
the parts add up to the iteration: replay sampling + HER relabelling (numpy), host -> tensor,
the input pipeline (normalise, clip), every network's forward, backward, optimiser steps,
zero_grad, scalar syncs (`.item()`), soft target updates, and "glue" (whatever Python runs
between them). The matrix products alone (bench_core.gemm_floor_ms, same shapes) are the
baseline measured in the same run.

    .venv/bin/python bench/profile_update.py --run RUN [--iterations 300]

profiles DDPG+HER from the last checkpoint of a trained run instead (its networks,
Adam moments and replay, `RUN/config.json`'s batch size), once with subnormal floats computed as
they are and once flushed to zero (`nets.flush_denormals`, what training does): late in training
many Adam moments are subnormal, which a fresh network does not show.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import tempfile
import time
from collections import defaultdict

import numpy as np
import torch

from bench_core import gemm_floor_ms, update_gemms

from dgail.algos.ddpg_her import DDPGHER, HERConfig
from dgail.algos.dgail import DGAIL, DGAILConfig
from dgail.checkpoints import load_expert
from dgail.configs import to_dict
from dgail.data.hdf5 import write_demos
from dgail.data import read_demos
from dgail.envs import VecEnv, rollout, task_seeds, task_spec
from dgail.loop import LoopConfig
from dgail.offpolicy import DDPGConfig, split_batch
from dgail.runs import RunDir


class Profile:
    """Exclusive wall time per label, from wrapped callables."""

    def __init__(self):
        self.total = defaultdict(float)
        self.stack: list[list] = []
        self.wrapped: list[tuple[object, str]] = []

    @contextlib.contextmanager
    def part(self, label: str):
        frame = [label, time.perf_counter(), 0.0]  # label, start, time spent in children
        self.stack.append(frame)
        try:
            yield
        finally:
            elapsed = time.perf_counter() - frame[1]
            self.stack.pop()
            self.total[label] += elapsed - frame[2]
            if self.stack:
                self.stack[-1][2] += elapsed

    def wrap(self, owner, name: str, label: str) -> None:
        real = getattr(owner, name)
        profile = self

        def timed(*args, **kwargs):
            with profile.part(label):
                return real(*args, **kwargs)

        setattr(owner, name, timed)
        self.wrapped.append((owner, name))

    def unwrap(self) -> None:
        for owner, name in self.wrapped:
            del owner.__dict__[name]
        self.wrapped.clear()


def expert_episodes(n: int = 100) -> dict[str, np.ndarray]:
    with VecEnv("push", 20, workers=2) as venv:
        parts = [rollout(venv, load_expert("push"), task_seeds("record", 7, 20, start=i))
                 for i in range(0, n, 20)]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def instrument(profile: Profile, trainer, disc=None) -> None:
    agent = trainer.agent
    for buffer in (trainer.replay, getattr(trainer, "demo_buffer", None)):
        for name in ("sample", "draw", "gather") if buffer is not None else ():
            profile.wrap(buffer, name, "replay sample + HER (numpy)")
    profile.wrap(agent, "preprocess", "input pipeline (numpy)")
    for name, net in agent.modules().items():
        profile.wrap(net, "forward", f"forward: {name}")
    if disc is not None:
        profile.wrap(disc.net, "forward", "forward: discriminator")
    opts = dict(agent.optimizers())
    if disc is not None:
        opts["discriminator"] = disc.opt
    for name, opt in opts.items():
        profile.wrap(opt, "step", "optimiser steps")
        profile.wrap(opt, "zero_grad", "zero_grad")
    profile.wrap(agent, "soft_update", "soft target update")


@contextlib.contextmanager
def tensor_hooks(profile: Profile):
    """backward, .item() and host -> tensor conversion, wherever they are called."""
    backward, item, as_tensor = torch.Tensor.backward, torch.Tensor.item, torch.as_tensor

    def timed_backward(self, *a, **k):
        with profile.part("backward"):
            return backward(self, *a, **k)

    def timed_item(self):
        with profile.part("scalar syncs (.item())"):
            return item(self)

    def timed_as_tensor(*a, **k):
        with profile.part("host -> tensor"):
            return as_tensor(*a, **k)

    torch.Tensor.backward, torch.Tensor.item, torch.as_tensor = (
        timed_backward, timed_item, timed_as_tensor)
    try:
        yield
    finally:
        torch.Tensor.backward, torch.Tensor.item, torch.as_tensor = backward, item, as_tensor


def run(profile: Profile, iteration, n: int) -> float:
    for _ in range(2):  # warm-up, not counted
        iteration()
    profile.total.clear()
    start = time.perf_counter()
    with tensor_hooks(profile):
        for _ in range(n):
            with profile.part("glue (Python between parts)"):
                iteration()
    return (time.perf_counter() - start) / n * 1e3


def report(title: str, profile: Profile, per_iter_ms: float, n: int, floor_ms: float) -> None:
    print(f"\n{title}: {per_iter_ms:.2f} ms per iteration = {per_iter_ms / floor_ms:.2f}x its "
          f"matrix products alone ({floor_ms:.2f} ms)")
    for label, seconds in sorted(profile.total.items(), key=lambda kv: -kv[1]):
        ms = seconds / n * 1e3
        print(f"  {label:34s} {ms:7.3f} ms  {100 * ms / per_iter_ms:5.1f} %")


UPDATES = 40
"""Updates per cycle in the profiles (the HER baselines' and --preset paper's)."""


def her_cycle(trainer) -> None:
    """A cycle's learning as DDPGHER.cycle runs it: its batches sampled in one call, the
    updates, one soft target update."""
    batches = split_batch(trainer.agent.to_batch(trainer.sample_batch(UPDATES)), UPDATES)
    for batch in batches:
        trainer.agent.update(batch, actor_terms=trainer.actor_terms)
    trainer.agent.soft_update()


def profile_trained_run(run_dir: str, iterations: int) -> None:
    """DDPG+HER iterations from a trained run's last checkpoint, subnormals kept vs flushed."""
    from dgail.loop import resumed_config

    torch.set_num_threads(1)  # the flush mode is per thread: keep all work on this one
    run_doc = RunDir.open(run_dir)
    method = run_doc.config().get("method", "ddpg-her")
    if method != "ddpg-her":
        raise SystemExit(f"{run_dir}: --run profiles ddpg-her runs, this one is {method}")
    config = resumed_config(run_dir, HERConfig)
    trainer = DDPGHER(config, run_doc)
    trainer.resume()
    floor = gemm_floor_ms(update_gemms(trainer.spec, batch=config.batch_size))
    torch.set_flush_denormal(False)  # with it on, subnormals compare equal to zero
    tiny = torch.finfo(torch.float32).tiny
    values = [t for opt in trainer.agent.optimizers().values() for st in opt.state.values()
              for t in (st["exp_avg"], st["exp_avg_sq"])]
    subnormal = sum(int(((t != 0) & (t.abs() < tiny)).sum()) for t in values)
    print(f"{run_dir}: epoch {trainer.epoch}, batch {config.batch_size}; "
          f"{subnormal / sum(t.numel() for t in values):.1%} of the Adam moments are subnormal")
    print(f"matrix products of one update: {floor:.2f} ms (float32)")
    state = {name: {k: v.clone() for k, v in m.state_dict().items()}
             for name, m in trainer.agent.modules().items()}
    opt_state = {name: copy.deepcopy(o.state_dict()) for name, o in
                 trainer.agent.optimizers().items()}
    for flush in (False, True):
        torch.set_flush_denormal(flush)
        for name, module in trainer.agent.modules().items():
            module.load_state_dict(state[name])
        for name, opt in trainer.agent.optimizers().items():
            opt.load_state_dict(opt_state[name])
        profile = Profile()
        instrument(profile, trainer)

        cycles = max(1, iterations // UPDATES)
        ms = run(profile, lambda: her_cycle(trainer), cycles) / UPDATES
        report(f"DDPG+HER update, subnormals {'flushed' if flush else 'kept'}", profile, ms,
               cycles * UPDATES, floor)
        profile.unwrap()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--run", help="profile a trained ddpg-her run's last checkpoint")
    args = parser.parse_args()
    torch.manual_seed(0)
    if args.run:
        return profile_trained_run(args.run, args.iterations)
    episodes = expert_episodes()
    loop = LoopConfig(task="push", n_envs=2, workers=0, buffer_episodes=1000,
                      ddpg=DDPGConfig(matmul_dtype="float32"))
    spec = task_spec("push")
    gemm = update_gemms(spec, batch=args.batch)
    floor = gemm_floor_ms(gemm)
    print(f"matrix products of one DDPG update, batch {args.batch}: {floor:.2f} ms (float32)")
    with tempfile.TemporaryDirectory() as tmp:
        her = DDPGHER(HERConfig(loop=loop, batch_size=args.batch), RunDir.create(
            f"{tmp}/her", to_dict(HERConfig(loop=loop))))
        her.replay.store({k: episodes[k] for k in her.replay.data})
        her.agent.update_normalizers(episodes["observation"], episodes["desired_goal"])
        profile = Profile()
        instrument(profile, her)

        cycles = max(1, args.iterations // UPDATES)
        ms = run(profile, lambda: her_cycle(her), cycles) / UPDATES
        report(f"DDPG+HER (an update, in cycles of {UPDATES} + a soft target update)", profile,
               ms, cycles * UPDATES, floor)

        demos_path = write_demos(f"{tmp}/demos.h5", episodes, {"task": "push",
                                                               "env_id": spec.env_id})
        config = DGAILConfig(loop=loop, batch_size=args.batch).resolved()
        dgail = DGAIL(config, RunDir.create(f"{tmp}/dgail", to_dict(config)),
                      read_demos(demos_path))
        dgail.replay.store({k: episodes[k] for k in dgail.replay.data})
        profile = Profile()
        instrument(profile, dgail, dgail.disc)

        def dgail_cycle():
            for gen, demo in dgail.sample_batches(UPDATES):
                dgail.learn(gen, demo)
            dgail.agent.soft_update()

        ms = run(profile, dgail_cycle, cycles) / UPDATES
        report(f"DGAIL (D step + critic and actor on {2 * args.batch} rows, in cycles of "
               f"{UPDATES})", profile, ms, cycles * UPDATES, floor)


if __name__ == "__main__":
    main()
