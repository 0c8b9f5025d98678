"""dgail's success bonus (dgail.success, --success-reward): a classifier of the demonstrations'
next states by their recorded per-step success, added to D's reward; in a real training, from
real keyboard-style demonstrations."""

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
from dgail.success import demo_success_labels


@pytest.fixture(scope="module")
def keyboard_file(tmp_path_factory):
    """Twelve real push episodes of the keyboard-style demonstrator (slow; some fail)."""
    from dgail.recording.experts import RecordConfig, record_demos

    path = tmp_path_factory.mktemp("kbd") / "keyboard.h5"
    return record_demos(RecordConfig("push", 12, expert="keyboard", n_envs=12, workers=0), path)


def _trainer(tmp_path, demos, **kw):
    loop = LoopConfig(task="push", epochs=1, cycles_per_epoch=1, n_envs=2, workers=0,
                      test_episodes=2, buffer_episodes=20)
    config = DGAILConfig(loop=loop, updates_per_cycle=150, batch_size=128, **kw).resolved()
    return DGAIL(config, RunDir.create(tmp_path / "run", to_dict(config)), demos)


def test_the_classifier_learns_the_recorded_success_and_the_reward_carries_it(tmp_path,
                                                                               keyboard_file):
    demos = read_demos(keyboard_file)
    assert 0 < demos.is_success.mean() < 1  # both labels are there to learn
    torch.manual_seed(0)
    trainer = _trainer(tmp_path, demos, success_reward=10.0)
    trainer.replay.store(dict(trainer.demo_buffer.data))  # the generator's half: any episodes
    for gen, demo in trainer.sample_batches(150):  # 150 learning iterations, a classifier step each
        trainer.learn(gen, demo)
    # every demonstration transition, by the label the file recorded after its step
    ep, t = np.divmod(np.arange(demos.actions.shape[0] * demos.actions.shape[1]),
                      demos.actions.shape[1])
    labels = demo_success_labels(demos.is_success, ep, t)
    x_next = trainer.agent.preprocess(demos.observations[ep, t + 1], demos.desired_goals[ep, t])
    predicted = trainer.success.prob(x_next).numpy() > 0.5
    assert (predicted == (labels > 0.5)).mean() > 0.9
    # the critic's reward is D's plus 10 times the classifier's probability at the next state
    gen, demo = trainer.sample_batches(1)[0]
    batch = trainer.joined(gen, demo)
    with torch.no_grad():
        pi = trainer.agent.actor(batch["x"])
        from_d = trainer.disc.reward(batch["x"], pi)
    bonus = trainer.reward_of(batch, pi) - from_d
    torch.testing.assert_close(bonus, 10.0 * trainer.success.prob(batch["x_next"]))
    assert bonus[len(gen["x"]):].max() > 9.0  # some demonstration rows are successes
    # the TD-target clip makes room for the bonus's share of the return
    lo, hi = trainer.config.disc.return_range(trainer.config.loop.ddpg.gamma)
    assert trainer.config.loop.ddpg.target_clip == (lo, pytest.approx(hi + 10.0 / 0.02))


def test_a_classifier_of_the_goal_gap_holds_off_the_demonstrations_and_pays_relabelled_rows(
        tmp_path, keyboard_file):
    """success_inputs 'goals': C reads ag(s') - g alone; learnt from the file's labels, it
    tells successes from failures on goals the demonstrations never had (each transition's goal
    moved to within 3 cm of where the block ended, or 8-20 cm from it: the env's test is 5 cm),
    and the generator's relabelled rows get their bonus from their relabelled goal."""
    from dgail.envs import success_threshold

    demos = read_demos(keyboard_file)
    torch.manual_seed(0)
    trainer = _trainer(tmp_path, demos, success_reward=10.0, success_inputs="goals",
                       gen_relabel=1.0)
    assert trainer.success.inputs == "goals" and trainer.gap_scale > 0
    trainer.replay.store(dict(trainer.demo_buffer.data))
    for gen, demo in trainer.sample_batches(150):
        trainer.learn(gen, demo)
    rng = np.random.default_rng(1)
    ag_next = demos.achieved_goals[:, 1:].reshape(-1, 3)
    near = rng.random(len(ag_next)) < 0.5
    length = np.where(near, rng.uniform(0.0, 0.03, len(ag_next)),
                      rng.uniform(0.08, 0.20, len(ag_next)))
    direction = rng.normal(size=(len(ag_next), 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    goals = ag_next + length[:, None] * direction
    truth = np.linalg.norm(ag_next - goals, axis=1) < success_threshold("push")
    assert (truth == near).all()
    from dgail.success import goal_gap

    gap = torch.as_tensor(goal_gap(ag_next, goals, trainer.gap_scale))
    predicted = trainer.success.prob(gap).numpy() > 0.5
    assert (predicted == truth).mean() > 0.9
    # the reward's bonus is C of each row's gap, the relabelled rows' with their new goal
    gen, demo = trainer.sample_batches(1)[0]
    batch = trainer.joined(gen, demo)
    assert "goal_gap" in batch and len(batch["goal_gap"]) == len(batch["x"])
    with torch.no_grad():
        pi = trainer.agent.actor(batch["x"])
        from_d = trainer.disc.reward(batch["x"], pi)
    bonus = trainer.reward_of(batch, pi) - from_d
    torch.testing.assert_close(bonus, 10.0 * trainer.success.prob(batch["goal_gap"]))
    # every generator row was relabelled with a goal its episode achieved later: some reach it
    # at the step itself (gap 0), paid nearly the whole bonus
    zero = batch["goal_gap"][:len(gen["x"])].abs().sum(-1) == 0
    assert zero.any() and bool((bonus[:len(gen["x"])][zero] > 9.0).all())


def test_the_generators_episodes_judged_successful_join_the_demonstrations(tmp_path,
                                                                          keyboard_file):
    """`self_demos`: after the classifier has learnt, of two new episodes, one that ends on its
    goal and one that ends far from it, only the first is judged a success; it then fills the
    last quarter of each demonstration batch, where the classifier's loss has weight 0; the
    list survives a checkpoint."""
    demos = read_demos(keyboard_file)
    torch.manual_seed(0)
    trainer = _trainer(tmp_path, demos, success_reward=10.0, success_inputs="goals",
                       self_demos=0.25)
    assert trainer.self_rows == 32
    trainer.replay.store(dict(trainer.demo_buffer.data))
    trainer.episodes = trainer.replay.total_stored
    for gen, demo in trainer.sample_batches(150):  # no judged episode yet: the file's rows
        assert bool((demo["success_weight"] == 1).all())
        trainer.learn(gen, demo)
    won = int(np.flatnonzero(demos.success)[0])
    episode = {k: v[[won, won]].copy() for k, v in demos.episode_arrays().items()}
    episode["desired_goal"][1] = episode["achieved_goal"][1, -1] + [0.0, 0.15, 0.0]  # 15 cm off
    trainer.replay.store(episode)
    trainer.episodes += 2
    trainer.judge(episode)
    first = trainer.replay.total_stored - 2
    assert trainer.self_demo_ids == [first]
    gen, demo = trainer.sample_batches(1)[0]
    weight = demo["success_weight"].numpy()
    assert (weight[:96] == 1).all() and (weight[96:] == 0).all()
    position = first % trainer.replay.capacity
    states = trainer.agent.preprocess(trainer.replay.data["observation"][position, :-1],
                                      trainer.replay.data["desired_goal"][position, :-1])
    own = demo["x"][96:]
    apart = (own[:, None, :] - states[None, :, :]).abs().amax(-1).min(dim=1).values
    assert float(apart.max()) < 1e-5  # each is one of that episode's steps
    metrics = trainer.learn(gen, demo)
    assert np.isfinite(float(metrics["success/loss"]))
    _, _, extra = trainer.extra_state()
    assert extra == {"self_demos": [first]}
    trainer.self_demo_ids = []
    trainer.restore_extra({"extra": extra})
    assert trainer.self_demo_ids == [first]
    with pytest.raises(DgailError, match="needs success_reward > 0"):
        DGAILConfig(self_demos=0.25).resolved()
    with pytest.raises(DgailError, match="in \\[0, 1\\)"):
        DGAILConfig(success_reward=1.0, self_demos=1.0)


def test_self_demos_keep_draws_the_newest_judged_episodes_only(tmp_path, keyboard_file):
    """`self_demos_keep`: of three episodes judged successful, the rows drawn as
    self-demonstrations come from the newest two only; without the share it is refused."""
    demos = read_demos(keyboard_file)
    trainer = _trainer(tmp_path, demos, success_reward=10.0, success_inputs="goals",
                       self_demos=0.25, self_demos_keep=2)
    trainer.replay.store(dict(trainer.demo_buffer.data))
    won = int(np.flatnonzero(demos.success)[0])
    episode = {k: v[[won, won, won]].copy() for k, v in demos.episode_arrays().items()}
    trainer.replay.store(episode)
    first = trainer.replay.total_stored - 3
    trainer.self_demo_ids = [first, first + 1, first + 2]  # as judge() numbers them
    positions = trainer.self_demo_positions()
    assert trainer.self_demo_ids == [first + 1, first + 2]
    assert sorted(positions.tolist()) == [(first + i) % trainer.replay.capacity for i in (1, 2)]
    _, demo_draws, own = trainer.draw_with_own(5, positions)
    drawn = {int(e) for d in own for e in d.ep}
    assert drawn <= set(positions.tolist()) and len(drawn) == 2
    assert all(len(d.ep) == trainer.demo_batch - trainer.self_rows for d in demo_draws)
    with pytest.raises(DgailError, match="needs self_demos > 0"):
        DGAILConfig(success_reward=1.0, self_demos_keep=5).resolved()
    with pytest.raises(DgailError, match="self_demos_keep is a number of episodes"):
        DGAILConfig(success_reward=1.0, self_demos=0.25, self_demos_keep=-1)


def test_without_the_bonus_nothing_is_learnt_or_added(tmp_path, keyboard_file):
    trainer = _trainer(tmp_path, read_demos(keyboard_file))
    assert trainer.success is None
    trainer.replay.store(dict(trainer.demo_buffer.data))
    gen, demo = trainer.sample_batches(1)[0]
    assert "success" not in demo
    batch = trainer.joined(gen, demo)
    with torch.no_grad():
        pi = trainer.agent.actor(batch["x"])
        torch.testing.assert_close(trainer.reward_of(batch, pi), trainer.disc.reward(batch["x"], pi))


def test_bad_success_settings_are_clear_errors(tmp_path, keyboard_file):
    with pytest.raises(DgailError, match="success_reward must be >= 0"):
        DGAILConfig(success_reward=-1.0)
    with pytest.raises(DgailError, match="demo_relabel"):
        DGAILConfig(success_reward=1.0, demo_relabel=0.5)
    with pytest.raises(DgailError, match="success_inputs must be one of"):
        DGAILConfig(success_reward=1.0, success_inputs="pixels")
    demos = read_demos(keyboard_file)  # a file whose steps are all failures: nothing to learn
    never = dataclasses.replace(demos, is_success=np.zeros_like(demos.is_success))
    with pytest.raises(DgailError, match="every step of the 12 episodes used is a failure"):
        _trainer(tmp_path, never, success_reward=1.0)


def test_self_demos_take_the_bonus_the_file_chooses(tmp_path, keyboard_file):
    """--self-demos without --success-reward on a file where the bonus is the default: the
    config holds both (the check runs once every option is set); with --success-reward 0 it is
    refused."""
    from dgail.resolve import resolve_training

    plan = resolve_training("dgail", keyboard_file, epochs=1, seed=0, self_demos=0.25)
    assert plan.config.self_demos == 0.25 and plan.config.success_reward > 0
    with pytest.raises(DgailError, match="needs success_reward > 0"):
        resolve_training("dgail", keyboard_file, epochs=1, seed=0, self_demos=0.25,
                         success_reward=0.0)


def test_cli_trains_and_resumes_with_the_bonus(tmp_path, keyboard_file, cli):
    tiny = ["--cycles", "1", "--n-envs", "2", "--updates", "3", "--batch-size", "16",
            "--test-episodes", "2", "--buffer-episodes", "20", "--workers", "0",
            "--pretrain-steps", "10"]
    run = tmp_path / "run"
    result = cli("train", "--demos", keyboard_file, "--epochs", "1", *tiny, "--run-dir", run,
                 "--success-reward", "5")
    assert result.exit_code == 0, result.output
    assert json.loads((run / "config.json").read_text())["success_reward"] == 5.0
    result = cli("train", "--resume", run, "--epochs", "2")
    assert result.exit_code == 0, result.output
    rows = (run / "metrics.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert len(rows) == 3 and "train/success/accuracy" in header
    result = cli("train", "--demos", keyboard_file, "--epochs", "1", *tiny, "--run-dir",
                 tmp_path / "bad", "--success-reward", "-1")
    assert result.exit_code == 2 and "success_reward" in result.output
    assert not (tmp_path / "bad").exists()


def _one_class_copy(src, dst, value):
    """A copy of `src` whose per-step success labels are all `value` (the goals unchanged)."""
    import shutil

    import h5py

    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        for name in f["data"]:
            labels = f["data"][name]["is_success"]
            labels[...] = np.full(labels.shape, value, labels.dtype)
    return dst


@pytest.mark.parametrize("value,word", [(0.0, "failure"), (1.0, "success")])
def test_labels_of_one_class_are_said_and_refused_before_anything_is_announced(
        tmp_path, keyboard_file, cli, value, word):
    """The bonus is the default on push files with failures; where the file's labels are of one
    class it cannot be learnt: --explain says it is not added and why, and --success-reward is
    refused (exit 2) before any chosen default is said, with no run directory made and the file
    unchanged."""
    file = _one_class_copy(keyboard_file, tmp_path / f"labels-{word}.h5", value)
    before = file.read_bytes()
    result = cli("train", "--demos", file, "--explain")
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())
    assert f"every per-step success label (is_success) of the file is a {word}" in text
    assert "--success-reward 20" not in text
    run = tmp_path / "run"
    result = cli("train", "--demos", file, "--success-reward", "5", "--epochs", "1",
                 "--run-dir", run)
    assert result.exit_code == 2
    text = " ".join(result.output.split())
    assert f"every step of the 12 episodes used is a {word}" in text
    assert "demonstrations (fewer than" not in text and "stops early" not in text
    assert not run.exists() and file.read_bytes() == before
