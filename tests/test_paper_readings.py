"""The readings of eqs. (12) and (16) and Algorithm 1 the paper leaves open (docs/methods.md,
"--preset paper"): a saturating -log D (`--log-eps`), D's generator pairs from mu(s)
(`--disc-gen-action policy`), one minibatch and its reward per cycle (`--minibatch-per cycle`),
and success at any step beside success at the last step."""

import json

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from dgail.discriminator import DiscriminatorConfig, neg_log_d, reward_from_logit
from dgail.evaluation import evaluate_policy
from dgail.envs import VecEnv, task_seeds
from dgail.errors import DgailError
from dgail.methods import build_config

from helpers import gen_and_demo, make_trainer


def test_saturating_log_has_no_gradient_below_its_threshold_and_is_exact_above():
    eps = 1e-8
    threshold = float(np.log(eps / (1 - eps)))  # -18.42
    logit = torch.tensor([-60.0, -30.0, -19.0, -18.0, -5.0, 0.0, 3.0], requires_grad=True)
    loss = neg_log_d(logit, eps)
    loss.sum().backward()
    below, above = logit.detach() < threshold, logit.detach() > threshold
    assert torch.all(logit.grad[below] == 0)
    assert loss[below].detach().numpy() == pytest.approx(np.full(int(below.sum()), -np.log(eps)),
                                                         rel=1e-6)
    exact = F.softplus(-logit.detach())
    torch.testing.assert_close(loss[above].detach(), exact[above])
    torch.testing.assert_close(logit.grad[above], -torch.sigmoid(-logit.detach())[above])
    # eps = 0 is the exact softplus everywhere: the gradient never vanishes
    exact_loss = neg_log_d(logit.detach().requires_grad_(True))
    torch.testing.assert_close(exact_loss, exact)
    # the log-odds reward is clipped the same way, the 'd' reward not at all
    clipped = reward_from_logit(torch.tensor([-40.0, 40.0]), "logit", log_eps=eps)
    torch.testing.assert_close(clipped, torch.tensor([threshold, -threshold]))
    torch.testing.assert_close(reward_from_logit(torch.tensor([-40.0]), "d", log_eps=eps),
                               torch.sigmoid(torch.tensor([-40.0])))


def _im_loss(trainer, batch, pi):
    """The trainer's IM loss on `batch` (the actor's rows, all exploration) and pi = mu(s)."""
    from dgail.dgail_losses import im_term

    return im_term(trainer.settings, lambda: 0)(trainer.nets, batch, pi)


def test_the_im_loss_reads_the_saturating_log(tmp_path, demo_file):
    trainer = make_trainer(tmp_path, demo_file, disc=DiscriminatorConfig(log_eps=1e-8))
    gen, _ = gen_and_demo(trainer, demo_file)
    with torch.no_grad():  # D's output bias: half the rows hopeless (logit ~ -50), half not
        trainer.disc.net.net[-1].bias.fill_(-50.0)
    pi = trainer.agent.actor(gen["x"]).detach().requires_grad_(True)
    logits = trainer.disc.logits(gen["x"], pi.detach()).detach()
    assert torch.all(logits < np.log(1e-8))
    loss, _ = _im_loss(trainer, {**gen, "is_demo": torch.zeros(len(pi))}, pi)
    loss.backward()
    assert torch.all(pi.grad == 0)  # every row past the clip: the IM loss gives no gradient
    exact = make_trainer(tmp_path, demo_file, name="exact")
    exact.disc.net.load_state_dict(trainer.disc.net.state_dict())
    pi.grad = None
    loss, _ = _im_loss(exact, {**gen, "is_demo": torch.zeros(len(pi))}, pi)
    loss.backward()
    assert pi.grad.abs().sum() > 0  # the exact -log D pushes on the same rows


def test_discriminator_trains_on_the_pairs_each_disc_gen_action_names(
        tmp_path, demo_file, monkeypatch):
    seen = {}
    for reading in ("stored", "policy", "demo-states"):
        trainer = make_trainer(tmp_path, demo_file, name=reading, disc_gen_action=reading)
        gen, demo = gen_and_demo(trainer, demo_file)
        gen["action"] = torch.full_like(gen["action"], 0.5)  # stored actions unlike any mu(s)
        captured = []
        update = trainer.disc.update
        monkeypatch.setattr(trainer.disc, "update", lambda dx, da, gx, ga, *a, **k: (
            captured.append((gx.clone(), ga.clone())), update(dx, da, gx, ga, *a, **k))[1])
        with torch.no_grad():
            expected = {"gen": trainer.agent.actor(gen["x"]),
                        "demo": trainer.agent.actor(demo["x"])}
        trainer.learn(gen, demo)
        seen[reading] = (captured[0], expected, gen, demo)
    (x, pairs), _, gen, _ = seen["stored"]
    torch.testing.assert_close(x, gen["x"])
    torch.testing.assert_close(pairs, gen["action"])
    (x, pairs), mu, gen, _ = seen["policy"]
    torch.testing.assert_close(x, gen["x"])
    torch.testing.assert_close(pairs, mu["gen"])
    assert not torch.allclose(pairs, gen["action"])
    assert not pairs.requires_grad  # detached: D's loss never reaches the actor
    # demo-states: the generator's half is the actor's action at the demonstration's states
    (x, pairs), mu, gen, demo = seen["demo-states"]
    torch.testing.assert_close(x, demo["x"])
    torch.testing.assert_close(pairs, mu["demo"])
    assert not torch.allclose(pairs, demo["action"]) and not pairs.requires_grad


@pytest.mark.parametrize("per", ["iteration", "cycle"])
def test_minibatch_per_cycle_reuses_one_minibatch_and_the_reward_computed_before_it(
        tmp_path, demo_file, monkeypatch, per):
    """Algorithm 1, steps 11-18 read literally: one minibatch, its reward by eq. (15) once, then
    the N iterations' D, critic and actor steps all on it; by default each iteration samples
    afresh and takes its reward from the D it has just updated."""
    trainer = make_trainer(tmp_path, demo_file, minibatch_per=per)  # N = 3
    events, critic_calls = [], []
    disc_update, critic_step, reward_of = (trainer.disc.update, trainer.agent.critic_step,
                                           trainer.reward_of)

    def spy_reward(*a, **k):
        events.append("reward")
        return reward_of(*a, **k)

    def spy_disc(*a, **k):
        events.append("disc")
        return disc_update(*a, **k)

    def spy_critic(batch, reward):
        events.append("critic")
        critic_calls.append((batch["x"].clone(), reward.clone()))
        return critic_step(batch, reward)

    monkeypatch.setattr(trainer, "reward_of", spy_reward)
    monkeypatch.setattr(trainer.disc, "update", spy_disc)
    monkeypatch.setattr(trainer.agent, "critic_step", spy_critic)
    with VecEnv("push", 2, workers=0) as trainer.venv:
        trainer.cycle()
    assert len(critic_calls) == 3
    (x0, r0), rest = critic_calls[0], critic_calls[1:]
    if per == "cycle":
        assert events == ["reward"] + ["disc", "critic"] * 3  # the reward before D's first step
        for x, r in rest:  # the same rows and the same reward though D has changed in between
            assert torch.equal(x, x0) and torch.equal(r, r0)
    else:
        assert events == ["disc", "reward", "critic"] * 3
        assert all(not torch.equal(x, x0) for x, _ in rest)


def test_minibatch_per_cycle_is_checked(tmp_path, demo_file):
    """(It compiles too: the cycle's reward is an input of the compiled iteration, test_fused.)"""
    from dgail.offpolicy import DDPGConfig

    trainer = make_trainer(tmp_path, demo_file, ddpg=DDPGConfig(compile_updates=True),
                           minibatch_per="cycle")
    assert trainer.compiled is not None
    with pytest.raises(DgailError, match="minibatch_per must be one of"):
        make_trainer(tmp_path, demo_file, name="bad", minibatch_per="episode")


def test_readings_resolve_are_recorded_and_resume(tmp_path, demo_file, cli):
    config = build_config("dgail", "push", {"log_eps": 1e-8, "disc_gen_action": "policy",
                                            "minibatch_per": "cycle"},
                          demos="x", preset="paper")
    assert config.disc.log_eps == 1e-8 and config.disc_gen_action == "policy"
    assert config.minibatch_per == "cycle"
    paper = build_config("dgail", "push", {}, demos="x", preset="paper")
    assert paper.disc.log_eps == 0.0 and paper.disc_gen_action == "stored"  # the preset as before
    assert paper.minibatch_per == "iteration"
    run = tmp_path / "run"
    args = ["train", "--demos", str(demo_file), "--epochs", "1", "--cycles", "1", "--n-envs", "2",
            "--test-episodes", "2", "--updates", "2", "--batch-size", "16", "--workers", "0",
            "--pretrain-steps", "0", "--log-eps", "1e-8", "--disc-gen-action", "policy",
            "--minibatch-per", "cycle", "--run-dir", str(run)]
    result = cli(*args)
    assert result.exit_code == 0, result.output
    saved = json.loads((run / "config.json").read_text())
    assert saved["disc"]["log_eps"] == 1e-8 and saved["disc_gen_action"] == "policy"
    assert saved["minibatch_per"] == "cycle"
    result = cli("train", "--resume", str(run), "--epochs", "2")
    assert result.exit_code == 0, result.output
    saved = json.loads((run / "config.json").read_text())
    assert saved["disc"]["log_eps"] == 1e-8 and saved["disc_gen_action"] == "policy"
    assert saved["minibatch_per"] == "cycle"
    rows = (run / "metrics.csv").read_text().splitlines()
    assert len(rows) == 3 and "eval/ever_success_rate" in rows[0]


def test_success_at_any_step_counts_a_goal_met_and_left(tmp_path):
    """The builtin pick-and-place expert until the block is at the goal, then: open the gripper
    and rise. Where the goal is in the air the block falls out of it, so those episodes succeed at
    some step and not at the last one; both figures come from the same episodes."""
    from dgail.checkpoints import PolicyCheckpoint, builtin_policy

    expert = PolicyCheckpoint(builtin_policy("expert-pick-and-place"))
    n = 8
    released = np.zeros(n, bool)

    def let_go(obs, goal):
        action = np.asarray(expert.act(obs, goal), np.float32)
        released[np.linalg.norm(obs[:, 3:6] - goal, axis=-1) < 0.045] = True
        action[released] = [0.0, 0.0, 1.0, 1.0]
        return action

    with VecEnv("pick-and-place", n, workers=0) as venv:
        stats = evaluate_policy(venv, let_go, task_seeds("heldout", 0, n), breakdown=True)
    lost = stats["outcomes"]["lost_after_success"]
    assert lost >= 2 and stats["success_rate"] < 1
    assert stats["ever_success_rate"] == pytest.approx(stats["success_rate"] + lost / n)


def test_a_state_only_discriminator_ignores_the_action(tmp_path, demo_file):
    """--disc-sees state: D(s|g) judges the states alone; its reward is the same for any action,
    and the IM term gives the actor no gradient (the critic carries D's reward)."""
    from dgail.offpolicy import DDPGConfig

    trainer = make_trainer(tmp_path, demo_file, disc=DiscriminatorConfig(sees="state"))
    gen, demo = gen_and_demo(trainer, demo_file)
    before = trainer.disc.logits(gen["x"], gen["action"]).detach()
    metrics = trainer.disc.update(demo["x"], demo["action"], gen["x"], gen["action"])
    after = trainer.disc.logits(gen["x"], gen["action"]).detach()
    assert not torch.equal(before, after) and 0 <= float(metrics["disc/accuracy"]) <= 1
    flipped = trainer.disc.logits(gen["x"], -gen["action"]).detach()
    torch.testing.assert_close(after, flipped)
    torch.testing.assert_close(trainer.disc.reward(gen["x"], gen["action"]),
                               trainer.disc.reward(gen["x"], torch.zeros_like(gen["action"])))
    pi = trainer.agent.actor(gen["x"]).detach().requires_grad_(True)
    loss, _ = _im_loss(trainer, {**gen, "is_demo": torch.ones(len(pi))}, pi)
    assert not loss.requires_grad  # -log D(s|g) does not depend on the actor's action
    seeing = make_trainer(tmp_path, demo_file, name="sees-action")  # D(s|g, a): it does judge a
    assert not torch.equal(seeing.disc.logits(gen["x"], gen["action"]),
                           seeing.disc.logits(gen["x"], -gen["action"]))
    compiled = make_trainer(tmp_path, demo_file, name="compiled",  # compiles too (test_fused)
                            ddpg=DDPGConfig(compile_updates=True),
                            disc=DiscriminatorConfig(sees="state"))
    assert compiled.compiled is not None
    with pytest.raises(DgailError, match="what D sees"):
        DiscriminatorConfig(sees="action")
