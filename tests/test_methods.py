"""The five methods of `dgail train --method M`: tiny real runs, and what makes each one itself."""

import numpy as np
import pytest

import dgail.envs as envs
from dgail.checkpoints import read_checkpoint
from dgail.data import read_demos
from dgail.envs import VecEnv
from dgail.runs import RunDir
from dgail.methods import METHOD_NAMES, build_config, get_method

from helpers import TINY, TINY_FLAGS, metrics_rows, without_wall

OFFPOLICY_FLAGS = ["--updates", "2", "--batch-size", "16", "--buffer-episodes", "20"]


def flags(method):
    if method == "sgail":
        return [*TINY_FLAGS, "--cycles", "1", "--n-steps", "50", "--disc-updates", "2"]
    if method == "dgail":
        return [*TINY_FLAGS, *OFFPOLICY_FLAGS, "--pretrain-steps", "20"]
    return [*TINY_FLAGS, *OFFPOLICY_FLAGS]


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_each_method_runs_an_epoch_through_the_cli_and_evaluates(method, tmp_path, demo_file,
                                                                 cli):
    """One epoch, then eval and export (resumes are compared with straight runs in
    test_trainer_promises.py, test_few_demos.py and test_expert_train.py)."""
    run = tmp_path / method
    demo_args = ["--demos", demo_file] if get_method(method).needs_demos else ["--env", "push"]
    result = cli("train", "--method", method, *demo_args, "--epochs", "1", *flags(method),
                 "--run-dir", run)
    assert result.exit_code == 0, result.output
    metrics = metrics_rows(run)
    assert [r["epoch"] for r in metrics] == ["0"]
    for key in ("episodes", "env_steps", "eval/success_rate", "eval/success_ewma",
                "time/wall_s"):
        assert key in metrics[0]
    if method == "bc":  # learns from the demonstrations alone: the env only evaluates
        assert metrics[0]["episodes"] == "0" and float(metrics[0]["train/loss/bc"]) > 0
    else:
        assert int(metrics[0]["episodes"]) > 0
    assert RunDir.open(run).config()["method"] == method
    for which in ([], ["--checkpoint", "last"]):  # every method's last checkpoint has an actor
        result = cli("eval", run, *which, "--episodes", "2", "--workers", "0")
        assert result.exit_code == 0 and "success rate" in result.output, result.output
    policy = tmp_path / "policy.safetensors"
    assert cli("export", run, policy, "--episodes", "2").exit_code == 0
    result = cli("export", run, policy, "--episodes", "2")
    assert result.exit_code == 2 and "--force" in result.output
    widened = tmp_path / "widened.safetensors"  # from the file, with another input clip
    assert cli("export", policy, widened, "--episodes", "2", "--norm-clip", "7").exit_code == 0
    meta = read_checkpoint(widened)[1]
    assert meta["normalizers"]["obs"]["clip"] == 7 and meta["norm_clip_changed"]["exported"] == 7
    assert meta["measured"]["heldout"]["policy"] == str(widened)
    assert not list(tmp_path.glob("*.tmp"))
    result = cli("eval", "--policy", policy, "--episodes", "2", "--workers", "0")
    assert result.exit_code == 0 and "success rate" in result.output


def test_an_option_of_another_method_is_refused(demo_file, cli):
    result = cli("train", "--method", "ddpg-her", "--zeta2", "5")
    assert result.exit_code == 2 and "--zeta2 does not apply to --method ddpg-her" in result.output
    result = cli("train", "--method", "ddpg-gail", "--demos", demo_file, "--zeta2", "5")
    assert result.exit_code == 2
    result = cli("train", "--method", "nope")
    assert result.exit_code == 2 and "ddpgfd" in result.output


def test_ddpg_gail_has_no_im_or_action_loss_and_no_demos_in_the_actor_loss(tmp_path, demo_file,
                                                                            monkeypatch):
    from dgail.algos.ddpg_gail import DDPGGAIL
    from dgail.configs import to_dict
    from dgail.offpolicy import DDPG

    config = build_config("ddpg-gail", "push", {**TINY, "epochs": 1, "updates": 2,
                                                "batch_size": 16}, demos="x")
    assert (config.zeta2, config.zeta3, config.actor_on_demos) == (0.0, 0.0, False)
    seen = []
    real = DDPG.actor_step

    def actor_step(self, batch, pi, actor_terms, q_weight, actor_rows, **kw):
        metrics = real(self, batch, pi, actor_terms, q_weight, actor_rows, **kw)
        seen.append((len(batch["x"]), len(batch["x"][actor_rows]), metrics))
        return metrics

    monkeypatch.setattr(DDPG, "actor_step", actor_step)
    trainer = DDPGGAIL(config, RunDir.create(tmp_path / "r", to_dict(config)),
                       read_demos(demo_file))
    trainer.train()
    assert seen and all(total == 32 and actor == 16 for total, actor, _ in seen)
    assert all("loss/im" not in m and "loss/action" not in m for *_, m in seen)


def _ddpgfd_after_one_collect(tmp_path, demos, **options):
    """A DDPGfD trainer on `demos` whose replay holds one exploration episode per env."""
    from dgail.algos.ddpgfd import DDPGfD
    from dgail.configs import to_dict

    config = build_config("ddpgfd", "push", {**TINY, **options}, demos="x")
    trainer = DDPGfD(config, RunDir.create(tmp_path / "r", to_dict(config)), demos)
    with VecEnv("push", 2, workers=0) as trainer.venv:
        trainer.collect(0.2, 0.3)
    return trainer


def test_ddpgfd_samples_demonstrations_at_the_configured_ratio(tmp_path, demo_file):
    demos = read_demos(demo_file)
    trainer = _ddpgfd_after_one_collect(tmp_path, demos, batch_size=200, demo_ratio=0.5)
    batch = trainer.sample_batch()
    assert len(batch["obs"]) == 300 and batch["is_demo"].sum() == 100
    demo_obs = demos.episode_arrays()["observation"][:, :-1].reshape(-1, 25)
    demo_rows = batch["obs"][batch["is_demo"] > 0.5]
    # every demo row is a real demonstration state; exploration rows are not
    assert all((np.abs(demo_obs - row).max(1) < 1e-6).any() for row in demo_rows)
    assert not any((np.abs(demo_obs - row).max(1) < 1e-6).any()
                   for row in batch["obs"][batch["is_demo"] < 0.5])
    # rewards are the env's sparse reward of the (possibly relabelled) goal
    np.testing.assert_array_equal(batch["reward"],
                                  trainer.compute_reward(batch["ag_next"], batch["goal"]))
    assert set(np.unique(batch["reward"])) <= {-1.0, 0.0}


def test_sgail_never_reads_the_environment_reward(tmp_path, demo_file, monkeypatch):
    import gymnasium as gym

    from dgail.algos.sgail import SGAIL
    from dgail.configs import to_dict

    config = build_config("sgail", "push", {**TINY, "cycles": 1, "epochs": 2, "n_steps": 50,
                                            "disc_updates": 2}, demos="x")
    demos = read_demos(demo_file)

    def run(name):
        trainer = SGAIL(config, RunDir.create(tmp_path / name, to_dict(config)), demos)
        trainer.train()
        return without_wall(metrics_rows(tmp_path / name))

    clean = run("clean")
    real_make_env = envs.make_env

    def poisoned_env(task, **kwargs):
        return gym.wrappers.TransformReward(real_make_env(task, **kwargs), lambda r: float("nan"))

    def no_reward(*args, **kwargs):
        raise AssertionError("SGAIL asked for the environment's reward")

    monkeypatch.setattr(envs, "make_env", poisoned_env)
    monkeypatch.setattr(envs.RewardFn, "__call__", no_reward)
    assert run("poisoned") == clean
    assert all(np.isfinite(float(r["train/ppo/value_loss"])) for r in clean)


def test_sgail_checkpoint_actor_is_the_ppo_policys_deterministic_action(tmp_path, demo_file):
    from dgail.algos.sgail import SGAIL
    from dgail.configs import to_dict

    config = build_config("sgail", "push", {**TINY, "cycles": 1, "n_steps": 50}, demos="x")
    demos = read_demos(demo_file)
    trainer = SGAIL(config, RunDir.create(tmp_path / "r", to_dict(config)), demos)
    obs, goal = demos.observations[:, 5], demos.desired_goals[:, 5]
    sb3 = trainer.agent.act(obs, goal)
    ours = trainer.agent.numpy_policy()(obs, goal)
    np.testing.assert_allclose(ours, sb3, atol=1e-5)
    assert np.abs(sb3).max() <= 1.0


@pytest.mark.parametrize("method,flag,value", [
    ("dgail", "--epochs", "-1"), ("ddpg-her", "--n-envs", "0"), ("bc", "--updates", "0"),
    ("ddpgfd", "--random-eps", "1.5"), ("dgail", "--polyak", "2"), ("sgail", "--test-episodes", "0"),
    ("ddpg-her", "--norm-clip", "0"), ("dgail", "--disc-lr", "-1"), ("ddpgfd", "--batch-size", "0"),
])
def test_a_numeric_option_out_of_range_is_exit_2_before_anything_is_written(
        method, flag, value, tmp_path, demo_file, cli):
    run = tmp_path / "run"
    demo_args = ["--demos", demo_file] if get_method(method).needs_demos else ["--env", "push"]
    result = cli("train", "--method", method, *demo_args, flag, value, "--run-dir", run)
    assert result.exit_code == 2, result.output
    assert "must be" in result.output and not run.exists()


def test_ddpgfd_cycle_of_batches_equals_its_batches_one_by_one(tmp_path, demo_file):
    """A cycle's n mixed batches from one call: each block is what n single-batch calls return."""
    import copy

    trainer = _ddpgfd_after_one_collect(tmp_path, read_demos(demo_file), batch_size=24,
                                        demo_ratio=0.5)
    start = copy.deepcopy(trainer.rng)
    one_by_one = [trainer.sample_batch() for _ in range(3)]
    trainer.rng = start
    at_once = trainer.sample_batch(3)
    for i, batch in enumerate(one_by_one):
        assert batch["is_demo"].tolist() == [0.0] * 24 + [1.0] * 12
        for key, value in batch.items():
            np.testing.assert_array_equal(value, at_once[key][36 * i:36 * (i + 1)], err_msg=key)
