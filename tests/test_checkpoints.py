"""Checkpoints: round trip, refused inputs, nothing ever unpickled; bad input on --resume."""

import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors import safe_open
from safetensors.torch import save_file
from typer.testing import CliRunner

from dgail_cli.main import app
from dgail.checkpoints import PolicyCheckpoint, policy_meta, save_checkpoint
from dgail.envs import task_spec
from dgail.errors import DgailError
from dgail.offpolicy import DDPG
from dgail.runs import RunDir

from helpers import invoke


def make_agent(task="push", seed=3):
    agent = DDPG(task_spec(task), seed=seed)
    rng = np.random.default_rng(seed)
    agent.update_normalizers(rng.normal(size=(100, agent.spec.obs_dim)),
                             rng.normal(size=(100, agent.spec.goal_dim)))
    return agent


def test_round_trip_gives_identical_actions(tmp_path):
    agent = make_agent()
    path = save_checkpoint(tmp_path / "p.safetensors", policy_meta(agent, {"kind": "policy"}),
                           {"actor": agent.actor})
    loaded = PolicyCheckpoint(path, task="push")
    rng = np.random.default_rng(0)
    obs, goal = rng.normal(size=(32, 25)).astype(np.float32), rng.normal(size=(32, 3)).astype(np.float32)
    np.testing.assert_array_equal(loaded.act(obs, goal), agent.act(obs, goal))


def test_checkpoint_for_another_task_is_refused(tmp_path, cli):
    agent = make_agent()
    path = save_checkpoint(tmp_path / "p.safetensors", policy_meta(agent), {"actor": agent.actor})
    with pytest.raises(DgailError, match="for task 'push', not 'pick-and-place'"):
        PolicyCheckpoint(path, task="pick-and-place")
    result = cli("expert", "eval", "--env", "pick-and-place", "--expert", path, "--episodes", "2")
    assert result.exit_code == 2
    assert "push" in result.output and len(result.output.strip().splitlines()) == 1


def test_checkpoint_of_another_shape_is_refused(tmp_path):
    agent = make_agent()
    meta = policy_meta(agent)
    meta["architecture"]["hidden"] = [64, 64]
    path = save_checkpoint(tmp_path / "p.safetensors", meta, {"actor": agent.actor})
    with pytest.raises(DgailError, match="shape"):
        PolicyCheckpoint(path, task="push")


def test_not_a_checkpoint(tmp_path, cli):
    bad = tmp_path / "junk.safetensors"
    bad.write_bytes(b"\x80\x04not a safetensors file")
    with pytest.raises(DgailError, match="not a safetensors checkpoint"):
        PolicyCheckpoint(bad)
    result = cli("expert", "eval", "--expert", bad, "--episodes", "2")
    assert result.exit_code == 2 and "junk.safetensors" in result.output
    assert bad.read_bytes() == b"\x80\x04not a safetensors file"  # input left intact


# ------------------------------------------------------------------ nothing is ever unpickled
# Loading reads tensors and JSON (checkpoints) or plain arrays (the replay `--resume` restores),
# never pickles. The payloads below are real pickles: unpickling one creates SENTINEL (an
# `open(path, "w")`), so a loader that fell back to torch.load(weights_only=False) or
# np.load(allow_pickle=True) would leave the file behind, whatever error it raised after.


class OpensASentinel:
    """Unpickling this object calls open(path, "w")."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def pickle_payloads(sentinel):
    """Bytes of a plain pickle and of a torch.save file (zip) that would create `sentinel`."""
    evil = OpensASentinel(sentinel)
    scratch = Path(sentinel).with_name("torch-save.pt")
    torch.save({"module/actor/net.0.weight": evil, "dgail": evil}, scratch)
    data = scratch.read_bytes()
    scratch.unlink()
    return {"pickle": pickle.dumps(evil, protocol=2), "torch.save": data}


def files(root):
    """Every file under `root` with its bytes (a missing `root`: None), to show nothing changed."""
    root = Path(root)
    if not root.exists():
        return None
    if root.is_file():
        return root.read_bytes()
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory, demo_file):
    """A real one-epoch DGAIL run (checkpoints, persisted replay), to be copied per test."""
    run = tmp_path_factory.mktemp("trained") / "run"
    tiny = ["--epochs", "1", "--cycles", "1", "--n-envs", "2", "--updates", "1",
            "--batch-size", "16", "--test-episodes", "1", "--buffer-episodes", "20",
            "--workers", "0", "--pretrain-steps", "1"]
    result = invoke("train", "--demos", demo_file, *tiny, "--run-dir", run)
    assert result.exit_code == 0, result.output
    assert (run / "checkpoints" / "last.safetensors").is_file()
    assert len(list((run / "replay").glob("epoch_*.npz"))) == 1
    return run


@pytest.fixture
def run_copy(trained_run, tmp_path):
    dest = tmp_path / "run"
    shutil.copytree(trained_run, dest)
    return dest


def test_an_undamaged_copy_of_the_run_resumes(run_copy, cli):
    """The control for the tests below: their errors come from the damage they do."""
    result = cli("train", "--resume", run_copy, "--epochs", "2")
    assert result.exit_code == 0, result.output
    assert len(RunDir.open(run_copy).metrics()) == 2


def one_line_error(result, *names):
    """Exit code 2 and a single line that names every one of `names`."""
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    for name in names:
        assert str(name) in lines[0], (name, result.output)


@pytest.mark.parametrize("kind", ["pickle", "torch.save"])
def test_a_pickle_where_a_checkpoint_belongs_is_never_unpickled(kind, tmp_path, run_copy, cli):
    sentinel = tmp_path / "SENTINEL"
    payload = pickle_payloads(sentinel)[kind]
    # torch.load(path) hands a path ending in .safetensors to safetensors: the .pt name is the
    # one a torch.load fallback would unpickle
    for name in ("policy.safetensors", "policy.pt"):
        alone = tmp_path / name
        alone.write_bytes(payload)
        with pytest.raises(DgailError, match=rf"{name}: not a safetensors checkpoint"):
            PolicyCheckpoint(alone)
        one_line_error(cli("eval", alone, "--episodes", "1", "--workers", "0"), alone)
        assert not sentinel.exists(), f"a loader unpickled {name}"
        assert alone.read_bytes() == payload
    last = run_copy / "checkpoints" / "last.safetensors"
    last.write_bytes(payload)
    before = files(run_copy)
    one_line_error(cli("eval", run_copy, "--checkpoint", "last", "--episodes", "1",
                       "--workers", "0"), last)
    one_line_error(cli("train", "--resume", run_copy, "--epochs", "2"), last)
    assert not sentinel.exists(), "a loader unpickled last.safetensors"
    assert files(run_copy) == before


def replay_payloads(sentinel, path):
    """Files that could sit at replay/epoch_00000.npz: a bare pickle, an .npz whose `action`
    array holds pickled objects, and garbage bytes."""
    evil = OpensASentinel(sentinel)
    with open(path, "wb") as f:  # np.savez pickles object arrays (allow_pickle=True)
        np.savez(f, observation=np.zeros((1, 51, 25), np.float32),
                 achieved_goal=np.zeros((1, 51, 3), np.float32),
                 desired_goal=np.zeros((1, 51, 3), np.float32),
                 action=np.array([evil], dtype=object))
    return {"pickle": pickle.dumps(evil, protocol=2), "object-array": path.read_bytes(),
            "garbage": b"\x93NUMPY garbage, not arrays" * 3}


def damage_replay(run, tmp_path, kind):
    """The run's replay chunk replaced by replay_payloads' `kind`: (the sentinel a pickle would
    create, the chunk)."""
    sentinel = tmp_path / "SENTINEL"
    chunk = run / "replay" / "epoch_00000.npz"
    chunk.write_bytes(replay_payloads(sentinel, tmp_path / "scratch.npz")[kind])
    return sentinel, chunk


@pytest.mark.parametrize("kind", ["pickle", "object-array"])
def test_a_pickle_in_the_persisted_replay_is_never_unpickled(kind, tmp_path, run_copy):
    sentinel, _ = damage_replay(run_copy, tmp_path, kind)
    before = files(run_copy)
    loaded = None
    try:  # the kind of error: the next test
        loaded = RunDir.open(run_copy).load_replay_chunks(1, 20)
    except Exception:
        pass
    result = CliRunner().invoke(app, ["train", "--resume", str(run_copy), "--epochs", "2"])
    assert not sentinel.exists(), "the replay loader unpickled the file"
    assert loaded is None and result.exit_code != 0, "a replay chunk of pickles was loaded"
    assert files(run_copy) == before


@pytest.mark.parametrize("kind", ["pickle", "object-array", "garbage"])
def test_a_replay_chunk_that_is_not_plain_arrays_is_a_clear_error(kind, tmp_path, run_copy,
                                                                 cli):
    sentinel, chunk = damage_replay(run_copy, tmp_path, kind)
    before = files(run_copy)
    one_line_error(cli("train", "--resume", run_copy, "--epochs", "2"), chunk)
    assert not sentinel.exists() and files(run_copy) == before


def rewrite_metadata(path, edit):
    """The checkpoint at `path` with its tensors kept and its header metadata `edit`ed."""
    with safe_open(str(path), framework="pt") as f:
        tensors = {k: f.get_tensor(k) for k in f.keys()}
        metadata = f.metadata()
    save_file(tensors, str(path), metadata=edit(dict(metadata)))
    return path


@pytest.mark.parametrize("version", [2, 0, "1", None])
def test_a_checkpoint_of_another_format_version_is_refused(version, tmp_path, cli):
    agent = make_agent()
    path = save_checkpoint(tmp_path / "v.safetensors", policy_meta(agent, {"kind": "policy"}),
                           {"actor": agent.actor})
    PolicyCheckpoint(path, task="push")  # loads as written

    def set_version(metadata):
        doc = json.loads(metadata["dgail"])
        doc["format_version"] = version
        return {**metadata, "dgail": json.dumps(doc)}

    rewrite_metadata(path, set_version)
    with pytest.raises(DgailError, match=rf"v\.safetensors: format_version {version!r}, "
                                         "expected 1"):
        PolicyCheckpoint(path, task="push")
    one_line_error(cli("eval", path, "--episodes", "1", "--workers", "0"), path,
                   f"format_version {version!r}")


@pytest.mark.parametrize("metadata", [None, {"format": "pt"}])
def test_a_safetensors_file_without_dgail_metadata_is_refused(metadata, tmp_path, cli):
    agent = make_agent()
    path = tmp_path / "bare.safetensors"
    save_file({f"module/actor/{k}": v.contiguous() for k, v in agent.actor.state_dict().items()},
              str(path), metadata=metadata)
    with pytest.raises(DgailError, match="bare.safetensors: missing the 'dgail' JSON metadata"):
        PolicyCheckpoint(path)
    one_line_error(cli("eval", path, "--episodes", "1", "--workers", "0"), path, "'dgail'")
    save_file({"x": torch.zeros(1)}, str(path), metadata={"dgail": "{not json"})
    with pytest.raises(DgailError, match="bare.safetensors: metadata key 'dgail' is not valid"):
        PolicyCheckpoint(path)


# ------------------------------------------------------------------ bad input on --resume

@pytest.mark.parametrize("case", ["empty", "other-files", "missing", "a-file", "bad-config"])
@pytest.mark.parametrize("command", [["train"], ["expert", "train"]])
def test_resume_of_what_is_not_a_run_directory_exits_2_and_changes_nothing(case, command,
                                                                          tmp_path, cli):
    target = tmp_path / "target"
    if case == "empty":
        target.mkdir()
    elif case == "other-files":  # a checkpoint, but no config.json
        (target / "checkpoints").mkdir(parents=True)
        (target / "checkpoints" / "last.safetensors").write_bytes(b"\x00" * 64)
        (target / "notes.txt").write_text("my notes\n")
    elif case == "a-file":
        target.write_text("not a directory\n")
    elif case == "bad-config":
        target.mkdir()
        (target / "config.json").write_text('{"method": "dgail", ')
    before = files(target)
    result = cli(*command, "--resume", target, "--epochs", "2")
    one_line_error(result, target / "config.json" if case == "bad-config" else target)
    assert files(target) == before


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty"])
def test_resume_with_a_corrupt_last_checkpoint_exits_2_and_changes_nothing(damage, run_copy, cli):
    last = run_copy / "checkpoints" / "last.safetensors"
    good = last.read_bytes()
    last.write_bytes({"garbage": np.random.default_rng(0).bytes(4096),
                      "truncated": good[: len(good) // 2], "empty": b""}[damage])
    before = files(run_copy)
    result = cli("train", "--resume", run_copy, "--epochs", "2")
    one_line_error(result, last)
    assert files(run_copy) == before
