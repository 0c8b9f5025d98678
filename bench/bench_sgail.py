"""SGAIL overhead benchmark (run by hand on an idle machine; prints the ratio measured in this run).

    .venv/bin/python bench/bench_sgail.py [--iterations 3] [--demos demos/push.h5]

Plain Stable-Baselines3 PPO on FetchPush (the env's reward, the same flattened normalised input,
same networks, n_steps, envs and PPO settings) against dgail's `sgail` cycle (the same PPO with the
discriminator's reward and a discriminator refit after every rollout), timed over the same number
of PPO iterations. Target: the discriminator adds little overhead (ratio close to 1).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import torch

from dgail.algos.sgail import SGAIL
from dgail.configs import to_dict
from dgail.data import load_demos
from dgail.envs import single_torch_thread
from dgail.runs import RunDir
from dgail.methods import build_config, default_demos


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--demos", default=None)
    args = parser.parse_args()
    demos = load_demos(args.demos or default_demos("push"), task="push")
    config = build_config("sgail", "push", {"workers": 0}, demos="bench")
    with tempfile.TemporaryDirectory() as tmp:
        trainer = SGAIL(config, RunDir.create(f"{tmp}/run", to_dict(config)), demos)
        steps = config.n_steps * config.loop.n_envs
        model = trainer.agent.model
        plain_env = trainer.agent.venv.venv  # the same envs without the discriminator's reward
        model.set_env(plain_env)
        with single_torch_thread(True):
            model.learn(steps, reset_num_timesteps=False)  # warm-up
            start = time.perf_counter()
            for _ in range(args.iterations):
                model.learn(steps, reset_num_timesteps=False)
            plain = (time.perf_counter() - start) / args.iterations
        model.set_env(trainer.agent.venv)
        trainer.cycle()  # warm-up
        start = time.perf_counter()
        for _ in range(args.iterations):
            trainer.cycle()
        sgail = (time.perf_counter() - start) / args.iterations
    print(f"torch {torch.__version__}, {steps} env steps per PPO iteration")
    print(f"plain SB3 PPO (env reward)   {plain:6.2f} s/iteration  {steps / plain:7.0f} steps/s")
    print(f"dgail sgail (D reward+refit) {sgail:6.2f} s/iteration  {steps / sgail:7.0f} steps/s")
    print(f"overhead ratio sgail / plain PPO: {sgail / plain:.2f}x")


if __name__ == "__main__":
    main()
