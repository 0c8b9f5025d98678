"""Minari datasets: dgail's export read by minari's own loader, the round trip back to dgail, a
dataset installed by id where minari's loader and CLI find it, a dataset made with minari's
DataCollector trained on, and a non-Fetch dataset refused."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

minari = pytest.importorskip("minari")

from dgail.data import load_demos  # noqa: E402
from dgail.envs import make_env  # noqa: E402

from helpers import digest  # noqa: E402


@pytest.fixture(scope="module")
def exported(tmp_path_factory, demo_file):
    out = tmp_path_factory.mktemp("minari") / "push-scripted-v0"
    from dgail.data.convert import export_minari

    export_minari(demo_file, out)
    return out


def test_minaris_loader_reads_the_export(exported, demo_file):
    ours = load_demos(demo_file)
    dataset = minari.MinariDataset(exported / "data")
    assert dataset.total_episodes == ours.n_episodes
    assert dataset.total_steps == ours.actions.size // ours.actions.shape[-1]
    assert dataset.spec.env_spec.id == "FetchPush-v4"
    episode = next(dataset.iterate_episodes([2]))
    for key, ref in (("observation", ours.observations), ("achieved_goal", ours.achieved_goals),
                     ("desired_goal", ours.desired_goals)):
        np.testing.assert_array_equal(episode.observations[key][0], ref[2, 0])
        np.testing.assert_array_equal(episode.observations[key][-1], ref[2, -1])
    np.testing.assert_array_equal(episode.actions, ours.actions[2])
    np.testing.assert_array_equal(episode.rewards, ours.rewards[2])
    assert not episode.terminations.any() and episode.truncations[-1]
    seeds = [m["seed"] for m in dataset.storage.get_episode_metadata([0, 2])]
    assert seeds == [int(ours.seeds[0]), int(ours.seeds[2])]
    env = dataset.recover_environment()
    try:
        assert env.spec.id == "FetchPush-v4"
        obs, _ = env.reset(seed=int(ours.seeds[2]))
        np.testing.assert_allclose(obs["observation"], ours.observations[2, 0], atol=1e-6)
    finally:
        env.close()
    # and by id, with the directory under MINARI_DATASETS_PATH
    os.environ["MINARI_DATASETS_PATH"] = str(exported.parent)
    try:
        assert minari.load_dataset("push-scripted-v0").total_episodes == ours.n_episodes
    finally:
        del os.environ["MINARI_DATASETS_PATH"]


def test_round_trip_gives_identical_arrays(exported, demo_file, cli):
    ours, back = load_demos(demo_file), load_demos(f"minari:{exported}")
    for name in ("observations", "achieved_goals", "desired_goals", "actions", "rewards",
                 "is_success", "eef_pos", "seeds", "success"):
        np.testing.assert_array_equal(getattr(back, name), getattr(ours, name), err_msg=name)
    assert back.task == "push" and back.success_rate == ours.success_rate
    result = cli("demos", "info", exported)
    assert result.exit_code == 0 and "FetchPush-v4" in result.output


def test_cli_export_refuses_an_existing_target_and_writes_atomically(tmp_path, demo_file, cli):
    out = tmp_path / "taken"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    before = digest(demo_file)
    result = cli("demos", "export", demo_file, "--to", "minari", out)
    assert result.exit_code == 2 and (out / "keep.txt").read_text() == "mine"
    result = cli("demos", "export", demo_file, "--to", "minari", tmp_path / "fresh")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "fresh" / "data" / "metadata.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fresh", "taken"]  # no leftovers
    assert digest(demo_file) == before


def test_install_puts_the_dataset_where_minari_finds_it_by_id(tmp_path, demo_file, cli,
                                                             monkeypatch):
    root = tmp_path / "datasets"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    result = cli("demos", "export", demo_file, "--to", "minari", "--install",
                 "--author-email", "someone@example.org")
    assert result.exit_code == 0, result.output
    dataset_id = "dgail/push/scripted-v0"  # the default: dgail/<task>/<file name>-v0
    assert dataset_id in result.output
    dataset = minari.load_dataset(dataset_id)
    ours = load_demos(demo_file)
    assert dataset.total_episodes == ours.n_episodes == 6
    assert dataset.spec.env_spec.id == "FetchPush-v4"
    meta = dataset.storage.metadata
    assert meta["author"] == {"dgail"} and meta["author_email"] == {"someone@example.org"}
    assert meta["code_permalink"] == "dgail 0.1.0" and meta["algorithm_name"]
    assert "6 demonstrations of FetchPush-v4" in meta["description"]
    assert any(r.startswith("gymnasium-robotics") for r in meta["requirements"])
    assert "ref_min_score" not in meta  # see dgail.data.minari.minari_metadata
    assert json.loads(meta["eval_env_spec"])["id"] == "FetchPush-v4"
    assert dataset_id in minari.list_local_datasets()
    np.testing.assert_array_equal(load_demos(root / dataset_id).actions, ours.actions)
    assert sorted(p.name for p in root.iterdir()) == ["dgail"]  # no build directory left
    exe = Path(sys.executable).with_name("minari")
    if exe.is_file():  # minari's own CLI, in a terminal wide enough for its tables
        env = {**os.environ, "COLUMNS": "200"}
        listed = subprocess.run([exe, "list", "local"], capture_output=True, text=True, env=env,
                                timeout=120)
        assert listed.returncode == 0 and dataset_id in listed.stdout, listed.stdout
        shown = subprocess.run([exe, "show", dataset_id], capture_output=True, text=True,
                               env=env, timeout=120)
        assert shown.returncode == 0 and "FetchPush-v4" in shown.stdout, shown.stdout


def test_install_refuses_a_taken_or_malformed_id_and_overwrites_nothing(tmp_path, demo_file,
                                                                       cli, monkeypatch):
    root = tmp_path / "datasets"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    taken = root / "dgail" / "push" / "mine-v0" / "data"
    taken.mkdir(parents=True)
    (taken / "metadata.json").write_text("{}")
    for dataset_id, message in (("dgail/push/mine-v0", "exists already"),
                                ("dgail/push/mine-v0/inner/x-v0", "not a namespace"),
                                ("push-v0", "namespace/name-vN"),
                                ("dgail/push/expert", "namespace/name-vN"),
                                ("dgail/push/a b-v0", "namespace/name-vN"),
                                ("../escape/x-v0", "namespace/name-vN")):
        result = cli("demos", "export", demo_file, "--to", "minari", "--install",
                     "--dataset-id", dataset_id)
        assert result.exit_code == 2 and message in result.output, (dataset_id, result.output)
    assert (taken / "metadata.json").read_text() == "{}"
    assert sorted(str(p.relative_to(root)) for p in root.rglob("*")) == [
        "dgail", "dgail/push", "dgail/push/mine-v0", "dgail/push/mine-v0/data",
        "dgail/push/mine-v0/data/metadata.json"]
    for extra in (["--to", "hdf5"], ["--to", "minari", str(tmp_path / "dir")]):
        assert cli("demos", "export", demo_file, *extra, "--install").exit_code == 2
    assert not (tmp_path / "dir").exists()


def _collect(root, env_id, steps_policy, episodes, dataset_id):
    from minari import DataCollector

    import gymnasium as gym

    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        env = DataCollector(gym.make(env_id) if "Fetch" not in env_id else make_env("push"))
        for i in range(episodes):
            env.reset(seed=100 + i)
            done = False
            while not done:
                _, _, terminated, truncated, _ = env.step(steps_policy(env))
                done = terminated or truncated
        env.create_dataset(dataset_id, algorithm_name="scripted")
        env.close()
    finally:
        del os.environ["MINARI_DATASETS_PATH"]
    return root / dataset_id


def test_a_datacollector_dataset_on_fetchpush_trains(tmp_path, cli):
    rng = np.random.default_rng(0)
    path = _collect(tmp_path, "FetchPush-v4",
                    lambda env: rng.uniform(-1, 1, 4).astype(np.float32), 3, "push-random-v0")
    demos = load_demos(path)
    assert demos.n_episodes == 3 and demos.task == "push"
    np.testing.assert_array_equal(demos.seeds, [100, 101, 102])
    run = tmp_path / "run"
    result = cli("train", "--demos", f"minari:{path}", "--epochs", "1", "--cycles", "1",
                 "--n-envs", "2", "--test-episodes", "2", "--updates", "2", "--batch-size",
                 "16", "--workers", "0", "--pretrain-steps", "0", "--run-dir", run)
    assert result.exit_code == 0, result.output
    config = json.loads((run / "config.json").read_text())
    assert config["demos"] == f"minari:{path}"
    assert len((run / "metrics.csv").read_text().splitlines()) == 2


def test_a_dataset_of_another_env_is_refused_naming_it(tmp_path, cli):
    path = _collect(tmp_path, "Pendulum-v1", lambda env: env.action_space.sample(), 1,
                    "pendulum-v0")
    result = cli("demos", "info", path)
    assert result.exit_code == 2 and "Pendulum-v1" in result.output
