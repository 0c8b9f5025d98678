"""The compiled learning iteration (`--compile`, dgail.fused) against the eager one (run by hand;
prints times measured in this run, interleaved rounds in one process).

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_compile.py [--batch 384] [--rounds 3]

For DDPG+HER (`update`) and DGAIL (`learn`: D step, critic and actor on 2 x batch rows, the
paper preset's eq. 16), each built three ways on the same replay of scripted push episodes:
eager float32, eager bfloat16 autocast (the CLI's default on CPUs with AMX), compiled float32,
compiled bfloat16; each ratio is against eager float32 in the same round.
Also the compilation time and the update's matrix products alone (`bench_core.gemm_floor_ms`,
DDPG shapes).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
import torch

from bench_core import gemm_floor_ms, update_gemms

from dgail.configs import to_dict
from dgail.data import read_demos
from dgail.data.hdf5 import write_demos
from dgail.envs import VecEnv, rollout, task_seeds, task_spec
from dgail.methods import build_config
from dgail.offpolicy import split_batch
from dgail.runs import RunDir

PAPER_DGAIL = {"actor_on_demos": False, "im_rows": "all", "bc_weight": 0.0, "pretrain_steps": 0}
VARIANTS = {"eager float32": {"matmul_dtype": "float32"},
            "eager bfloat16": {"matmul_dtype": "bfloat16"},
            "compiled float32": {"matmul_dtype": "float32", "compile_updates": True},
            "compiled bfloat16": {"matmul_dtype": "bfloat16", "compile_updates": True}}


def scripted_demos(path: str) -> str:
    def reach(obs, goal):
        return np.clip(np.concatenate([10 * (obs[:, 3:6] - obs[:, :3]),
                                       np.zeros((len(obs), 1))], axis=1), -1, 1).astype(np.float32)

    with VecEnv("push", 20, workers=0) as venv:
        episodes = rollout(venv, reach, task_seeds("record", 0, 20))
    return str(write_demos(path, episodes, {"task": "push", "env_id": "FetchPush-v4"}))


def make(method: str, options: dict, demos_path: str, tmp: str, name: str):
    base = {"n_envs": 2, "workers": 0, "buffer_episodes": 40, **options}
    if method == "dgail":
        from dgail.algos.dgail import DGAIL

        config = build_config("dgail", "push", {**base, **PAPER_DGAIL}, demos="x").resolved()
        trainer = DGAIL(config, RunDir.create(f"{tmp}/{name}", to_dict(config)),
                        read_demos(demos_path))
    else:
        from dgail.algos.ddpg_her import DDPGHER

        config = build_config("ddpg-her", "push", base)
        trainer = DDPGHER(config, RunDir.create(f"{tmp}/{name}", to_dict(config)))
    episodes = read_demos(demos_path).episode_arrays()
    trainer.replay.store({k: episodes[k] for k in trainer.replay.data})
    trainer.agent.update_normalizers(episodes["observation"], episodes["desired_goal"])
    return trainer


def iterations(trainer, method: str, n: int):
    """A callable running n learning iterations on batches sampled beforehand."""
    if method == "dgail":
        pairs = trainer.sample_batches(n)
        return lambda: [trainer.learn(gen, demo) for gen, demo in pairs]
    batches = split_batch(trainer.agent.to_batch(trainer.sample_batch(n)), n)
    return lambda: [trainer.update(batch) for batch in batches]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--batch", type=int, default=384)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=40)
    args = parser.parse_args()
    floor = gemm_floor_ms(update_gemms(task_spec("push"), batch=args.batch))
    print(f"matrix products of one DDPG update, batch {args.batch}: {floor:.2f} ms (float32)")
    with tempfile.TemporaryDirectory() as tmp:
        demos_path = scripted_demos(f"{tmp}/demos.h5")
        for method in ("ddpg-her", "dgail"):
            runs = {}
            for name, options in VARIANTS.items():
                trainer = make(method, {**options, "batch_size": args.batch}, demos_path, tmp,
                               f"{method}-{len(runs)}")
                run = iterations(trainer, method, args.iterations)
                start = time.perf_counter()
                run()  # warm-up; compiles the compiled one
                if "compiled" in name:
                    print(f"{method}, {name}: compilation and the first {args.iterations} "
                          f"iterations {time.perf_counter() - start:.1f} s")
                runs[name] = run
            for r in range(args.rounds):
                times = {}
                for name, run in runs.items():
                    start = time.perf_counter()
                    run()
                    times[name] = (time.perf_counter() - start) / args.iterations * 1e3
                ref = times["eager float32"]
                print(f"{method} round {r + 1}: " + ", ".join(
                    f"{name} {ms:.2f} ms ({ref / ms:.2f}x)" for name, ms in times.items()))


if __name__ == "__main__":
    main()
