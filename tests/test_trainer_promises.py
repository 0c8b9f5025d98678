"""Promises of the trainers that a broken trainer would break: adversarial runs resume exactly,
DDPG+HER learns from relabelled goals, the update's equations by hand on a few rows (TD target,
soft target update, eq. 15's reward), and the paper preset's own values."""

import numpy as np
import pytest
import torch

from dgail.checkpoints import read_checkpoint
from dgail.envs import VecEnv, task_spec
from dgail.methods import build_config
from dgail.offpolicy import DDPG, DDPGConfig

from helpers import TINY_FLAGS, gen_and_demo, make_trainer, metrics_rows, without_wall

TINY = [*TINY_FLAGS, "--updates", "3", "--batch-size", "16", "--buffer-episodes", "20"]


@pytest.mark.parametrize("method,extra", [
    ("dgail", ["--pretrain-steps", "5"]),
    ("ddpg-gail", []),
    ("ddpgfd", []),
])
def test_adversarial_and_demo_methods_resume_bit_identically(method, extra, tmp_path, demo_file,
                                                             cli):
    """Two epochs straight, and one epoch + --resume: the same weights (actor, critic, targets,
    the discriminator), optimiser moments and metrics, but for the wall clock."""
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    args = ["train", "--method", method, "--demos", demo_file, *TINY, *extra]
    assert cli(*args, "--epochs", "2", "--run-dir", straight).exit_code == 0
    assert cli(*args, "--epochs", "1", "--run-dir", resumed).exit_code == 0
    result = cli("train", "--resume", resumed, "--epochs", "2")
    assert result.exit_code == 0, result.output
    a, _ = read_checkpoint(straight / "checkpoints" / "last.safetensors")
    b, _ = read_checkpoint(resumed / "checkpoints" / "last.safetensors")
    assert a.keys() == b.keys()
    if method != "ddpgfd":
        assert any(k.startswith("module/discriminator/") for k in a)
        assert any(k.startswith("optim/discriminator/") for k in a), sorted(a)[:5]
    different = [k for k in a if not torch.equal(a[k], b[k])]
    assert not different, different[:5]
    assert without_wall(metrics_rows(straight)) == without_wall(metrics_rows(resumed))


def test_sgail_resumes_with_its_discriminator_and_ppo_state(tmp_path, demo_file, cli,
                                                           monkeypatch):
    """SGAIL's PPO restarts its envs on a resume (SB3 resets them when learning starts anew), so
    the rollouts after a resume are not a straight run's. What must carry over is the learnt
    state: the checkpoint a resume starts from holds D, its optimiser and the PPO policy, and the
    resumed run starts from exactly those (its first D update moves the saved weights, not fresh
    ones)."""
    from dgail.algos.sgail import SGAIL
    from dgail.runs import RunDir

    run = tmp_path / "run"
    args = ["train", "--method", "sgail", "--demos", demo_file, "--cycles", "1", "--n-envs", "2",
            "--test-episodes", "2", "--workers", "0", "--n-steps", "50", "--disc-updates", "2"]
    assert cli(*args, "--epochs", "1", "--run-dir", run).exit_code == 0
    saved, _ = read_checkpoint(run / "checkpoints" / "last.safetensors")
    disc_keys = [k for k in saved if k.startswith("module/discriminator/")]
    assert disc_keys and any(k.startswith("optim/discriminator/") for k in saved)
    seen = {}
    real_train = SGAIL.train

    def capture(self, *a, **k):  # the state the resumed trainer begins from
        seen["disc"] = {f"module/discriminator/{n}": p.detach().clone()
                        for n, p in self.disc.net.state_dict().items()}
        return real_train(self, *a, **k)

    monkeypatch.setattr(SGAIL, "train", capture)
    result = cli("train", "--resume", run, "--epochs", "2")
    assert result.exit_code == 0, result.output
    assert seen["disc"].keys() == set(disc_keys)
    assert all(torch.equal(seen["disc"][k], saved[k]) for k in disc_keys)
    assert len(RunDir.open(run).metrics()) == 2


def test_ddpg_her_batches_hold_relabelled_goals(tmp_path):
    """The batches a DDPG+HER cycle learns from: with her_k = 4, ~80 % of the goals are goals
    achieved later in the same episode, and the reward is recomputed for them."""
    from dgail.algos.ddpg_her import DDPGHER
    from dgail.configs import to_dict
    from dgail.runs import RunDir

    config = build_config("ddpg-her", "push", {"cycles": 1, "n_envs": 2, "test_episodes": 2,
                                               "buffer_episodes": 20, "workers": 0,
                                               "updates": 4, "batch_size": 256}, demos=None)
    trainer = DDPGHER(config, RunDir.create(tmp_path / "r", to_dict(config)))
    batches = []
    gather = trainer.replay.gather

    def recording_gather(draws, compute_reward=None):
        batch = gather(draws, compute_reward)
        batches.append(batch)
        return batch

    trainer.replay.gather = recording_gather
    with VecEnv("push", 2, workers=0) as trainer.venv:
        trainer.cycle()
    assert batches
    batch = {k: np.concatenate([b[k] for b in batches]) for k in batches[0]}
    data = trainer.replay.data
    original = data["desired_goal"][batch["episode_index"], batch["t"]]
    moved = np.abs(batch["goal"] - original).max(1) > 1e-7
    assert 0.7 < moved.mean() < 0.9, moved.mean()  # 1 - 1/(1 + 4) = 0.8
    for ep, t, goal in zip(batch["episode_index"][moved], batch["t"][moved], batch["goal"][moved]):
        later = data["achieved_goal"][ep, t + 1:]
        assert (np.abs(later - goal).max(1) < 1e-7).any()
    np.testing.assert_array_equal(batch["reward"],
                                  trainer.compute_reward(batch["ag_next"], batch["goal"]))


def _agent(**config):
    agent = DDPG(task_spec("push"), DDPGConfig(hidden=(8,), **config), seed=0)
    with torch.no_grad():  # targets unlike the online networks
        for p in (*agent.actor_target.parameters(), *agent.critic_target.parameters()):
            p.add_(torch.randn_like(p) * 0.3)
    return agent


def _rows(n=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {"x": torch.randn(n, 28, generator=g), "x_next": torch.randn(n, 28, generator=g),
            "action": torch.rand(n, 4, generator=g) * 2 - 1}


def test_td_target_is_reward_plus_gamma_target_q_of_target_action_clipped():
    agent = _agent(gamma=0.9, target_clip=(0.0, 50.0))
    batch = _rows()
    reward = torch.tensor([100.0, -100.0, 0.5, 0.2])  # the first two leave the clip's range
    with torch.no_grad():
        q_next = agent.critic_target(batch["x_next"], agent.actor_target(batch["x_next"]))
        target = torch.clamp(reward + 0.9 * q_next, 0.0, 50.0)
        expected = ((agent.critic(batch["x"], batch["action"]) - target) ** 2).mean().item()
        assert target[0] == 50.0 and target[1] == 0.0
    loss = agent.critic_step(batch, reward)["loss/critic"]
    assert loss == pytest.approx(expected, rel=1e-6)


def test_soft_target_update_moves_the_targets_a_step_of_delta_towards_the_online_networks():
    agent = _agent(polyak=0.9)
    with torch.no_grad():
        for net in (agent.actor, agent.critic):
            for p in net.parameters():
                p.fill_(1.0)
        for net in (agent.actor_target, agent.critic_target):
            for p in net.parameters():
                p.fill_(0.0)
    agent.soft_update()
    for net in (agent.actor_target, agent.critic_target):
        for p in net.parameters():  # polyak * 0 + (1 - polyak) * 1
            torch.testing.assert_close(p, torch.full_like(p, 0.1))


def test_critic_reward_is_d_of_the_policys_action_eq_15(tmp_path, demo_file, monkeypatch):
    trainer = make_trainer(tmp_path, demo_file)
    gen, demo = gen_and_demo(trainer, demo_file)
    gen["action"] = torch.full_like(gen["action"], 0.7)  # stored actions unlike any mu(s)
    demo = {**demo, "action": torch.full_like(demo["action"], -0.7)}
    seen = {}
    real = type(trainer.agent).critic_step

    def critic_step(self, batch, reward):
        with torch.no_grad():  # D after its step of this iteration, the actor before its own
            x = batch["x"]
            seen["expected"] = torch.sigmoid(trainer.disc.logits(x, self.actor(x)))
            seen["stored"] = torch.sigmoid(trainer.disc.logits(x, batch["action"]))
        seen["reward"] = reward.clone()
        return real(self, batch, reward)

    monkeypatch.setattr(type(trainer.agent), "critic_step", critic_step)
    trainer.learn(gen, demo)
    torch.testing.assert_close(seen["reward"], seen["expected"])
    assert not torch.allclose(seen["reward"], seen["stored"], atol=1e-4)


def test_the_paper_presets_own_values():
    config = build_config("dgail", "push", {}, demos="demos.h5", preset="paper")
    assert (config.zeta1, config.zeta2, config.zeta3) == (1.0, 20.0, 1.0)
    assert config.num_demos == 1000
    assert (config.noise_eps, config.random_eps) == (0.2, 0.0)
    assert config.disc.adam_betas == (0.9, 0.99) and config.disc.lr == 2e-3
    assert config.disc_updates == 1 and config.reward_action == "policy"
    assert config.disc_gen_action == "stored" and config.disc.log_eps == 0.0
    assert config.disc.reward_form == "d" and config.im_rows == "all"
    assert config.actor_on_demos is False and config.action_loss_mean == "policy"
    assert config.bc_weight == 0 and config.pretrain_steps == 0 and config.demo_ratio == 1.0
    assert (config.updates_per_cycle, config.batch_size, config.loop.n_envs,
            config.loop.cycles_per_epoch) == (40, 384, 3, 50)
    ddpg = config.loop.ddpg
    assert (ddpg.lr_actor, ddpg.lr_critic, ddpg.gamma, ddpg.polyak) == (1e-3, 1e-3, 0.98, 0.95)
    assert ddpg.adam_betas == (0.9, 0.99) and ddpg.norm_clip == 5 and ddpg.clip_obs == 200
    assert ddpg.input_frame == "absolute" and config.target_updates == "cycle"
    resolved = config.resolved().loop.ddpg.target_clip  # D in [0, 1]: returns in [0, 1/(1-g)]
    assert resolved == (0.0, pytest.approx(50.0))
    her = build_config("ddpg-her", "push", {}, preset="paper")
    assert (her.noise_eps, her.random_eps, her.her_k, her.action_l2) == (0.2, 0.3, 4, 1.0)


def test_early_stop_on_the_monitor_ewma_is_recorded_and_resumes(tmp_path, demo_file, cli,
                                                                 monkeypatch):
    """--until-success T --patience P stops after the P-th epoch in a row with EWMA >= T, says
    why in config.json and the printout; --resume --epochs N trains on past it."""
    import json

    from dgail.loop import Trainer

    scores = iter([0.2, 0.99, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    real = Trainer.evaluate

    def scripted(self):  # the monitor's success, scripted: the EWMA crosses 0.3 at epoch 2
        return {**real(self), "eval/success_rate": next(scores)}

    monkeypatch.setattr(Trainer, "evaluate", scripted)
    run = tmp_path / "run"
    result = cli("train", "--demos", demo_file, *TINY, "--pretrain-steps", "0", "--epochs", "8",
                 "--until-success", "0.3", "--patience", "2", "--run-dir", run)
    assert result.exit_code == 0, result.output
    rows = without_wall(metrics_rows(run))
    ewma = [float(r["eval/success_ewma"]) for r in rows]
    assert ewma[1] < 0.3 <= ewma[2] <= ewma[3] and len(rows) == 4  # epochs 2, 3
    stopped = json.loads((run / "config.json").read_text())["stopped"]
    assert stopped["epoch"] == 3 and stopped["of_epochs"] == 8
    assert "stopped after epoch 3 of 8" in result.output
    result = cli("train", "--resume", run)  # as it was (e.g. after a crash): nothing more to do
    assert result.exit_code == 0, result.output
    assert len(metrics_rows(run)) == 4 and "stopped after epoch 3 of 8" in result.output
    result = cli("train", "--resume", run, "--epochs", "8")
    assert result.exit_code == 0, result.output
    assert len(metrics_rows(run)) == 8
    assert "stopped" not in json.loads((run / "config.json").read_text())
    assert json.loads((run / "config.json").read_text())["loop"]["until_success"] == 0.3


def test_early_stop_is_the_default_of_dgail_train_without_epochs_or_preset():
    from dgail.defaults import early_stop

    assert early_stop("dgail", None, None, None) == 0.95
    assert early_stop("dgail", None, 50, None) is None  # a length asked for: all of it
    assert early_stop("dgail", "paper", None, None) is None
    assert early_stop("bc", None, None, None) is None
    assert early_stop("dgail", None, None, 0.0) is None  # --until-success 0: off
    assert early_stop("ddpgfd", None, 40, 0.9) == 0.9


def test_a_training_refused_at_its_start_leaves_no_run_behind(tmp_path, demo_file, cli):
    # the trainer refuses the demonstrations (more asked for than the file holds): exit 2, and
    # the run directory it was to write is not left half made, so the same command can be rerun
    run = tmp_path / "run"
    result = cli("train", "--demos", demo_file, "--num-demos", "7", "--epochs", "1",
                 "--workers", "0", "--run-dir", run)
    assert result.exit_code == 2 and "holds only 6 episodes" in result.output
    assert not run.exists()
    # a directory the user made is kept, with what it held, and only what was created goes
    run.mkdir()
    (run / "notes.txt").write_text("mine")
    result = cli("train", "--demos", demo_file, "--num-demos", "7", "--epochs", "1",
                 "--workers", "0", "--run-dir", run)
    assert result.exit_code == 2
    assert sorted(p.name for p in run.iterdir()) == ["notes.txt"]
