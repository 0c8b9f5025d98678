"""DGAIL: discriminator step, the actor loss of eq. (16), the env reward never used, CLI runs."""

import dataclasses

import numpy as np
import pytest
import torch
import torch.nn.functional as F

import dgail.envs as envs
from dgail.offpolicy import DDPGConfig

from helpers import gen_and_demo, make_trainer, metrics_rows, tiny_config, without_wall


def test_target_clip_follows_the_discriminator_reward():
    assert tiny_config().loop.ddpg.target_clip == (0.0, pytest.approx(50.0))


def test_one_discriminator_update_separates_demo_from_generator_pairs(tmp_path, demo_file):
    trainer = make_trainer(tmp_path, demo_file)
    demos = trainer.demo_buffer.sample(128, np.random.default_rng(0))
    demo = trainer.agent.to_batch(demos)
    gen_action = torch.as_tensor(np.random.default_rng(1).uniform(-1, 1, (128, 4)), dtype=torch.float32)

    def loss():
        with torch.no_grad():
            return (F.softplus(-trainer.disc.logits(demo["x"], demo["action"])).mean()
                    + F.softplus(trainer.disc.logits(demo["x"], gen_action)).mean()).item()

    before = loss()
    trainer.disc.update(demo["x"], demo["action"], demo["x"], gen_action)
    assert loss() < before


def test_actor_loss_matches_equation_16(tmp_path, demo_file):
    # lr_critic = 0: the critic step that precedes the actor step leaves Q unchanged; no D step
    # before it either (disc_updates 0), so D is the one the hand computation sees
    trainer = make_trainer(tmp_path, demo_file, zeta1=1.5, zeta2=20.0, zeta3=2.0,
                           im_rows="all", disc_updates=0, ddpg=DDPGConfig(lr_critic=0.0))
    gen, demo = gen_and_demo(trainer, demo_file)
    x = torch.cat([gen["x"], demo["x"]])  # the actor loss on both halves (actor_on_demos)
    with torch.no_grad():  # eq. (16) by hand, before the step
        mu = trainer.agent.actor(x)
        q = trainer.agent.critic(x, mu)
        d = torch.sigmoid(trainer.disc.logits(x, mu))
        expected = (-1.5 * q.mean() - 20.0 * torch.log(d).mean()
                    + 2.0 * ((mu - mu.mean(0)) ** 2).sum(-1).mean()).item()
    metrics = trainer.learn(gen, demo)
    assert metrics["loss/actor"] == pytest.approx(expected, rel=1e-5)
    assert metrics["loss/im"] == pytest.approx(-20.0 * torch.log(d).mean().item(), rel=1e-5)


def test_environment_reward_is_never_used(tmp_path, demo_file, monkeypatch):
    clean = make_trainer(tmp_path, demo_file, "clean")
    clean.train()
    real_step = envs._step_all

    def poisoned_step(env_list, actions):
        obs, reward, success = real_step(env_list, actions)
        return obs, np.full_like(reward, np.nan), success

    def no_reward(*args, **kwargs):
        raise AssertionError("DGAIL asked for the environment's reward")

    monkeypatch.setattr(envs, "_step_all", poisoned_step)
    monkeypatch.setattr(envs.RewardFn, "__call__", no_reward)
    poisoned = make_trainer(tmp_path, demo_file, "poisoned")
    poisoned.train()
    assert without_wall(metrics_rows(tmp_path / "clean")) == \
        without_wall(metrics_rows(tmp_path / "poisoned"))


def test_two_epoch_cli_run_writes_metrics_and_resumes(tmp_path, demo_file, cli):
    tiny = ["--cycles", "2", "--n-envs", "2", "--updates", "2", "--batch-size", "16",
            "--test-episodes", "2", "--buffer-episodes", "20", "--workers", "0",
            "--pretrain-steps", "20"]
    run = tmp_path / "run"
    result = cli("train", "--demos", demo_file, "--epochs", "1", *tiny, "--run-dir", run)
    assert result.exit_code == 0, result.output
    result = cli("train", "--resume", run, "--epochs", "2")
    assert result.exit_code == 0, result.output
    rows = without_wall(metrics_rows(run))
    assert [r["epoch"] for r in rows] == ["0", "1"]
    for key in ("eval/success_rate", "eval/success_ewma", "train/disc/d_demo", "train/disc/d_gen",
                "train/loss/im", "demo/success_rate", "env_steps"):
        assert key in rows[0]
    result = cli("eval", run, "--episodes", "2", "--workers", "0")
    assert result.exit_code == 0 and "success rate" in result.output


def test_dataset_for_the_wrong_task_exits_2(demo_file, cli):
    result = cli("train", "--demos", demo_file, "--env", "pick-and-place")
    assert result.exit_code == 2
    assert "push" in result.output and "pick-and-place" in result.output


def test_non_finite_loss_stops_the_run_and_keeps_the_last_good_checkpoint(tmp_path, demo_file,
                                                                           monkeypatch):
    from dgail.checkpoints import read_checkpoint
    from dgail.errors import DgailError
    from dgail.offpolicy import DDPG

    trainer = make_trainer(tmp_path, demo_file)
    trainer.loop = dataclasses.replace(trainer.loop, epochs=3)
    real_step = DDPG.critic_step
    calls = {"n": 0}

    def critic_step(self, *args, **kwargs):
        calls["n"] += 1
        metrics = real_step(self, *args, **kwargs)
        if calls["n"] > 2 * 3:  # epoch 0 = 2 cycles x 3 updates; then the critic "diverges"
            metrics["loss/critic"] = float("nan")
        return metrics

    monkeypatch.setattr(DDPG, "critic_step", critic_step)
    with pytest.raises(DgailError, match="non-finite train/loss/critic in epoch 1"):
        trainer.train()
    _, meta = read_checkpoint(tmp_path / "run" / "checkpoints" / "last.safetensors")
    assert meta["epoch"] == 1
    assert [r["epoch"] for r in without_wall(metrics_rows(tmp_path / "run"))] == ["0"]


def test_target_networks_are_updated_once_per_episode_or_once_per_cycle(tmp_path, demo_file,
                                                                        monkeypatch):
    from dgail.offpolicy import DDPG

    calls = {"n": 0}
    real = DDPG.soft_update

    def counting(self):
        calls["n"] += 1
        return real(self)

    monkeypatch.setattr(DDPG, "soft_update", counting)
    for mode, expected in (("episode", 2 * 2), ("cycle", 2)):  # 2 cycles of 2 envs
        calls["n"] = 0
        trainer = make_trainer(tmp_path, demo_file, mode, target_updates=mode)
        trainer.train()
        assert calls["n"] == expected, mode


def test_im_loss_on_demonstration_rows_only(tmp_path, demo_file):
    trainer = make_trainer(tmp_path, demo_file, im_rows="demos", disc_updates=0,
                           ddpg=DDPGConfig(lr_critic=0.0))
    gen, demo = gen_and_demo(trainer, demo_file, 8)
    with torch.no_grad():
        d = torch.sigmoid(trainer.disc.logits(demo["x"], trainer.agent.actor(demo["x"])))
    metrics = trainer.learn(gen, demo)
    assert metrics["loss/im"] == pytest.approx(-20.0 * torch.log(d).mean().item(), rel=1e-5)


def test_bc_pretraining_fits_the_demo_actions_before_epoch_0(tmp_path, demo_file, monkeypatch):
    from dgail.offpolicy import DDPG
    from dgail.loop import Callbacks

    trainer = make_trainer(tmp_path, demo_file, pretrain_steps=200)
    demo = trainer.agent.to_batch(trainer.demo_buffer.sample(256, np.random.default_rng(1)))

    def bc_error():
        with torch.no_grad():
            return (trainer.agent.actor(demo["x"]) - demo["action"]).pow(2).sum(-1).mean().item()

    before = bc_error()
    trainer.pretrain(Callbacks())
    assert bc_error() < 0.5 * before
    for net, target in ((trainer.agent.actor, trainer.agent.actor_target),
                        (trainer.agent.critic, trainer.agent.critic_target)):
        for p, tp in zip(net.parameters(), target.parameters()):
            assert torch.equal(p, tp)
    # through the loop: once, before epoch 0, reported in its row
    trainer = make_trainer(tmp_path, demo_file, "loop", pretrain_steps=20)
    trainer.loop = dataclasses.replace(trainer.loop, epochs=2)
    calls = []
    real = DDPG.bc_step
    monkeypatch.setattr(DDPG, "bc_step", lambda self, batch: calls.append(1) or real(self, batch))
    trainer.train()
    rows = without_wall(metrics_rows(tmp_path / "loop"))
    assert len(calls) == 20
    assert float(rows[0]["pretrain/steps"]) == 20 and rows[1].get("pretrain/steps", "") == ""
    # the pretrained policy is evaluated on epoch 0's monitor tasks before any exploration
    assert 0.0 <= float(rows[0]["pretrain/success_rate"]) <= 1.0


def test_critic_and_discriminator_are_frozen_in_the_actor_step(tmp_path, demo_file, monkeypatch):
    # freezing only skips weight gradients that were thrown away: the update is unchanged, and
    # after it neither the critic nor D holds gradients from the actor's loss
    import contextlib

    import dgail.discriminator
    import dgail.offpolicy

    def run(name):
        trainer = make_trainer(tmp_path, demo_file, name=name, bc_weight=10.0, disc_updates=0)
        trainer.learn(*gen_and_demo(trainer, demo_file))
        return trainer

    frozen = run("frozen")
    for module in (dgail.offpolicy, dgail.discriminator):
        monkeypatch.setattr(module, "frozen", lambda net: contextlib.nullcontext(net))
    plain = run("plain")
    for name in ("actor", "critic"):
        for p, q in zip(getattr(frozen.agent, name).parameters(), getattr(plain.agent, name).parameters()):
            assert torch.equal(p, q)
    # the critic's gradients are those of its own loss only; D got none from the IM loss
    assert all(p.requires_grad for p in frozen.agent.critic.parameters())
    assert all(p.grad is None for p in frozen.disc.net.parameters())
    assert any(p.grad is not None for p in plain.disc.net.parameters())
    assert not all(torch.equal(p.grad, q.grad) for p, q in
                   zip(frozen.agent.critic.parameters(), plain.agent.critic.parameters()))
