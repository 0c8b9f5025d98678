"""Flushing subnormal floats (nets.flush_denormals, on while training) is a speed-up only: the
simulation and the learning updates give the same numbers with it as without."""

import copy

import numpy as np
import pytest
import torch

from dgail.checkpoints import load_expert
from dgail.envs import VecEnv, rollout, task_seeds, task_spec
from dgail.offpolicy import DDPG, DDPGConfig


@pytest.fixture
def denormals_kept():
    torch.set_flush_denormal(False)
    yield
    torch.set_flush_denormal(True)


@pytest.mark.parametrize("task", ["push", "pick-and-place"])
def test_mujoco_rollouts_are_identical_with_denormals_flushed(task, denormals_kept):
    runs = []
    for flush in (False, True):
        torch.set_flush_denormal(flush)
        with VecEnv(task, 10, workers=0) as venv:
            runs.append(rollout(venv, load_expert(task), task_seeds("heldout", 3, 10)))
    for key in runs[0]:
        np.testing.assert_array_equal(runs[0][key], runs[1][key], err_msg=key)


def test_updates_from_subnormal_adam_moments_match_with_denormals_flushed(denormals_kept):
    """The state that made Adam slow: many moments in the subnormal range (weights whose
    gradient is ~0). Five updates with and without flushing: same losses and parameters."""
    agent = DDPG(task_spec("push"), DDPGConfig(adam_betas=(0.9, 0.99)), seed=1)
    rng = np.random.default_rng(0)
    sample = {"obs": rng.normal(size=(256, 25)), "obs_next": rng.normal(size=(256, 25)),
              "goal": rng.normal(size=(256, 3)), "action": rng.uniform(-1, 1, (256, 4)),
              "reward": -np.ones(256)}
    agent.update_normalizers(sample["obs"], sample["goal"])
    batch = agent.to_batch({k: v.astype(np.float32) for k, v in sample.items()})
    agent.update(batch)
    tiny = torch.finfo(torch.float32).tiny
    for opt in agent.optimizers().values():
        for state in opt.state.values():
            mask = torch.rand(state["exp_avg"].shape, generator=torch.Generator().manual_seed(2))
            state["exp_avg"][mask < 0.3] = tiny / 64
            state["exp_avg_sq"][mask < 0.3] = tiny / 4096
    results = []
    for flush in (False, True):
        torch.set_flush_denormal(flush)
        run = copy.deepcopy(agent)
        losses = [run.update(batch) for _ in range(5)]
        results.append((losses, {n: m.state_dict() for n, m in run.modules().items()}))
    (losses_kept, nets_kept), (losses_flushed, nets_flushed) = results
    assert losses_kept == losses_flushed
    for name, state in nets_kept.items():
        for key, value in state.items():
            torch.testing.assert_close(value, nets_flushed[name][key], rtol=0, atol=1e-7)
