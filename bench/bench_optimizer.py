"""A/B of the DDPG update's Adam implementation, in one process (run by hand on an idle machine).

    .venv/bin/python bench/bench_optimizer.py [--batch 256] [--rounds 5] [--reps 30]

Three agents with the same networks differ only in Adam: PyTorch's per-tensor loop (the default
on CPU), `foreach=True`, and the fused CPU kernel that `dgail.nets.adam` uses. Rounds interleave
the three so that a noisy VM affects them alike; prints ms per update and the ratio to the loop.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from bench_core import random_sample  # bench/ is on sys.path when run as a script
from dgail.envs import task_spec
from dgail.offpolicy import DDPG


def agent_with(kind: str) -> DDPG:
    agent = DDPG(task_spec("push"))
    kw = {"loop": {"foreach": False}, "foreach": {"foreach": True}, "fused": {"fused": True}}[kind]
    agent.actor_opt = torch.optim.Adam(agent.actor.parameters(), 1e-3, **kw)
    agent.critic_opt = torch.optim.Adam(agent.critic.parameters(), 1e-3, **kw)
    return agent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--reps", type=int, default=30)
    args = parser.parse_args()
    torch.set_num_threads(2)
    b = args.batch
    agents = {k: agent_with(k) for k in ("loop", "foreach", "fused")}
    batch = agents["loop"].to_batch(random_sample(b))
    for agent in agents.values():
        for _ in range(10):
            agent.update(batch)
    times = {k: [] for k in agents}
    for _ in range(args.rounds):
        for kind, agent in agents.items():
            start = time.perf_counter()
            for _ in range(args.reps):
                agent.update(batch)
            times[kind].append((time.perf_counter() - start) / args.reps * 1e3)
    base = min(times["loop"])
    for kind, t in times.items():
        print(f"Adam {kind:8s} batch {b}: best {min(t):6.2f} ms, median {np.median(t):6.2f} ms "
              f"per update   loop / this = {base / min(t):.2f}x")


if __name__ == "__main__":
    main()
