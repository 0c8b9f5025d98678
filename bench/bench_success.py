"""What the success bonus (`--success-reward`, dgail.success) costs per DGAIL learning update.

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_success.py [--episodes 40] [--cycles 5]

Records `--episodes` keyboard-style push demonstrations (dgail's scripted demonstrator, the
file's failures and idle steps included), builds DGAIL as `dgail train --demos FILE` does for
such a file (idle steps skipped, batch 256, the machine's matmul dtype) once without the bonus and
once with it, fills each one's replay with the demonstrations, and times `--cycles` cycles of 40
learning iterations (sampling + `learn`: D step, the classifier's step, critic, actor). The two
configurations alternate twice, so that a change of machine load shows as a spread between the
rounds; the ratio printed is with / without, per round.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import torch

from dgail.algos.dgail import DGAIL, DGAILConfig
from dgail.api import record
from dgail.configs import to_dict
from dgail.data import read_demos
from dgail.loop import LoopConfig
from dgail.defaults import SUCCESS_BONUS
from dgail.offpolicy import DDPGConfig, best_matmul_dtype
from dgail.runs import RunDir

UPDATES = 40


def ms_per_update(demos, dtype: str, success_reward: float, cycles: int, tmp: str) -> float:
    loop = LoopConfig(task="push", n_envs=2, workers=0, buffer_episodes=1000,
                      ddpg=DDPGConfig(matmul_dtype=dtype))
    config = DGAILConfig(loop=loop, batch_size=256, demo_idle="skip",
                         success_reward=success_reward).resolved()
    trainer = DGAIL(config, RunDir.create(f"{tmp}/sr{success_reward:g}-{time.time_ns()}",
                                          to_dict(config)), demos)
    episodes = demos.episode_arrays()
    trainer.replay.store(episodes)
    trainer.agent.update_normalizers(episodes["observation"], episodes["desired_goal"])

    def cycle():
        for gen, demo in trainer.sample_batches(UPDATES):
            trainer.learn(gen, demo)

    cycle()  # warm-up, not counted
    start = time.perf_counter()
    for _ in range(cycles):
        cycle()
    return (time.perf_counter() - start) / (cycles * UPDATES) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--cycles", type=int, default=5)
    args = parser.parse_args()
    torch.manual_seed(0)
    dtype = best_matmul_dtype()
    bonus = SUCCESS_BONUS
    with tempfile.TemporaryDirectory() as tmp:
        demos = read_demos(record("push", n=args.episodes, out=f"{tmp}/keyboard.h5",
                                  expert="keyboard", workers=0))
        print(f"{args.episodes} keyboard-style push demonstrations, "
              f"{100 * demos.success_rate:.0f} % successful; matmul {dtype}, "
              f"{torch.get_num_threads()} torch thread(s)")
        for round_ in (1, 2):
            base = ms_per_update(demos, dtype, 0.0, args.cycles, tmp)
            with_bonus = ms_per_update(demos, dtype, bonus, args.cycles, tmp)
            print(f"round {round_}: without the bonus {base:.2f} ms per update, with "
                  f"--success-reward {bonus:g} {with_bonus:.2f} ms: {with_bonus / base:.2f}x")


if __name__ == "__main__":
    main()
