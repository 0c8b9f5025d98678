"""The experts shipped in the package load and do their job."""

import json

import pytest

from dgail.checkpoints import builtin_policy, read_checkpoint
from dgail.errors import DgailError


@pytest.mark.parametrize("task, floor", [("push", 0.95),  # 99.7 % on 1000 held-out when shipped
                                         ("pick-and-place", 0.95)])  # 99.6 %
def test_builtin_expert_succeeds(cli, tmp_path, task, floor):
    out = tmp_path / "eval.json"
    result = cli("expert", "eval", "--env", task, "--expert", "builtin", "--episodes", "20",
                 "--n-envs", "10", "--json", out)
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    assert doc["episodes"] == 20 and doc["success_rate"] >= floor
    assert doc["seed_range"][0] >= 1_500_000_000  # held-out seeds


@pytest.mark.parametrize("name", ["expert-push", "expert-pick-and-place"])
def test_shipped_checkpoints_are_self_describing(name):
    try:
        path = builtin_policy(name)
    except DgailError:
        pytest.skip(f"{name} not shipped in this build")
    _, meta = read_checkpoint(path)
    assert meta["kind"] == "policy" and meta["method"] == "ddpg-her"
    assert meta["task"] == name.removeprefix("expert-")
    assert "expert train" in meta["command"]
    assert meta["measured"]["heldout"]["episodes"] >= 1000
    assert set(meta["normalizers"]) == {"obs", "goal"}


def test_pick_and_place_expert_records_its_widened_input_clip():
    _, meta = read_checkpoint(builtin_policy("expert-pick-and-place"))
    assert meta["norm_clip_changed"]["trained"] == {"obs": 5.0, "goal": 5.0}
    assert meta["normalizers"]["obs"]["clip"] == meta["normalizers"]["goal"]["clip"] == 10.0


@pytest.mark.parametrize("name, floor, bc_weight", [
    ("dgail-push", 0.90, 1000.0),  # 98.8 % on 1000 held-out (docs/RESULTS.md 2.1)
    ("dgail-pick-and-place", 0.90, 1000.0)])  # 98.9 % (docs/RESULTS.md 2.1)
def test_builtin_dgail_policies_load_and_do_the_task(cli, tmp_path, name, floor, bc_weight):
    out = tmp_path / "eval.json"
    result = cli("eval", "--policy", f"builtin:{name}", "--episodes", "20", "--json", out)
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    assert doc["success_rate"] >= floor
    outcomes = doc["outcomes"]  # how it fails, on the same 20 tasks
    assert outcomes["failures"] == round(20 * (1 - doc["success_rate"]))
    assert sum(b["episodes"] for b in outcomes["by_start_distance"]) == 20
    assert outcomes["final_distance_cm_median"] < 5.0  # most tasks end within the 5 cm threshold
    assert "failures:" in result.output
    _, meta = read_checkpoint(builtin_policy(name))
    assert meta["method"] == "dgail" and meta["task"] == name.removeprefix("dgail-")
    assert meta["measured"]["heldout"]["episodes"] == 1000
    assert meta["config"]["bc_weight"] == bc_weight and meta["config"]["im_rows"] == "demos"
    assert meta["config"]["pretrain_steps"] == 10000
