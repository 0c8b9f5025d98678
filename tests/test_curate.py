"""`dgail demos merge|filter|split|info --episodes|view` on small real files (dgail.data.curate)."""

import json

import h5py
import numpy as np
import pytest

from dgail.checkpoints import load_expert
from dgail.data import load_demos, validate_demos
from dgail.data.hdf5 import write_demos
from dgail.envs import VecEnv, rollout, task_seeds

from helpers import digest


def provenance(path):
    with h5py.File(path, "r") as f:
        names = sorted(f["data"], key=lambda k: int(k.split("_")[1]))
        return [(f["data"][k].attrs["source_file"], int(f["data"][k].attrs["source_episode"]))
                for k in names], json.loads(f.attrs["curated"])


@pytest.fixture(scope="module")
def second_file(tmp_path_factory):
    """Four more push episodes from other seeds, by the builtin expert (successes)."""
    with VecEnv("push", 4, workers=0) as venv:
        episodes = rollout(venv, load_expert("push"), task_seeds("record", 7, 4))
    path = tmp_path_factory.mktemp("second") / "still.h5"
    return write_demos(path, episodes, {"task": "push", "env_id": "FetchPush-v4"})


@pytest.fixture(scope="module")
def pick_file(tmp_path_factory):
    with VecEnv("pick-and-place", 2, workers=0) as venv:
        episodes = rollout(venv, lambda o, g: np.zeros((len(o), 4), np.float32),
                           task_seeds("record", 0, 2))
    path = tmp_path_factory.mktemp("pick") / "pick.h5"
    return write_demos(path, episodes, {"task": "pick-and-place",
                                        "env_id": "FetchPickAndPlace-v4"})


def test_merge_keeps_order_provenance_and_recomputes_success(tmp_path, demo_file, second_file,
                                                             cli):
    a, b = load_demos(demo_file), load_demos(second_file)
    out = tmp_path / "merged.h5"
    result = cli("demos", "merge", demo_file, second_file, "--out", out)
    assert result.exit_code == 0, result.output
    merged = load_demos(out)
    assert merged.n_episodes == a.n_episodes + b.n_episodes
    np.testing.assert_array_equal(merged.actions, np.concatenate([a.actions, b.actions]))
    np.testing.assert_array_equal(merged.seeds, np.concatenate([a.seeds, b.seeds]))
    final = np.concatenate([a.is_success[:, -1], b.is_success[:, -1]]) > 0.5
    assert merged.success_rate == pytest.approx(final.mean())
    rows, curated = provenance(out)
    assert rows == ([(str(demo_file), i) for i in range(a.n_episodes)]
                    + [(str(second_file), i) for i in range(b.n_episodes)])
    assert curated["operation"] == "merge"
    assert [s["path"] for s in curated["sources"]] == [str(demo_file), str(second_file)]
    assert validate_demos(out) == []


def test_filter_by_success_range_steps_and_seeds(tmp_path, demo_file, second_file, cli):
    merged = tmp_path / "merged.h5"
    assert cli("demos", "merge", demo_file, second_file, "--out", merged).exit_code == 0
    demos = load_demos(merged)
    final = demos.is_success[:, -1] > 0.5
    assert 0 < final.sum() < demos.n_episodes  # the fixture has successes and failures

    out = tmp_path / "ok.h5"
    assert cli("demos", "filter", merged, "--out", out, "--success-only").exit_code == 0
    kept = load_demos(out)
    assert kept.success_rate == 1.0 and kept.n_episodes == final.sum()
    assert [e for _, e in provenance(out)[0]] == list(np.flatnonzero(final))

    out = tmp_path / "range.h5"
    assert cli("demos", "filter", merged, "--out", out, "--episodes", "1:3,7,-1").exit_code == 0
    assert [e for _, e in provenance(out)[0]] == [1, 2, 7, demos.n_episodes - 1]

    first = np.where((demos.is_success > 0.5).any(1), np.argmax(demos.is_success > 0.5, 1) + 1,
                     -1)
    k = int(np.sort(first[first > 0])[0])
    out = tmp_path / "fast.h5"
    assert cli("demos", "filter", merged, "--out", out, "--max-steps-to-success", k).exit_code == 0
    assert [e for _, e in provenance(out)[0]] == list(np.flatnonzero((first > 0) & (first <= k)))

    out = tmp_path / "seeds.h5"
    wanted = [int(demos.seeds[2]), int(demos.seeds[8])]
    result = cli("demos", "filter", merged, "--out", out, "--seeds", f"{wanted[0]},{wanted[1]}")
    assert result.exit_code == 0, result.output
    np.testing.assert_array_equal(load_demos(out).seeds, wanted)


def test_split_is_disjoint_complete_and_deterministic(tmp_path, demo_file, second_file, cli):
    merged = tmp_path / "merged.h5"
    assert cli("demos", "merge", demo_file, second_file, "--out", merged).exit_code == 0
    n = load_demos(merged).n_episodes
    sides = {}
    for run in ("a", "b", "c"):
        seed = 1 if run == "c" else 0
        result = cli("demos", "split", merged, "--val", "0.3", "--seed", seed,
                     "--out-dir", tmp_path / run)
        assert result.exit_code == 0, result.output
        train = [e for _, e in provenance(tmp_path / run / "merged-train.h5")[0]]
        val = [e for _, e in provenance(tmp_path / run / "merged-val.h5")[0]]
        assert len(val) == 3 and not set(train) & set(val) and sorted(train + val) == list(range(n))
        sides[run] = (train, val)
    assert sides["a"] == sides["b"]  # same seed, same split
    assert sides["a"] != sides["c"]


def test_bad_inputs_exit_2_and_write_nothing(tmp_path, demo_file, second_file, pick_file, cli):
    before = {p: digest(p) for p in (demo_file, second_file, pick_file)}
    out = tmp_path / "x.h5"
    result = cli("demos", "merge", demo_file, pick_file, "--out", out)
    assert result.exit_code == 2
    assert str(demo_file) in result.output and str(pick_file) in result.output
    assert "task" in result.output
    result = cli("demos", "filter", second_file, "--out", out, "--success-only",
                 "--episodes", "0:0")
    assert result.exit_code == 2 and "select no episode" in result.output
    result = cli("demos", "filter", second_file, "--out", out, "--episodes", "99")
    assert result.exit_code == 2 and "out of range" in result.output
    result = cli("demos", "split", second_file, "--val", "1.5", "--out-dir", tmp_path / "s")
    assert result.exit_code == 2
    assert not out.exists() and not (tmp_path / "s").exists()
    assert not list(tmp_path.glob("*.tmp"))
    # an existing target is not overwritten without --force
    out.write_bytes(b"keep me")
    result = cli("demos", "merge", demo_file, second_file, "--out", out)
    assert result.exit_code == 2 and out.read_bytes() == b"keep me"
    assert {p: digest(p) for p in before} == before


def test_an_interrupted_write_leaves_no_partial_file(tmp_path, demo_file, monkeypatch):
    from dgail.data import curate, hdf5

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(hdf5, "episode_stats", boom)
    out = tmp_path / "half.h5"
    with pytest.raises(KeyboardInterrupt):
        curate.filter_demos(demo_file, out, episodes="0:3")
    assert not out.exists() and not list(tmp_path.iterdir())


def test_info_lists_the_episodes(demo_file, cli):
    demos = load_demos(demo_file)
    result = cli("demos", "info", demo_file, "--episodes", "0:2")
    assert result.exit_code == 0, result.output
    for i in (0, 1):
        assert str(demos.seeds[i]) in result.output
    assert str(demos.seeds[2]) not in result.output


@pytest.mark.slow
def test_view_renders_a_recorded_episode(tmp_path, demo_file, cli):
    from dgail.render import read_video

    out = tmp_path / "ep3.mp4"
    result = cli("demos", "view", demo_file, "--episode", "3", "--video", out, "--size", "64")
    assert result.exit_code == 0, result.output
    frames = read_video(out)
    assert frames.shape[0] == load_demos(demo_file).actions.shape[1] + 1
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.5  # the arm moved


def test_train_reports_the_policy_and_d_on_held_out_demonstrations(tmp_path, demo_file,
                                                                  second_file, cli):
    split = tmp_path / "split"
    merged = tmp_path / "merged.h5"
    assert cli("demos", "merge", demo_file, second_file, "--out", merged).exit_code == 0
    assert cli("demos", "split", merged, "--val", "0.3", "--out-dir", split).exit_code == 0
    run = tmp_path / "run"
    result = cli("train", "--demos", split / "merged-train.h5", "--val-demos",
                 split / "merged-val.h5", "--epochs", "2", "--cycles", "1", "--n-envs", "2",
                 "--test-episodes", "2", "--updates", "20", "--batch-size", "32", "--workers",
                 "0", "--pretrain-steps", "200", "--run-dir", run)
    assert result.exit_code == 0, result.output
    import csv

    rows = list(csv.DictReader((run / "metrics.csv").open()))
    assert len(rows) == 2
    for row in rows:
        for key in ("val/bc_mse", "val/bc_mse_train", "val/d_demo", "val/d_demo_train"):
            assert np.isfinite(float(row[key])), key
        assert 0 <= float(row["val/d_demo"]) <= 1
    # behaviour cloning fits the training demonstrations better than the held-out ones
    assert float(rows[-1]["val/bc_mse_train"]) < float(rows[-1]["val/bc_mse"])
    assert json.loads((run / "config.json").read_text())["loop"]["val_demos"] == str(
        split / "merged-val.h5")
    result = cli("train", "--demos", demo_file, "--val-demos", tmp_path / "missing.h5",
                 "--epochs", "1", "--workers", "0", "--run-dir", tmp_path / "bad")
    assert result.exit_code == 2 and "missing.h5" in result.output
    assert not (tmp_path / "bad").exists()


def test_demo_validation_measures_the_policy_on_the_first_steps_of_both_sets(demo_file):
    """dgail.evaluation.DemoValidation, as the loop runs it each epoch: the action error of the
    deterministic policy on at most `rows` held-out steps and on as many training steps (D's
    output only with a discriminator); the held-out file checked against the task at once."""
    from types import SimpleNamespace

    from dgail.errors import DgailError
    from dgail.evaluation import DemoValidation

    demos = load_demos(demo_file)
    zero = SimpleNamespace(policy=lambda: lambda obs, goal: np.zeros((len(obs), 4), np.float32))
    validation = DemoValidation(demo_file, "push", rows=120)
    obs, goal, action = validation.held
    assert obs.shape == (120, 25) and goal.shape == (120, 3) and action.dtype == np.float32
    np.testing.assert_array_equal(action, demos.actions.reshape(-1, 4)[:120])
    np.testing.assert_array_equal(obs[50], demos.observations[1, 0])  # episode 1, step 0
    train = {"observation": demos.observations[::-1], "desired_goal": demos.desired_goals[::-1],
             "action": demos.actions[::-1]}
    out = validation.metrics(zero, SimpleNamespace(data=train))
    assert set(out) == {"val/bc_mse", "val/bc_mse_train"}
    expected = np.square(demos.actions[::-1].reshape(-1, 4)[:120]).sum(-1).mean()
    assert out["val/bc_mse_train"] == pytest.approx(float(expected))
    assert out["val/bc_mse"] == pytest.approx(float(np.square(action).sum(-1).mean()))
    assert set(DemoValidation(demo_file, "push").metrics(zero)) == {"val/bc_mse"}
    with pytest.raises(DgailError, match="pick-and-place"):
        DemoValidation(demo_file, "pick-and-place")


def test_curation_reads_lerobot_inputs_too(tmp_path, cli):
    """A LeRobot directory written by lerobot 0.4.4 (tests/data/push_lerobot) merged with itself
    and filtered: the arrays are the directory's."""
    from pathlib import Path

    source = Path(__file__).parent / "data" / "push_lerobot"
    ours = load_demos(source)
    out = tmp_path / "twice.h5"
    result = cli("demos", "merge", source, source, "--out", out)
    assert result.exit_code == 0, result.output
    merged = load_demos(out)
    np.testing.assert_array_equal(merged.observations,
                                  np.concatenate([ours.observations, ours.observations]))
    assert provenance(out)[0][ours.n_episodes] == (str(source), 0)
    out = tmp_path / "last.h5"
    assert cli("demos", "filter", source, "--out", out, "--episodes", "-1").exit_code == 0
    np.testing.assert_array_equal(load_demos(out).actions, ours.actions[-1:])
