"""Rendering speed (run by hand on an idle machine; needs EGL, see dgail/render.py).

    .venv/bin/python bench/bench_render.py [--episodes 100] [--sizes 128,480] [--task push]

Prints, in one run: the raw env step rate (no rendering) as the baseline; replay + render
frames/s of one process at each size; a camera recording of --episodes episodes at 128 x 128
through `dgail demos record` (expert rollouts, replay-rendering in the 2 worker processes,
writing the HDF5 file) against the same recording without a camera. Target: 100 camera episodes
at 128 x 128 in <= 3 min on 2 cores.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bench_core import raw_env_rate

from dgail.checkpoints import load_expert
from dgail.data import validate_demos
from dgail.recording.experts import RecordConfig, record_demos
from dgail.envs import VecEnv, rollout, task_seeds
from dgail.render import render_episodes


def render_rate(task: str, size: int, episodes: int = 4) -> float:
    """Replay + render frames/s in this process (expert episodes)."""
    with VecEnv(task, episodes, workers=0) as venv:
        ep = rollout(venv, load_expert(task), task_seeds("heldout", 0, episodes))
    render_episodes(task, ep["seed"][:1], ep["action"][:1, :5], size=(size, size))  # warm-up
    start = time.perf_counter()
    frames = render_episodes(task, ep["seed"], ep["action"], ep["observation"],
                             size=(size, size))["default"]
    return frames.shape[0] * frames.shape[1] / (time.perf_counter() - start)


def record_time(task: str, episodes: int, cameras: tuple[str, ...]) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "demos.h5"
        start = time.perf_counter()
        record_demos(RecordConfig(task=task, n=episodes, cameras=cameras), out)
        elapsed = time.perf_counter() - start
        assert validate_demos(out) == []
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--sizes", default="128,480")
    parser.add_argument("--task", default="push")
    args = parser.parse_args()
    raw = raw_env_rate()
    print(f"raw env (1 process, random actions, no rendering): {raw:8.0f} steps/s")
    for size in (int(s) for s in args.sizes.split(",")):
        rate = render_rate(args.task, size)
        print(f"replay + render {size:4d} x {size:<4d} (1 process): {rate:8.1f} frames/s "
              f"= {rate / raw:.3f}x raw steps")
    plain = record_time(args.task, args.episodes, ())
    camera = record_time(args.task, args.episodes, ("default",))
    print(f"record {args.episodes} episodes, states only:        {plain:8.1f} s")
    print(f"record {args.episodes} episodes, camera 128 x 128:  {camera:8.1f} s = "
          f"{camera / plain:.1f}x states only (target <= 180 s for 100)")


if __name__ == "__main__":
    main()
