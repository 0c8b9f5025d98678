"""dgail's `--bc-demos successful`: its BC term and pretraining clone only the episodes the file
records as successful, while D, the critic and the success bonus learn from all; on real
keyboard-style push demonstrations (some fail)."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from dgail.algos.dgail import DGAIL, DGAILConfig
from dgail.configs import to_dict
from dgail.data import read_demos
from dgail.errors import DgailError
from dgail.loop import LoopConfig
from dgail.runs import RunDir

ODD_ACTION = np.array([1.0, -1.0, 1.0, -1.0], np.float32)


@pytest.fixture(scope="module")
def keyboard_file(tmp_path_factory):
    """Twelve real push episodes of the keyboard-style demonstrator (some fail)."""
    from dgail.data.record import RecordConfig, record_demos

    path = tmp_path_factory.mktemp("kbd") / "keyboard.h5"
    return record_demos(RecordConfig("push", 12, expert="keyboard", n_envs=12, workers=0), path)


def _odd_failures(demos):
    """The same episodes, each failed one commanding ODD_ACTION at every step."""
    actions = demos.actions.copy()
    actions[demos.success == 0] = ODD_ACTION
    return dataclasses.replace(demos, actions=actions)


def _trainer(tmp_path, demos, name="run", **kw):
    loop = LoopConfig(task="push", epochs=1, cycles_per_epoch=1, n_envs=2, workers=0,
                      test_episodes=2, buffer_episodes=20, seed=0)
    config = DGAILConfig(loop=loop, updates_per_cycle=4, batch_size=128, **kw).resolved()
    return DGAIL(config, RunDir.create(tmp_path / name, to_dict(config)), demos)


def _distance_to_odd(trainer, demos):
    """Mean distance of the actor's actions from ODD_ACTION on the failed episodes' states."""
    failed = demos.success == 0
    x = trainer.agent.preprocess(demos.observations[failed][:, :-1].reshape(-1, 25),
                                 demos.desired_goals[failed][:, :-1].reshape(-1, 3))
    with torch.no_grad():
        return float((trainer.agent.actor(x) - torch.as_tensor(ODD_ACTION)).norm(dim=-1).mean())


def test_pretraining_clones_only_the_successful_episodes(tmp_path, keyboard_file):
    demos = _odd_failures(read_demos(keyboard_file))
    assert 0 < (demos.success == 0).sum() < demos.n_episodes
    distance = {}
    for which in ("all", "successful"):
        torch.manual_seed(0)
        trainer = _trainer(tmp_path, demos, name=which, bc_demos=which, pretrain_steps=300)
        trainer.pretrain(callbacks=type("Quiet", (), {"on_pretrain": lambda *a: None})())
        distance[which] = _distance_to_odd(trainer, demos)
    # cloning every episode pulls the actor towards the failures' odd action; cloning the
    # successful ones leaves it where the keyboard-style demonstrator's own actions are
    assert distance["all"] < 0.6 * distance["successful"], distance


def test_the_bc_term_ignores_failed_episodes_and_the_rest_learns_from_all(tmp_path,
                                                                           keyboard_file):
    demos = read_demos(keyboard_file)
    torch.manual_seed(0)
    trainer = _trainer(tmp_path, demos, bc_demos="successful", bc_weight=1000.0)
    trainer.replay.store(dict(trainer.demo_buffer.data))
    gen, demo = trainer.sample_batches(1)[0]
    kept = demo["bc_mask"]
    assert 0 < kept.sum() < len(kept)  # rows of both kinds drawn, for D and the critic alike
    batch = trainer.joined(gen, demo)
    trainer.demo_rows, trainer.demo_mask = len(demo["x"]), kept
    bc = trainer.actor_terms[-1]
    with torch.no_grad():
        pi = trainer.agent.actor(batch["x"])
        loss, _ = bc(trainer.agent, batch, pi)
        # the failed rows' actions changed: the same loss
        odd = {**batch, "action": batch["action"].clone()}
        rows = torch.arange(len(pi))[len(gen["x"]):][kept == 0]
        odd["action"][rows] = torch.as_tensor(ODD_ACTION)
        assert torch.equal(bc(trainer.agent, odd, pi)[0], loss)
        # the mean squared error over the kept rows, times the BC weight
        demo_pi, demo_a = pi[len(gen["x"]):], batch["action"][len(gen["x"]):]
        by_hand = trainer.config.bc_weight * ((demo_pi - demo_a) ** 2).sum(-1)[kept > 0].mean()
        torch.testing.assert_close(loss, by_hand)
    metrics = trainer.learn(gen, demo)  # a whole iteration runs with it
    assert np.isfinite(float(metrics["loss/bc"]))


def test_bc_demos_settings_and_bad_input(tmp_path, keyboard_file, cli):
    with pytest.raises(DgailError, match="bc_demos must be one of"):
        DGAILConfig(bc_demos="best")
    demos = read_demos(keyboard_file)
    none = dataclasses.replace(demos, success=np.zeros_like(demos.success))
    with pytest.raises(DgailError, match=f"{demos.path}.*none of the 12 used is"):
        _trainer(tmp_path, none, bc_demos="successful")
    tiny = ["--cycles", "1", "--n-envs", "2", "--updates", "3", "--batch-size", "16",
            "--test-episodes", "2", "--buffer-episodes", "20", "--workers", "0",
            "--pretrain-steps", "10", "--epochs", "1"]
    run = tmp_path / "cli-run"
    result = cli("train", "--demos", keyboard_file, *tiny, "--run-dir", run,
                 "--bc-demos", "successful")
    assert result.exit_code == 0, result.output
    assert json.loads((run / "config.json").read_text())["bc_demos"] == "successful"
    result = cli("train", "--demos", keyboard_file, *tiny, "--run-dir", tmp_path / "bad",
                 "--bc-demos", "best")
    assert result.exit_code == 2 and "bc_demos" in result.output
    assert not (tmp_path / "bad").exists()
    result = cli("train", "--method", "ddpg-gail", "--demos", keyboard_file, *tiny,
                 "--run-dir", tmp_path / "gail", "--bc-demos", "successful")
    assert result.exit_code == 2, result.output  # a method without a BC term refuses it
