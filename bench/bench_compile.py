"""Would compiling the whole update pay? (run by hand; prints times measured in this run)

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_compile.py [--reps 100]

One DDPG+HER update at batch 256 three ways, interleaved in one process: the project's update
(`DDPG.update`: autograd + fused Adam), the same arithmetic written functionally (torch.func
gradients of the critic and actor losses, Adam by hand), and that functional update compiled
whole by `torch.compile` (one graph: target, both losses, both backward passes, both Adam steps).
The matrix products alone (`bench_core.gemm_floor_ms`) are the floor. A scratch measurement, not
a code path of the project: the compiled function is not used in training.
"""

from __future__ import annotations

import argparse
import time

import torch
from torch.func import grad_and_value

from bench_core import gemm_floor_ms, random_sample, update_gemms

from dgail.envs import task_spec
from dgail.offpolicy import DDPG, DDPGConfig


def mlp(params, x):
    n = len(params) // 2
    for i in range(n):
        x = torch.addmm(params[2 * i + 1], x, params[2 * i].t())
        if i < n - 1:
            x = torch.relu(x)
    return x


def actor(params, x):
    return torch.tanh(mlp(params, x))


def critic(params, x, a):
    return mlp(params, torch.cat([x, a], -1)).squeeze(-1)


def adam_(params, grads, m, v, t, lr=1e-3, b1=0.9, b2=0.999, eps=1e-8):
    c1, c2 = 1 - b1 ** t, 1 - b2 ** t
    for p, g, mi, vi in zip(params, grads, m, v):
        mi.mul_(b1).add_(g, alpha=1 - b1)
        vi.mul_(b2).addcmul_(g, g, value=1 - b2)
        p.sub_(lr * (mi / c1) / ((vi / c2).sqrt() + eps))


def functional_update(a, c, a_t, c_t, ma, va, mc, vc, t, x, x_next, action, reward):
    with torch.no_grad():
        target = (reward + 0.98 * critic(c_t, x_next, actor(a_t, x_next))).clamp(-50.0, 0.0)
    grads, critic_loss = grad_and_value(lambda p: ((critic(p, x, action) - target) ** 2).mean())(c)
    with torch.no_grad():
        adam_(c, grads, mc, vc, t)

    def actor_loss(p):
        pi = actor(p, x)
        return -critic(c, x, pi).mean() + (pi ** 2).mean()

    grads, loss = grad_and_value(actor_loss)(a)
    with torch.no_grad():
        adam_(a, grads, ma, va, t)
    return critic_loss, loss


def best_ms(fn, reps: int) -> float:
    best = float("inf")
    for _ in range(4):
        start = time.perf_counter()
        for _ in range(reps // 4):
            fn()
        best = min(best, (time.perf_counter() - start) / (reps // 4))
    return best * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reps", type=int, default=100)
    args = parser.parse_args()
    spec = task_spec("push")
    agent = DDPG(spec, DDPGConfig())
    batch = agent.to_batch(random_sample(256))
    copy = lambda net: [p.detach().clone() for p in net.parameters()]
    nets = [copy(agent.actor), copy(agent.critic), copy(agent.actor_target),
            copy(agent.critic_target)]
    moments = [[torch.zeros_like(p) for p in nets[i]] for i in (0, 0, 1, 1)]
    step = [0]

    def args_():
        step[0] += 1
        return (*nets, *moments, float(step[0]), batch["x"], batch["x_next"], batch["action"],
                batch["reward"])

    start = time.perf_counter()
    compiled = torch.compile(functional_update)
    for _ in range(3):
        compiled(*args_())
    print(f"compile: {time.perf_counter() - start:.1f} s")
    floor = gemm_floor_ms(update_gemms(spec))
    print(f"matrix products alone: {floor:.2f} ms")
    runs = {"DDPG.update (autograd + fused Adam)": lambda: agent.update(batch),
            "functional, eager": lambda: functional_update(*args_()),
            "functional, torch.compile": lambda: compiled(*args_())}
    for round_ in range(3):
        line = ", ".join(f"{name} {best_ms(fn, args.reps):.2f} ms" for name, fn in runs.items())
        print(f"round {round_ + 1}: {line}")


if __name__ == "__main__":
    main()
