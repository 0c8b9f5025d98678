"""Core speed benchmark (run by hand on an idle machine; prints ratios measured in this run).

    .venv/bin/python bench/bench_core.py [--sb3-steps 3000] [--cycles 3]

1. raw env steps/s: one FetchPush env in this process, random actions;
2. rollout collection steps/s: VecEnv (16 envs, 2 worker processes) with the DDPG actor + noise;
3. DDPG update time at batch 256 and 1024;
4. expert-training throughput (env steps/s) against Stable-Baselines3 DDPG + HerReplayBuffer at
   equal work: batch 256, 3x256 networks, one update per env step, HER future k=4;
5. the ceiling at that work: the update's matrix products alone (same shapes, preallocated) plus
   env stepping at the measured collection rate, as a multiple of SB3's throughput.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
import torch

from dgail.algos.ddpg_her import DDPGHER, HERConfig
from dgail.envs import VecEnv, make_env, rollout, task_seeds, task_spec
from dgail.offpolicy import DDPG, DDPGConfig, best_matmul_dtype
from dgail.runs import RunDir
from dgail.configs import to_dict
from dgail.loop import LoopConfig


def raw_env_rate(steps: int = 3000) -> float:
    env = make_env("push")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for i in range(steps):
        _, _, _, truncated, _ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        if truncated:
            env.reset(seed=i)
    return steps / (time.perf_counter() - start)


def rollout_rate(n_envs: int = 16, workers: int = 2, rollouts: int = 4) -> float:
    agent = DDPG(task_spec("push"))
    rng = np.random.default_rng(0)
    policy = agent.policy(noise_eps=0.2, random_eps=0.3, rng=rng)
    with VecEnv("push", n_envs, workers=workers) as venv:
        rollout(venv, policy, task_seeds("train", 0, n_envs))
        start = time.perf_counter()
        for i in range(rollouts):
            rollout(venv, policy, task_seeds("train", 0, n_envs, start=(i + 1) * n_envs))
        return rollouts * n_envs * 50 / (time.perf_counter() - start)


def random_sample(batch: int) -> dict[str, np.ndarray]:
    """A push-shaped replay sample of random numbers (for timing updates)."""
    rng = np.random.default_rng(0)
    sample = {"obs": rng.normal(size=(batch, 25)), "obs_next": rng.normal(size=(batch, 25)),
              "goal": rng.normal(size=(batch, 3)), "action": rng.uniform(-1, 1, (batch, 4)),
              "reward": -np.ones(batch)}
    return {k: v.astype(np.float32) for k, v in sample.items()}


def update_ms(batch: int, reps: int = 50, matmul_dtype: str = "float32",
              device: str = "cpu") -> float:
    """One DDPG update (the batch moved to `device` included), in ms."""
    agent = DDPG(task_spec("push"), DDPGConfig(matmul_dtype=matmul_dtype), device=device)
    sample = random_sample(batch)
    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    for _ in range(5):
        agent.update(agent.to_batch(sample))
    sync()
    start = time.perf_counter()
    for _ in range(reps):
        agent.update(agent.to_batch(sample))
    sync()
    return (time.perf_counter() - start) / reps * 1e3


def update_gemms(spec, hidden=(256, 256, 256), batch: int = 256) -> list[tuple[int, int, int]]:
    """(m, k, n) of every matrix product in one DDPG update of our core: target actor and
    critic forward; critic forward + backward (weight and input gradients); actor forward,
    critic forward on mu(s) and backward to its input only (the critic is frozen there), actor
    backward. SB3 additionally computes the critic's weight gradients in the actor step."""
    def layers(d_in, d_out):
        dims = [d_in, *hidden, d_out]
        return list(zip(dims[:-1], dims[1:]))

    actor = layers(spec.input_dim, spec.action_dim)
    critic = layers(spec.input_dim + spec.action_dim, 1)
    fwd = lambda net: [(batch, i, o) for i, o in net]
    wgrad = lambda net: [(i, batch, o) for i, o in net]
    igrad = lambda net: [(batch, o, i) for i, o in net[1:]] + [(batch, net[0][1], net[0][0])]
    return (fwd(actor) + fwd(critic)                                   # targets
            + fwd(critic) + wgrad(critic) + igrad(critic)[:-1]          # critic step
            + fwd(actor) + fwd(critic) + igrad(critic)                  # actor step through Q
            + wgrad(actor) + igrad(actor)[:-1])


def gemm_floor_ms(shapes, dtype=torch.float32, reps: int = 200) -> float:
    """Time of the update's matrix products alone, on preallocated tensors of the same shapes:
    a floor for any implementation of the same update on this CPU (no elementwise ops, no
    optimiser, no Python)."""
    gen = torch.Generator().manual_seed(0)
    ops = [(torch.randn(m, k, generator=gen).to(dtype), torch.randn(k, n, generator=gen).to(dtype))
           for m, k, n in shapes]
    for a, b in ops:
        torch.mm(a, b)
    best = float("inf")
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(reps // 5):
            for a, b in ops:
                torch.mm(a, b)
        best = min(best, (time.perf_counter() - start) / (reps // 5))
    return best * 1e3


def ours_throughput(cycles: int, n_envs: int = 16, matmul_dtype: str = "float32") -> float:
    """Env steps/s of DDPGHER at one update of batch 256 per env step."""
    steps_per_cycle = n_envs * 50
    config = HERConfig(loop=LoopConfig(task="push", n_envs=n_envs, workers=2, seed=0,
                                       ddpg=DDPGConfig(matmul_dtype=matmul_dtype)),
                       rollouts_per_cycle=1, updates_per_cycle=steps_per_cycle, batch_size=256)
    with tempfile.TemporaryDirectory() as tmp:
        trainer = DDPGHER(config, RunDir.create(f"{tmp}/run", to_dict(config)))
        trainer.venv = VecEnv("push", n_envs, workers=2)
        try:
            trainer.cycle()  # warm-up (first cycle also fills the buffer)
            start = time.perf_counter()
            for _ in range(cycles):
                trainer.cycle()
            elapsed = time.perf_counter() - start
        finally:
            trainer.venv.close()
    return cycles * steps_per_cycle / elapsed


def sb3_throughput(steps: int, learning_starts: int = 500) -> float:
    from stable_baselines3 import DDPG as SB3DDPG
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback

    class Clock(BaseCallback):
        def __init__(self):
            super().__init__()
            self.t0 = None

        def _on_step(self):
            if self.num_timesteps == learning_starts + 1:
                self.t0 = time.perf_counter()
            return True

    env = make_env("push")
    model = SB3DDPG("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                    replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
                    batch_size=256, learning_starts=learning_starts, train_freq=1,
                    gradient_steps=1, gamma=0.98, tau=0.05, learning_rate=1e-3,
                    policy_kwargs=dict(net_arch=[256, 256, 256]), seed=0, device="cpu")
    clock = Clock()
    model.learn(total_timesteps=learning_starts + steps, callback=clock)
    return steps / (time.perf_counter() - clock.t0)


def cpu_model() -> str:
    """The CPU's model name (Linux /proc/cpuinfo), so that a printout says where it was measured."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sb3-steps", type=int, default=3000)
    parser.add_argument("--cycles", type=int, default=3)
    parser.add_argument("--device", default="cpu",
                        help="Also time the DDPG update on this device (e.g. cuda) against the "
                             "CPU, in the same run.")
    args = parser.parse_args()
    torch.set_num_threads(2)
    print(f"CPU: {cpu_model()}; fastest matmul dtype here: {best_matmul_dtype()}")
    if args.device != "cpu":
        name = torch.cuda.get_device_name(0) if args.device.startswith("cuda") else args.device
        for batch in (256, 1024, 4096):
            cpu, dev = update_ms(batch), update_ms(batch, device=args.device)
            print(f"DDPG update, batch {batch:4d}: {args.device} ({name}) {dev:.2f} ms, cpu "
                  f"{cpu:.2f} ms (float32): cpu / {args.device} = {cpu / dev:.2f}x")
    raw = raw_env_rate()
    print(f"raw env (1 process, random actions):   {raw:8.0f} steps/s")
    coll = rollout_rate()
    print(f"rollout collection (16 envs, 2 procs): {coll:8.0f} steps/s  = {coll / raw:.2f}x raw")
    fast = best_matmul_dtype()
    for batch in (256, 1024):
        line = f"DDPG update, batch {batch:4d}:            {update_ms(batch):8.2f} ms (float32)"
        if fast != "float32":
            line += f", {update_ms(batch, matmul_dtype=fast):.2f} ms ({fast} autocast)"
        print(line)
    shapes = update_gemms(task_spec("push"))
    gflop = sum(2 * m * k * n for m, k, n in shapes) / 1e9
    floor = gemm_floor_ms(shapes)
    line = (f"GEMMs of one update, batch 256:        {floor:8.2f} ms float32 "
            f"({len(shapes)} products, {gflop:.2f} GFLOP = {gflop / floor * 1e3:.0f} GFLOP/s)")
    floor_fast = gemm_floor_ms(shapes, torch.bfloat16) if fast != "float32" else floor
    if fast != "float32":
        line += f", {floor_fast:.2f} ms {fast}"
    print(line)
    ours = ours_throughput(args.cycles)
    print(f"dgail DDPG+HER, 1 update/step, b=256:  {ours:8.1f} env steps/s (float32)")
    ours_fast = ours_throughput(args.cycles, matmul_dtype=fast) if fast != "float32" else ours
    if fast != "float32":
        print(f"dgail DDPG+HER, 1 update/step, b=256:  {ours_fast:8.1f} env steps/s ({fast})")
    try:
        sb3 = sb3_throughput(args.sb3_steps)
    except ImportError:
        print("stable-baselines3 not installed: pip install -e .")
        return
    print(f"SB3 DDPG+HER,  1 update/step, b=256:  {sb3:8.1f} env steps/s")
    print(f"ratio dgail / SB3 at equal work:       {ours / sb3:8.2f}x  float32 (target >= 3x)")
    if fast != "float32":
        print(f"ratio dgail / SB3 at equal work:       {ours_fast / sb3:8.2f}x  {fast} autocast")
    # the most any implementation could reach at this work: env steps at the collection rate
    # measured above plus the update's matrix products and nothing else
    for name, f in (("float32", floor), (fast, floor_fast))[: 1 + (fast != "float32")]:
        bound = (1.0 / sb3) / (1.0 / coll + f / 1e3)
        print(f"ceiling (env + GEMMs only) / SB3:      {bound:8.2f}x  {name}")


if __name__ == "__main__":
    main()
