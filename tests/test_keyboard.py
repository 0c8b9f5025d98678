"""The keyboard-style demonstrator: it acts only through the teleoperation controls, solves the
tasks as a patient person would (often, not always), and records like any expert."""

import h5py
import numpy as np
import pytest

from dgail.data import load_demos
from dgail.envs import VecEnv, rollout_tasks, task_seeds
from dgail.teleop.controls import STEP, control_action
from dgail.teleop.keyboard import KeyboardDemonstrator


def test_controls_move_one_axis_by_the_step_and_hold_the_gripper():
    np.testing.assert_array_equal(control_action("y-", 1.0), [0, -STEP, 0, 1.0])
    np.testing.assert_array_equal(control_action("wait", -1.0), [0, 0, 0, -1.0])
    with pytest.raises(ValueError, match="unknown control"):
        control_action("jump", 1.0)


@pytest.mark.parametrize("task,n,floor", [("push", 20, 0.4), ("pick-and-place", 10, 0.4)])
def test_the_demonstrator_acts_only_as_the_controls_allow_and_often_succeeds(task, n, floor):
    with VecEnv(task, 10, workers=0) as venv:
        out = rollout_tasks(venv, KeyboardDemonstrator(task), task_seeds("record", 3, n),
                            keys=("action", "is_success"))
    moves = out["action"][..., :3]
    moving = np.abs(moves) > 0
    assert moving.sum(-1).max() == 1  # one axis at a time
    assert set(np.unique(np.abs(moves[moving]))) == {np.float32(STEP)}
    gripper = out["action"][..., 3]
    assert set(np.unique(gripper)) <= {-1.0, 1.0}
    toggles = np.diff(gripper, axis=1) != 0  # a toggle is a control of its own: no motion then
    assert not (toggles & moving[:, 1:].any(-1)).any()
    if task == "pick-and-place":
        assert toggles.any()  # it opens and closes the gripper
    success = (out["is_success"][:, -1] > 0.5).mean()
    assert success >= floor


def test_record_with_the_keyboard_expert_keeps_its_rate_and_steps(tmp_path, cli):
    paths = []
    for name in ("a", "b"):
        out = tmp_path / f"{name}.h5"
        result = cli("demos", "record", "--env", "push", "--n", "10", "--expert", "keyboard",
                     "--workers", "0", "--n-envs", "5", "--out", out)
        assert result.exit_code == 0, result.output
        paths.append(out)
    a, b = load_demos(paths[0]), load_demos(paths[1])
    np.testing.assert_array_equal(a.actions, b.actions)  # the same seed, the same recording
    with h5py.File(paths[0], "r") as f:
        assert '"name": "keyboard"' in f.attrs["expert"]
        rate, steps = float(f.attrs["expert_success_rate"]), float(f.attrs["mean_steps_to_success"])
    final = a.is_success[:, -1] > 0.5
    assert rate == pytest.approx(final.mean()) and a.success_rate == pytest.approx(final.mean())
    hits = a.is_success > 0.5
    assert steps == pytest.approx((np.argmax(hits, 1) + 1)[hits.any(1)].mean())
