"""Run a policy exported with `dgail export RUN --onnx policy.onnx` on its Fetch task, with
nothing but gymnasium, gymnasium-robotics, numpy and onnxruntime (no torch, no dgail):

    pip install gymnasium gymnasium-robotics numpy onnxruntime
    python run_onnx_policy.py policy.onnx --episodes 20

prints the success rate (the share of episodes whose last step meets the goal, the Fetch
convention). The tasks are the env's reset seeds --first-seed, --first-seed + 1, ...; the
default, 1500000000, is where `dgail eval POLICY --seed 0` starts its held-out tasks, so both
score a policy on the same tasks.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import gymnasium_robotics
import numpy as np
import onnxruntime as ort

HELDOUT_FIRST_SEED = 1_500_000_000
INPUTS = ("observation", "achieved_goal", "desired_goal")


def load(path: str) -> tuple[ort.InferenceSession, dict[str, str]]:
    """The graph's onnxruntime InferenceSession (CPU, one thread: a batch of one is fastest so)
    and its metadata."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    runtime = ort.InferenceSession(path, options, providers=["CPUExecutionProvider"])
    return runtime, runtime.get_modelmeta().custom_metadata_map


def run(path: str, episodes: int = 20, first_seed: int = HELDOUT_FIRST_SEED,
        env_id: str | None = None) -> list[bool]:
    """Per episode: is the goal met at its last step?"""
    runtime, meta = load(path)
    gym.register_envs(gymnasium_robotics)
    env = gym.make(env_id or meta["env_id"])
    successes = []
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=first_seed + i)
            terminated = truncated = False
            info = {}
            while not (terminated or truncated):
                feed = {k: np.asarray(obs[k], np.float32)[None] for k in INPUTS}
                action = runtime.run(["action"], feed)[0][0]
                obs, _, terminated, truncated, info = env.step(action)
            successes.append(bool(info["is_success"] > 0.5))
    finally:
        env.close()
    return successes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policy", help="The .onnx file written by `dgail export --onnx`.")
    parser.add_argument("--episodes", type=int, default=20, help="Episodes to run (20).")
    parser.add_argument("--first-seed", type=int, default=HELDOUT_FIRST_SEED,
                        help=f"Reset seed of the first episode ({HELDOUT_FIRST_SEED}: dgail's "
                             "held-out tasks of --seed 0).")
    parser.add_argument("--env", default=None, help="Gymnasium env id (default: the one in the "
                                                    "file's metadata).")
    args = parser.parse_args()
    _, meta = load(args.policy)
    successes = run(args.policy, args.episodes, args.first_seed, args.env)
    print(f"{meta.get('method', 'policy')} policy on {args.env or meta['env_id']}: "
          f"success rate {np.mean(successes):.3f} ({sum(successes)} of {len(successes)} "
          f"episodes, reset seeds {args.first_seed}..{args.first_seed + len(successes) - 1})")


if __name__ == "__main__":
    main()
