"""Behaviour-cloning reference (run by hand): how far plain BC on the demonstrations gets.

    .venv/bin/python bench/bc_reference.py --demos demos/push.h5 [--steps 20000] [--every 2500]

The DDPG actor (3x256, tanh) and input normaliser, trained only by mean squared error to the
demonstrated actions (Adam 1e-3, betas (0.9, 0.99), batch 256, no env interaction); success of the
deterministic actor on 100 monitor tasks every --every steps.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from dgail.replay import demo_replay
from dgail.data import load_demos
from dgail.envs import VecEnv, task_seeds, task_spec
from dgail.offpolicy import DDPG, DDPGConfig
from dgail.training import evaluate_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--demos", required=True)
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--every", type=int, default=2500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.manual_seed(args.seed)
    demos = load_demos(args.demos)
    agent = DDPG(task_spec(demos.task), DDPGConfig(adam_betas=(0.9, 0.99)), seed=args.seed)
    buffer, _ = demo_replay(demos, demos.task, None)
    agent.update_normalizers(buffer.data["observation"], buffer.data["desired_goal"])
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    with VecEnv(demos.task, 20) as venv:
        for step in range(1, args.steps + 1):
            loss = agent.bc_step(agent.to_batch(buffer.sample(256, rng)))
            if step % args.every == 0:
                stats = evaluate_policy(venv, agent.policy(), task_seeds("monitor", args.seed, 100))
                print(f"step {step:6d}  bc loss {loss:.4f}  success "
                      f"{stats['success_rate']:.2f}  {time.perf_counter() - start:.0f} s", flush=True)


if __name__ == "__main__":
    main()
