"""Imperfect demonstrations (dgail.data.imperfect): failed episodes relabelled with the goal they
reached, idle steps before the goal left out of sampling, slow demonstrations moved at the arm's
full speed, and each in a real training."""

import json
from dataclasses import replace

import numpy as np
import pytest

from dgail.algos.dgail import DGAIL, DGAILConfig
from dgail.configs import to_dict
from dgail.data import read_demos
from dgail.data.imperfect import (contract_time, full_speed, motion_command, moving_steps,
                                  prepare_demos, relabel_failures)
from dgail.envs import RewardFn, success_threshold
from dgail.errors import DgailError
from dgail.loop import LoopConfig
from dgail.replay import EpisodeReplay
from dgail.runs import RunDir


@pytest.fixture(scope="module")
def keyboard_file(tmp_path_factory):
    """Twelve real push episodes of the keyboard-style demonstrator (stop-and-go, some fail)."""
    from dgail.recording.experts import RecordConfig, record_demos

    path = tmp_path_factory.mktemp("kbd") / "keyboard.h5"
    return record_demos(RecordConfig("push", 12, expert="keyboard", n_envs=12, workers=0), path)


def test_failed_episodes_get_the_goal_they_reached(demo_file):
    demos = read_demos(demo_file)
    before = demos.desired_goals.copy()
    failed = demos.success == 0
    fixed, n = relabel_failures(demos, success_threshold("push"))
    assert n == failed.sum() > 0
    np.testing.assert_array_equal(demos.desired_goals, before)  # the input is not modified
    final = demos.achieved_goals[failed, -1]
    np.testing.assert_array_equal(fixed.desired_goals[failed], np.repeat(final[:, None], 51, 1))
    np.testing.assert_array_equal(fixed.desired_goals[~failed], before[~failed])
    # the env's own success test agrees: every relabelled episode now ends on its goal
    reward = RewardFn("push")(fixed.achieved_goals[:, -1], fixed.desired_goals[:, -1])
    assert (reward == 0).all() and (fixed.success == 1).all()
    assert fixed.attrs["relabelled_failures"] == n and fixed.attrs["success_rate"] == 1.0
    np.testing.assert_array_equal(fixed.is_success[:, -1], 1)


def test_a_file_of_successes_is_left_as_it_is(keyboard_file):
    demos = read_demos(keyboard_file)
    keep = demos.success == 1
    from dataclasses import replace

    only = replace(demos, **{k: getattr(demos, k)[keep] for k in (
        "observations", "achieved_goals", "desired_goals", "actions", "rewards", "is_success",
        "eef_pos", "seeds", "success")})
    same, n = relabel_failures(only, success_threshold("push"))
    assert n == 0 and same is only


def test_idle_steps_before_the_goal_are_left_out_and_holding_after_it_kept(keyboard_file):
    demos = read_demos(keyboard_file)
    keep = moving_steps(demos, success_threshold("push"))
    assert keep.shape == demos.actions.shape[:2]
    still = np.all(np.abs(demos.actions[..., :3]) < 1e-6, axis=-1)
    moving = ~still
    assert keep[moving].all()  # every step that moves is kept
    assert not keep.all()  # the demonstrator waits between key presses: some are left out
    for ep in np.flatnonzero(demos.success == 1):
        first = int(np.flatnonzero(demos.is_success[ep])[0])  # step whose outcome is success
        assert keep[ep, first + 1:].all()  # from the goal's reaching on: every step kept
        dropped = np.flatnonzero(~keep[ep])
        assert (dropped <= first).all() and still[ep, dropped].all()


def test_replay_restricted_to_rows_draws_only_them():
    buffer = EpisodeReplay(4, 5, {"observation": 2, "achieved_goal": 3, "desired_goal": 3,
                                  "action": 4})
    buffer.store({"observation": np.zeros((4, 6, 2)), "achieved_goal": np.zeros((4, 6, 3)),
                  "desired_goal": np.zeros((4, 6, 3)), "action": np.zeros((4, 5, 4))})
    keep = np.zeros((4, 5), bool)
    keep[1, 2] = keep[3, 0] = keep[3, 4] = True
    buffer.keep_rows(keep)
    draw = buffer.draw(3000, np.random.default_rng(0), future_p=0.5)
    assert set(zip(draw.ep.tolist(), draw.t.tolist())) == {(1, 2), (3, 0), (3, 4)}
    assert (draw.future_t > draw.t).all() and (draw.future_t <= 5).all()
    with pytest.raises(ValueError):
        buffer.store({k: v[:1] for k, v in buffer.data.items()})


def test_a_dgail_run_trains_on_relabelled_moving_steps(tmp_path, keyboard_file):
    loop = LoopConfig(task="push", epochs=1, cycles_per_epoch=1, n_envs=2, workers=0,
                      test_episodes=2, buffer_episodes=20)
    config = DGAILConfig(loop=loop, updates_per_cycle=2, batch_size=64,
                         demo_failures="relabel", demo_idle="skip").resolved()
    demos = read_demos(keyboard_file)
    trainer = DGAIL(config, RunDir.create(tmp_path / "run", to_dict(config)), demos)
    buffer = trainer.demo_buffer
    # the demonstration buffer holds relabelled goals and draws only the kept steps
    fixed, _ = relabel_failures(demos, success_threshold("push"))
    np.testing.assert_array_equal(buffer.data["desired_goal"], fixed.desired_goals)
    keep = moving_steps(fixed, success_threshold("push"))
    draw = buffer.draw(2000, np.random.default_rng(1))
    assert keep[draw.ep, draw.t].all()
    assert trainer.demo_success_rate == pytest.approx(float(demos.success.mean()))


def test_bad_demo_handling_is_a_clear_error():
    with pytest.raises(DgailError, match="demo_failures"):
        DGAILConfig(demo_failures="drop")
    with pytest.raises(DgailError, match="demo_idle"):
        DGAILConfig(demo_idle="yes")
    with pytest.raises(DgailError, match="demo_speed"):
        DGAILConfig(demo_speed="fast")


def test_cli_records_the_choices(tmp_path, keyboard_file, cli):
    tiny = ["--cycles", "1", "--n-envs", "2", "--updates", "2", "--batch-size", "16",
            "--test-episodes", "2", "--buffer-episodes", "20", "--workers", "0",
            "--pretrain-steps", "10"]
    run = tmp_path / "run"
    result = cli("train", "--demos", keyboard_file, "--epochs", "1", *tiny, "--run-dir", run,
                 "--demo-failures", "relabel", "--demo-idle", "skip")
    assert result.exit_code == 0, result.output
    config = json.loads((run / "config.json").read_text())
    assert config["demo_failures"] == "relabel" and config["demo_idle"] == "skip"


def test_train_chooses_the_handling_from_the_file_and_says_so(tmp_path, keyboard_file):
    from dgail.resolve import resolve_training

    said = []
    plan = resolve_training("dgail", keyboard_file, epochs=1, seed=0, say=said.append)
    assert plan.config.demo_idle == "skip"  # the keyboard demonstrator waits between presses
    assert any("idle before their goal" in line for line in said)
    assert plan.config.demo_failures == "keep"  # relabelling is an option, not a default
    # what the user gives wins; the paper's presets keep the demonstrations as recorded
    plan = resolve_training("dgail", keyboard_file, epochs=1, seed=0, demo_failures="relabel",
                            demo_idle="keep")
    assert (plan.config.demo_failures, plan.config.demo_idle) == ("relabel", "keep")
    plan = resolve_training("dgail", keyboard_file, preset="paper", epochs=1, seed=0)
    assert (plan.config.demo_failures, plan.config.demo_idle) == ("keep", "keep")


def data_rows(monkeypatch, *rows):
    """dgail.defaults' table with `rows` as its rows judged from the data (its others kept)."""
    import dgail.defaults as defaults

    monkeypatch.setattr(defaults, "DEFAULTS", tuple(
        r for r in defaults.DEFAULTS if r.when.stage != "data") + rows)


def test_a_relabelling_default_says_how_many_failed(demo_file, monkeypatch):
    """Where a method's defaults relabel failures (a row of dgail.defaults' table), the line
    says how many episodes failed, "all" when every one did."""
    from dgail.defaults import RELABEL_FAILURES
    from dgail.resolve import resolve_training

    data_rows(monkeypatch, RELABEL_FAILURES)
    scripted = read_demos(demo_file)
    said = []
    plan = resolve_training("dgail", demo_file, epochs=1, seed=0, say=said.append)
    assert plan.config.demo_failures == "relabel"
    failed = int((scripted.success == 0).sum())
    every = "all" if failed == scripted.n_episodes else f"{failed} of"
    assert any(f"{every} {scripted.n_episodes} demonstrations miss their goal" in line
               for line in said)


def test_expert_demonstrations_are_left_as_recorded(tmp_path):
    from dgail.recording.experts import RecordConfig, record_demos
    from dgail.resolve import resolve_training

    path = record_demos(RecordConfig("push", 10, n_envs=10, workers=0), tmp_path / "expert.h5")
    plan = resolve_training("dgail", path, epochs=1, seed=0)
    assert (plan.config.demo_failures, plan.config.demo_idle) == ("keep", "keep")
    assert plan.config.success_reward == 0.0  # trained as before: no success bonus
    assert not any("idle" in line or "miss their goal" in line for line in plan.choices)
    assert resolve_training("dgail", path, seed=0).config.loop.epochs == 50  # its own length


def test_a_few_failures_in_many_episodes_are_left_as_recorded(keyboard_file, monkeypatch):
    """Where failures are relabelled by default: the builtin expert's 1000 demonstrations hold
    2 failures, under FAILED_SHARE, and would be kept as recorded."""
    from dataclasses import replace

    from dgail.defaults import DEFAULTS, FAILED_SHARE, RELABEL_FAILURES, demo_quality_defaults

    data_rows(monkeypatch, RELABEL_FAILURES, *(r for r in DEFAULTS if r.option == "demo_idle"))
    fixed, _ = relabel_failures(read_demos(keyboard_file), success_threshold("push"))
    keys = ("observations", "achieved_goals", "desired_goals", "actions", "rewards",
            "is_success", "eef_pos", "seeds", "success")
    many = replace(fixed, **{k: np.concatenate([getattr(fixed, k)] * 2) for k in keys})
    assert many.n_episodes == 24
    goals = many.desired_goals.copy()
    goals[0] += 0.3  # one episode of 24 now misses its goal: 4 %, under the 5 %
    one_failure = replace(many, desired_goals=goals)
    chosen = {key for key, _, _ in demo_quality_defaults("dgail", one_failure)}
    assert 1 / 24 < FAILED_SHARE and "demo_failures" not in chosen
    goals[1] += 0.3  # two of 24: 8 %
    chosen = {key for key, _, _ in demo_quality_defaults("dgail", replace(many, desired_goals=goals))}
    assert "demo_failures" in chosen


def test_slow_demonstrations_are_moved_at_full_speed(keyboard_file):
    """The keyboard-style demonstrator commands half the largest step on one axis at a time:
    scaled by 2, its moves become full steps; waiting and the gripper stay as recorded."""
    demos = read_demos(keyboard_file)
    before = demos.actions.copy()
    threshold = success_threshold("push")
    assert motion_command(demos, threshold) == pytest.approx(0.5)
    fast, factor = full_speed(demos, threshold)
    assert factor == pytest.approx(2.0) and fast.attrs["motion_scaled_by"] == factor
    np.testing.assert_array_equal(demos.actions, before)  # the input is not modified
    np.testing.assert_allclose(fast.actions[..., :3], np.clip(2 * before[..., :3], -1, 1))
    np.testing.assert_array_equal(fast.actions[..., 3], before[..., 3])
    moving = np.abs(before[..., :3]).max(-1) >= 0.01
    np.testing.assert_allclose(np.abs(fast.actions[..., :3]).max(-1)[moving], 1.0)
    np.testing.assert_array_equal(fast.observations, demos.observations)
    # a file that already commands the largest step is left as it is
    full = replace(demos, actions=np.sign(before) * (np.abs(before) > 0.01))
    same, factor = full_speed(full, threshold)
    assert same is full and factor == 1.0


def test_a_dgail_run_learns_the_scaled_actions(tmp_path, keyboard_file):
    """Trained on the keyboard-style file at full speed, the actor moves as the scaled actions
    do: its actions on the demonstrations' states come near them, nearer than to the slow
    actions recorded, and far nearer than before training."""
    loop = LoopConfig(task="push", epochs=1, cycles_per_epoch=1, n_envs=2, workers=0,
                      test_episodes=2, buffer_episodes=20)
    config = DGAILConfig(loop=loop, updates_per_cycle=2, batch_size=64, pretrain_steps=2000,
                         demo_speed="scale").resolved()
    demos = read_demos(keyboard_file)
    trainer = DGAIL(config, RunDir.create(tmp_path / "run", to_dict(config)), demos)
    fast, _ = full_speed(demos, success_threshold("push"))
    np.testing.assert_array_equal(trainer.demo_buffer.data["action"], fast.actions)
    obs = demos.observations[:, :-1].reshape(-1, demos.observations.shape[-1])
    goal = demos.desired_goals[:, :-1].reshape(-1, 3)

    def error(target):  # mean squared error of the actor's moves (x, y, z) against target's
        moves = trainer.agent.act(obs, goal)[:, :3]
        return float(((moves - target[..., :3].reshape(-1, 3)) ** 2).mean())

    untrained = error(fast.actions)
    trainer.train()  # BC pretraining on the scaled actions, then one real epoch
    learnt = error(fast.actions)  # measured: 0.19 untrained, 0.023 trained, 0.050 to the slow
    assert learnt < 0.25 * untrained and learnt < 0.75 * error(demos.actions)
    assert (tmp_path / "run" / "metrics.csv").exists()


def test_the_speed_default_is_chosen_from_the_file(tmp_path, keyboard_file, monkeypatch):
    """Where a method's defaults scale slow demonstrations: the keyboard-style file is scaled
    (and the line says by how much), the expert's is not."""
    from dgail.recording.experts import RecordConfig, record_demos
    from dgail.defaults import FULL_SPEED, demo_quality_defaults

    data_rows(monkeypatch, FULL_SPEED)
    chosen = demo_quality_defaults("dgail", read_demos(keyboard_file))
    assert [(k, v) for k, v, _ in chosen] == [("demo_speed", "scale")]
    assert "scaled by 2.00" in chosen[0][2]
    expert = record_demos(RecordConfig("push", 5, n_envs=5, workers=0), tmp_path / "expert.h5")
    assert demo_quality_defaults("dgail", read_demos(expert)) == []


def test_contracted_demonstrations_are_transitions_the_arm_makes(keyboard_file):
    """Two steps made one: every second state, the motions added. Played open-loop from the
    recorded start in the real env, the contracted actions take the gripper through the kept
    states (to a few millimetres; the block, pushed, drifts more)."""
    from dgail.envs import make_env

    demos = read_demos(keyboard_file)
    fast = contract_time(demos)
    assert fast.actions.shape == (12, 25, 4) and fast.observations.shape[1] == 26
    np.testing.assert_array_equal(fast.observations, demos.observations[:, ::2])
    np.testing.assert_array_equal(fast.desired_goals, demos.desired_goals[:, ::2])
    np.testing.assert_array_equal(fast.is_success[:, -1], demos.is_success[:, -1])
    np.testing.assert_allclose(fast.actions[..., :3],
                               np.clip(demos.actions[:, 0::2, :3] + demos.actions[:, 1::2, :3],
                                       -1, 1))
    assert np.abs(fast.actions[..., :3]).max() == 1.0  # two half steps: one full step
    env = make_env("push")
    errors = []
    for ep in range(4):
        obs, _ = env.reset(seed=int(demos.seeds[ep]))
        np.testing.assert_allclose(obs["observation"], fast.observations[ep, 0], atol=1e-6)
        for t in range(25):
            obs, *_ = env.step(fast.actions[ep, t])
            errors.append(np.abs(obs["observation"][:3] - fast.observations[ep, t + 1, :3]).max())
    env.close()
    assert np.median(errors) < 0.002 and np.quantile(errors, 0.9) < 0.005, np.quantile(errors, .9)
    with pytest.raises(ValueError, match="even"):
        contract_time(replace(demos, actions=demos.actions[:, :49]))


def test_a_dgail_run_trains_on_contracted_moving_steps(tmp_path, keyboard_file):
    loop = LoopConfig(task="push", epochs=1, cycles_per_epoch=1, n_envs=2, workers=0,
                      test_episodes=2, buffer_episodes=20)
    config = DGAILConfig(loop=loop, updates_per_cycle=2, batch_size=64, demo_speed="contract",
                         demo_idle="skip").resolved()
    demos = read_demos(keyboard_file)
    trainer = DGAIL(config, RunDir.create(tmp_path / "run", to_dict(config)), demos)
    fast = contract_time(demos)
    assert trainer.demo_buffer.horizon == 25
    np.testing.assert_array_equal(trainer.demo_buffer.data["action"], fast.actions)
    keep = moving_steps(fast, success_threshold("push"))
    draw = trainer.demo_buffer.draw(2000, np.random.default_rng(1))
    assert keep[draw.ep, draw.t].all() and not keep.all()
    trainer.train()


def test_prepare_demos_relabels_then_changes_the_speed_then_marks_the_moving_steps(
        keyboard_file):
    """The data layer's preparation of what a method learns from (the Trainer only stores it):
    demo_failures, then demo_speed, then demo_idle on the result; the input as it is when the
    config asks for nothing."""
    demos, threshold = read_demos(keyboard_file), success_threshold("push")
    same, keep = prepare_demos(demos, threshold)
    assert same is demos and keep is None
    for speed in ("contract", "scale"):
        learnt, keep = prepare_demos(demos, threshold, 1.0, failures="relabel", idle="skip",
                                     speed=speed)
        relabelled = relabel_failures(demos, threshold)[0]
        expected = contract_time(relabelled) if speed == "contract" else full_speed(
            relabelled, threshold)[0]
        for key in ("observations", "desired_goals", "actions", "is_success"):
            np.testing.assert_array_equal(getattr(learnt, key), getattr(expected, key))
        assert learnt.attrs == expected.attrs and learnt.attrs["relabelled_failures"] > 0
        np.testing.assert_array_equal(keep, moving_steps(expected, threshold))
        assert keep.shape == learnt.actions.shape[:2] and not keep.all()
    learnt, keep = prepare_demos(demos, threshold, failures="relabel")
    assert keep is None and learnt.actions is demos.actions  # the motion left as recorded


def test_failed_demonstrations_learnt_from_as_recorded_are_said(tmp_path, keyboard_file):
    """A file with failures (or all failures, or no success metadata: judged from the goals)
    says what is done with them; relabelling them, it need not."""
    import h5py

    from dgail.resolve import resolve_training

    demos = read_demos(keyboard_file)
    failed = int((demos.success == 0).sum())
    assert failed >= 1
    for method in ("dgail", "bc", "ddpgfd"):
        plan = resolve_training(method, keyboard_file, epochs=1, seed=0)
        assert any(f"{failed} of 12 demonstrations miss their goal" in line and
                   "learnt from as recorded" in line for line in plan.choices), plan.choices
    plan = resolve_training("dgail", keyboard_file, epochs=1, seed=0, demo_failures="relabel")
    assert not any("miss their goal" in line for line in plan.choices)
    # every episode a failure, and no success metadata in the file
    path = tmp_path / "all-failed.h5"
    path.write_bytes(keyboard_file.read_bytes())
    with h5py.File(path, "r+") as f:
        for name in f["data"]:
            f[f"data/{name}/desired_goals"][...] = f[f"data/{name}/desired_goals"][...] + 0.3
            f[f"data/{name}/is_success"][...] = 0.0
            f[f"data/{name}"].attrs.pop("success", None)
        f.attrs.pop("success_rate", None)
    plan = resolve_training("dgail", path, epochs=1, seed=0)
    assert any("all 12 demonstrations miss their goal" in line for line in plan.choices)
    assert any("no success metadata" in line and "(0 of 12 successful)" in line
               for line in plan.choices), plan.choices
    assert read_demos(keyboard_file).desired_goals.tolist() == demos.desired_goals.tolist()


def test_success_metadata_missing_is_taken_from_the_steps_and_validate_says_so(tmp_path,
                                                                              keyboard_file):
    import h5py

    from dgail.data.hdf5 import validate_demos

    path = tmp_path / "bare.h5"
    path.write_bytes(keyboard_file.read_bytes())
    with h5py.File(path, "r+") as f:
        f.attrs.pop("success_rate")
        f["data/demo_3"].attrs.pop("success")
    demos, bare = read_demos(keyboard_file), read_demos(path)
    np.testing.assert_array_equal(bare.success, demos.success)
    assert bare.success_rate == pytest.approx(demos.success_rate)
    assert bare.attrs["success_metadata"] == "is_success" and "success_metadata" not in demos.attrs
    assert any("no success metadata" in p for p in validate_demos(path))
    assert validate_demos(keyboard_file) == []
    only_first = tmp_path / "no-first-success-step.h5"  # the one attribute missing: still said
    only_first.write_bytes(keyboard_file.read_bytes())
    with h5py.File(only_first, "r+") as f:
        f["data/demo_0"].attrs.pop("first_success_step")
    assert any("first_success_step" in p for p in validate_demos(only_first))


def test_the_success_bonus_is_a_default_only_where_demonstrations_fail(keyboard_file):
    """dgail adds the success bonus (weight 20) to a file of which 5 % or more of the episodes
    miss their goal, and says so; the config is the one `--success-reward 20` gives (the runs
    measured with the option are the default's). A user's value, a preset, relabelled failures
    and the options it does not combine with each leave it out, the last said."""
    from dgail.resolve import resolve_training

    failed = int((read_demos(keyboard_file).success == 0).sum())
    assert failed >= 1  # of 12: 8 % or more
    plan = resolve_training("dgail", keyboard_file, epochs=1, seed=0)
    assert plan.config.success_reward == 20.0
    assert any(f"{failed} of 12 demonstrations miss their goal" in line and
               "--success-reward 0: off" in line for line in plan.choices), plan.choices
    given = resolve_training("dgail", keyboard_file, epochs=1, seed=0, success_reward=20.0)
    assert to_dict(given.config) == to_dict(plan.config)
    assert resolve_training("dgail", keyboard_file, epochs=1, seed=0,
                            success_reward=0.0).config.success_reward == 0.0
    assert resolve_training("dgail", keyboard_file, preset="paper", epochs=1,
                            seed=0).config.success_reward == 0.0
    assert resolve_training("dgail", keyboard_file, epochs=1, seed=0,
                            demo_failures="relabel").config.success_reward == 0.0
    plan = resolve_training("dgail", keyboard_file, epochs=1, seed=0, compile_updates=True)
    assert plan.config.success_reward == 20.0  # the compiled iteration runs the bonus too
    plan = resolve_training("dgail", keyboard_file, epochs=1, seed=0, demo_relabel=0.5)
    assert plan.config.success_reward == 0.0
    assert any("--demo-relabel do not combine with the success bonus" in line
               for line in plan.choices), plan.choices
    # without --epochs such a run is SUCCESS_BONUS_EPOCHS long (said), still with its early stop;
    # a user's length wins, and a file without the bonus keeps LoopConfig's 50
    from dgail.defaults import SUCCESS_BONUS_EPOCHS

    plan = resolve_training("dgail", keyboard_file, seed=0)
    assert plan.config.success_reward == 20.0
    assert plan.config.loop.epochs == SUCCESS_BONUS_EPOCHS < 50
    assert plan.config.loop.until_success == 0.95
    assert any(f"--epochs {SUCCESS_BONUS_EPOCHS}" in line for line in plan.choices), plan.choices
    assert resolve_training("dgail", keyboard_file, seed=0,
                            success_reward=0.0).config.loop.epochs == 50
    assert resolve_training("dgail", keyboard_file, seed=0, epochs=7).config.loop.epochs == 7
    from dgail.defaults import demo_quality_defaults  # push only: no gain measured elsewhere

    demos = read_demos(keyboard_file)
    assert "success_reward" in {key for key, _, _ in demo_quality_defaults("dgail", demos)}
    assert "success_reward" not in {key for key, _, _ in demo_quality_defaults(
        "dgail", replace(demos, attrs={**demos.attrs, "task": "pick-and-place"}))}
    for method in ("bc", "ddpgfd"):  # dgail's reward only
        assert "success_reward" not in to_dict(
            resolve_training(method, keyboard_file, epochs=1, seed=0).config)


def test_the_train_help_states_the_success_bonus_defaults_as_the_table_has_them():
    """`dgail train --help` shows the value that will be used, read from the code: the bonus's
    weight, condition and run length from dgail.defaults' table, the off value from dgail's
    config."""
    import typer.main

    from dgail.defaults import FAILED_SHARE, SUCCESS_BONUS, SUCCESS_BONUS_EPOCHS
    from dgail_cli.app import app

    helps = {p.name: p.help for p in typer.main.get_command(app).commands["train"].params}
    assert f"Default: 50; dgail with the success bonus (chosen or given): " \
        f"{SUCCESS_BONUS_EPOCHS}." in helps["epochs"]
    assert f"Default: 0 (dgail, ddpg-gail); dgail on push where {100 * FAILED_SHARE:.0f} % or " \
        f"more of the demonstrations miss their goal" in helps["success_reward"]
    assert helps["success_reward"].endswith(f": {SUCCESS_BONUS:g}.")
