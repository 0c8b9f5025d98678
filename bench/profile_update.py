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
"""

from __future__ import annotations

import argparse
import contextlib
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
from dgail.offpolicy import DDPGConfig
from dgail.runs import RunDir


class Profile:
    """Exclusive wall time per label, from wrapped callables."""

    def __init__(self):
        self.total = defaultdict(float)
        self.stack: list[list] = []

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


def expert_episodes(n: int = 100) -> dict[str, np.ndarray]:
    with VecEnv("push", 20, workers=2) as venv:
        parts = [rollout(venv, load_expert("push"), task_seeds("record", 7, 20, start=i))
                 for i in range(0, n, 20)]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def instrument(profile: Profile, trainer, disc=None) -> None:
    agent = trainer.agent
    profile.wrap(trainer.replay, "sample", "replay sample + HER (numpy)")
    if hasattr(trainer, "demo_buffer"):
        profile.wrap(trainer.demo_buffer, "sample", "replay sample + HER (numpy)")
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
    for _ in range(20):  # warm-up, not counted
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--batch", type=int, default=256)
    args = parser.parse_args()
    torch.manual_seed(0)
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

        def her_iteration():
            her.agent.update(her.agent.to_batch(her.sample_batch()),
                             actor_terms=her.actor_terms)
            her.agent.soft_update()

        ms = run(profile, her_iteration, args.iterations)
        report("DDPG+HER (one update + one soft target update)", profile, ms, args.iterations,
               floor)

        demos_path = write_demos(f"{tmp}/demos.h5", episodes, {"task": "push",
                                                               "env_id": spec.env_id})
        config = DGAILConfig(loop=loop, batch_size=args.batch).resolved()
        dgail = DGAIL(config, RunDir.create(f"{tmp}/dgail", to_dict(config)),
                      read_demos(demos_path))
        dgail.replay.store({k: episodes[k] for k in dgail.replay.data})
        profile = Profile()
        instrument(profile, dgail, dgail.disc)

        def dgail_iteration():
            gen = dgail.agent.to_batch(dgail.replay.sample(args.batch, dgail.rng))
            demo = dgail.agent.to_batch(dgail.demo_buffer.sample(args.batch, dgail.rng))
            dgail.learn(gen, demo)
            dgail.agent.soft_update()

        ms = run(profile, dgail_iteration, args.iterations)
        report(f"DGAIL (D step + critic and actor on {2 * args.batch} rows + soft update)",
               profile, ms, args.iterations, floor)


if __name__ == "__main__":
    main()
