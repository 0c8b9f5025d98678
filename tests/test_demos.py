"""Recording real demonstrations with the builtin expert, reading them back, and bad input."""

import os
import shutil
import signal
import sys

import h5py
import numpy as np
import pytest

from dgail.data import load_demos, read_demos, validate_demos
from dgail.envs import make_env, task_seeds
from dgail.errors import DgailError
from dgail.checkpoints import load_expert
from helpers import digest
from waiting import run_ok, start_logged, wait_for


@pytest.fixture(scope="module")
def push_demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "push.h5"
    from typer.testing import CliRunner

    from dgail_cli.main import app

    result = CliRunner().invoke(app, ["demos", "record", "--env", "push", "--n", "12",
                                      "--n-envs", "6", "--out", str(path)])
    assert result.exit_code == 0, result.output
    return path


def test_round_trip_equals_what_the_expert_did(push_demos):
    demos = read_demos(push_demos, task="push")
    assert demos.n_episodes == 12 and demos.observations.shape == (12, 51, 25)
    assert demos.actions.shape == (12, 50, 4) and demos.eef_pos.shape == (12, 51, 3)
    np.testing.assert_array_equal(demos.seeds, task_seeds("record", 0, 12))
    # re-run the expert on the first batch of tasks (same batch of 6 as the recording, so the
    # same float operations): states, actions, rewards and successes are reproduced exactly
    from dgail.envs import VecEnv, rollout

    with VecEnv("push", 6, workers=0) as venv:
        again = rollout(venv, load_expert("push"), demos.seeds[:6])
    np.testing.assert_array_equal(again["observation"], demos.observations[:6])
    np.testing.assert_array_equal(again["action"], demos.actions[:6])
    np.testing.assert_array_equal(again["env_reward"], demos.rewards[:6])
    np.testing.assert_array_equal(again["is_success"], demos.is_success[:6])


def test_success_rate_attribute_matches_episodes(push_demos, cli):
    demos = read_demos(push_demos)
    final = demos.is_success[:, -1] > 0.5
    assert demos.success_rate == pytest.approx(final.mean())
    np.testing.assert_array_equal(demos.success, final.astype(int))
    with h5py.File(push_demos) as f:
        for i in range(12):
            first = f[f"data/demo_{i}"].attrs["first_success_step"]
            hits = np.flatnonzero(demos.is_success[i] > 0.5)
            assert first == (hits[0] + 1 if len(hits) else -1)
        assert f.attrs["task"] == "push" and f.attrs["env_id"] == "FetchPush-v4"
        assert len(f.attrs["expert_sha256"]) == 64
    assert validate_demos(push_demos) == []
    result = cli("demos", "validate", push_demos)
    assert result.exit_code == 0 and "valid" in result.output
    result = cli("demos", "info", push_demos)
    assert result.exit_code == 0 and "success rate" in result.output and "12" in result.output


def test_replaying_a_reset_seed_reproduces_the_first_observation(push_demos):
    demos = read_demos(push_demos)
    env = make_env("push")
    for i in (0, 7):
        obs, _ = env.reset(seed=int(demos.seeds[i]))
        # stored as float32
        np.testing.assert_array_equal(obs["observation"].astype(np.float32), demos.observations[i, 0])
        np.testing.assert_array_equal(obs["desired_goal"].astype(np.float32),
                                      demos.desired_goals[i, 0])


def test_existing_output_is_not_overwritten(push_demos, cli):
    before = digest(push_demos)
    result = cli("demos", "record", "--n", "2", "--out", push_demos)
    assert result.exit_code == 2 and "--force" in result.output
    assert digest(push_demos) == before


def corrupt_copy(src, dst, edit):
    shutil.copy(src, dst)
    with h5py.File(dst, "a") as f:
        edit(f)
    return dst


@pytest.mark.parametrize("name,edit,message", [
    ("missing", lambda f: f.__delitem__("data/demo_2/actions"), "data/demo_2/actions"),
    ("shape", lambda f: (f.__delitem__("data/demo_1/eef_pos"),
                         f.create_dataset("data/demo_1/eef_pos", data=np.zeros((51, 2)))),
     "data/demo_1/eef_pos"),
    ("nan", lambda f: f["data/demo_0/observations"].__setitem__((5, 3), np.nan),
     "data/demo_0/observations"),
    ("rate", lambda f: f.attrs.__setitem__("success_rate", 0.123), "success_rate"),
])
def test_bad_files_give_one_line_errors_and_stay_intact(push_demos, tmp_path, cli, name, edit,
                                                        message):
    bad = corrupt_copy(push_demos, tmp_path / f"{name}.h5", edit)
    before = digest(bad)
    result = cli("demos", "validate", bad)
    assert result.exit_code == 2
    assert message in result.output and str(bad) in result.output.replace("\n", "")
    assert digest(bad) == before


def test_truncated_and_non_hdf5_files(push_demos, tmp_path, cli):
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(push_demos.read_bytes()[:5000])
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5 at all")
    for path in (truncated, text, tmp_path / "missing.h5"):
        result = cli("demos", "info", path)
        assert result.exit_code == 2 and path.name in result.output
        assert len(result.output.strip().splitlines()) == 1
    with pytest.raises(DgailError, match="not 'pick-and-place'"):
        load_demos(push_demos, task="pick-and-place")


@pytest.mark.slow
def test_sigkill_mid_recording_keeps_completed_episodes_and_resumes(tmp_path):
    out = tmp_path / "killed.h5"
    parts = tmp_path / "killed.h5.parts"
    cmd = [sys.executable, "-m", "dgail", "demos", "record", "--n", "200", "--n-envs", "4",
           "--out", str(out)]
    log = tmp_path / "stderr.txt"
    proc = start_logged(cmd, log)
    wait_for(lambda: len(list(parts.glob("batch_*[0-9].npz"))) >= 3, proc,
             "three completed batches", log=log)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    assert not out.exists()
    done = sorted(parts.glob("batch_*[0-9].npz"))
    assert len(done) >= 3
    for path in done:  # every completed batch is readable
        with np.load(path, allow_pickle=False) as data:
            assert data["observation"].shape[1:] == (51, 25)
    run_ok(cmd + ["--resume"])
    assert not parts.exists()
    demos = read_demos(out)
    assert demos.n_episodes == 200
    np.testing.assert_array_equal(demos.seeds, task_seeds("record", 0, 200))
    assert validate_demos(out) == []


def test_default_demos_are_recorded_once_and_keyed_by_the_expert(tmp_path, monkeypatch):
    from dgail.recording.experts import sha256
    from dgail.checkpoints import builtin_expert_path
    from dgail.methods import default_demos

    monkeypatch.setenv("DGAIL_CACHE", str(tmp_path))
    path = default_demos("push", n=3)
    assert sha256(builtin_expert_path("push"))[:12] in path.name and path.parent == tmp_path / "demos"
    stamp = path.stat().st_mtime_ns
    assert default_demos("push", n=3) == path and path.stat().st_mtime_ns == stamp
    assert read_demos(path).n_episodes == 3


def test_the_data_layer_loads_no_trainer():
    """Recording and reading demonstrations needs the envs and a policy file, never the
    training stack (no import runs upward: data -> expert -> training); reading them needs
    nothing that records."""
    import sys

    code = ("import sys, dgail.recording.experts, dgail.data.lerobot; "
            "print(' '.join(m for m in sys.modules if m.startswith('dgail')))")
    loaded = run_ok([sys.executable, "-c", code]).stdout.split()
    assert "dgail.recording.experts" in loaded
    for trainer in ("dgail.loop", "dgail.offpolicy", "dgail.expert", "dgail.methods",
                    "dgail.algos", "dgail.discriminator"):
        assert trainer not in loaded
    code = ("import sys, dgail.data, dgail.data.parts, dgail.data.convert, dgail.data.curate; "
            "print(' '.join(m for m in sys.modules if m.startswith('dgail')))")
    data_only = run_ok([sys.executable, "-c", code]).stdout.split()
    assert "dgail.data.parts" in data_only
    for above in ("dgail.recording", "dgail.teleop", "dgail.render", "dgail.checkpoints"):
        assert above not in data_only


def test_mse_readings_are_the_stated_conversions():
    from dgail.evaluation import mse_readings, trajectory_mse_cm2

    reference = np.zeros((3, 51, 3))
    eef = reference.copy()
    eef[0, 1:, 0] = 0.01  # 1 cm off at every compared step: 1 cm^2
    eef[1, 1:, 1] = 0.02  # 2 cm: 4 cm^2
    eef[2, 1:, 2] = 0.03  # 3 cm: 9 cm^2
    success = np.ones((3, 50))
    success[2, -1] = 0  # task 2 fails at the last step
    r = mse_readings(trajectory_mse_cm2(eef, reference), success, np.ones((3, 50)))
    assert r["mse_cm2"] == pytest.approx(14 / 3)
    assert r["mse_cm2_per_coordinate"] == pytest.approx(14 / 9)
    assert r["mse_m2"] == pytest.approx(14 / 3 * 1e-4)
    assert r["both_successful_tasks"] == 2 and r["mse_cm2_both_successful"] == pytest.approx(2.5)
    assert r["mse_cm2_median"] == pytest.approx(4.0) and r["rmse_cm"] == pytest.approx(2.0)


def test_demos_compare_the_expert_against_a_noisy_run_of_itself(push_demos, tmp_path, cli):
    import json

    same = cli("demos", "compare", push_demos, push_demos, "--json", tmp_path / "same.json")
    assert same.exit_code == 0, same.output
    assert json.loads((tmp_path / "same.json").read_text())["mse_cm2"] == 0
    noisy = tmp_path / "noisy.h5"
    assert cli("demos", "record", "--env", "push", "--n", "12", "--n-envs", "6", "--noise",
               "0.2", "--out", noisy).exit_code == 0
    result = cli("demos", "compare", noisy, push_demos, "--json", tmp_path / "noisy.json")
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "noisy.json").read_text())
    assert doc["episodes"] == 12 and doc["mse_cm2"] > 0.1
    assert doc["mse_cm2_per_coordinate"] == pytest.approx(doc["mse_cm2"] / 3)
    # an existing --json is not overwritten
    before = (tmp_path / "noisy.json").read_text()
    again = cli("demos", "compare", noisy, push_demos, "--json", tmp_path / "noisy.json")
    assert again.exit_code == 2 and (tmp_path / "noisy.json").read_text() == before


def test_demos_compare_refuses_other_tasks(push_demos, tmp_path, cli):
    other = tmp_path / "other-seed.h5"
    assert cli("demos", "record", "--env", "push", "--n", "4", "--n-envs", "4", "--seed", "9",
               "--out", other).exit_code == 0
    result = cli("demos", "compare", other, push_demos)
    assert result.exit_code == 2
    assert "other tasks" in result.output and "other-seed.h5" in result.output
