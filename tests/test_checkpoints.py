
import numpy as np
import pytest

from dgail.checkpoints import PolicyCheckpoint, policy_meta, save_checkpoint
from dgail.envs import task_spec
from dgail.errors import DgailError
from dgail.offpolicy import DDPG


def make_agent(task="push", seed=3):
    agent = DDPG(task_spec(task), seed=seed)
    rng = np.random.default_rng(seed)
    agent.update_normalizers(rng.normal(size=(100, agent.spec.obs_dim)),
                             rng.normal(size=(100, agent.spec.goal_dim)))
    return agent


def test_round_trip_gives_identical_actions(tmp_path):
    agent = make_agent()
    path = save_checkpoint(tmp_path / "p.safetensors", policy_meta(agent, {"kind": "policy"}),
                           {"actor": agent.actor})
    loaded = PolicyCheckpoint(path, task="push")
    rng = np.random.default_rng(0)
    obs, goal = rng.normal(size=(32, 25)).astype(np.float32), rng.normal(size=(32, 3)).astype(np.float32)
    np.testing.assert_array_equal(loaded.act(obs, goal), agent.act(obs, goal))


def test_checkpoint_for_another_task_is_refused(tmp_path, cli):
    agent = make_agent()
    path = save_checkpoint(tmp_path / "p.safetensors", policy_meta(agent), {"actor": agent.actor})
    with pytest.raises(DgailError, match="for task 'push', not 'pick-and-place'"):
        PolicyCheckpoint(path, task="pick-and-place")
    result = cli("expert", "eval", "--env", "pick-and-place", "--expert", path, "--episodes", "2")
    assert result.exit_code == 2
    assert "push" in result.output and len(result.output.strip().splitlines()) == 1


def test_checkpoint_of_another_shape_is_refused(tmp_path):
    agent = make_agent()
    meta = policy_meta(agent)
    meta["architecture"]["hidden"] = [64, 64]
    path = save_checkpoint(tmp_path / "p.safetensors", meta, {"actor": agent.actor})
    with pytest.raises(DgailError, match="shape"):
        PolicyCheckpoint(path, task="push")


def test_not_a_checkpoint(tmp_path, cli):
    bad = tmp_path / "junk.safetensors"
    bad.write_bytes(b"\x80\x04not a safetensors file")
    with pytest.raises(DgailError, match="not a safetensors checkpoint"):
        PolicyCheckpoint(bad)
    result = cli("expert", "eval", "--expert", bad, "--episodes", "2")
    assert result.exit_code == 2 and "junk.safetensors" in result.output
    assert bad.read_bytes() == b"\x80\x04not a safetensors file"  # input left intact
