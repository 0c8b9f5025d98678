"""Rendered rollouts: MP4s from `dgail eval --video`, frames that are the recorded states, and a
clear error where MuJoCo has no OpenGL backend. Rendering here uses EGL (README)."""

import os
import subprocess
import sys

import numpy as np
import pytest

from dgail.checkpoints import load_expert
from dgail.envs import VecEnv, rollout, task_seeds
from dgail.errors import DgailError
from dgail.render import read_video, render_episodes


@pytest.fixture(scope="module")
def expert_episodes():
    with VecEnv("push", 2, workers=0) as venv:
        return rollout(venv, load_expert("push"), task_seeds("heldout", 0, 2))


def test_eval_video_writes_one_mp4_per_episode_named_by_task_and_outcome(tmp_path, cli):
    out = tmp_path / "videos"
    result = cli("eval", "--policy", "builtin:dgail-push", "--episodes", "2", "--workers", "0",
                 "--video", out, "--video-episodes", "2", "--size", "64")
    assert result.exit_code == 0, result.output
    videos = sorted(out.glob("*.mp4"))
    assert len(videos) == 2 and (out / "push-preview.gif").is_file()
    first_seed = int(task_seeds("heldout", 0, 1)[0])
    assert videos[0].name.startswith(f"push-000-task{first_seed}-")
    assert all(("-success-step" in v.name) or v.name.endswith("-fail.mp4") for v in videos)
    frames = read_video(videos[0])
    assert frames.shape == (51, 64, 64, 3)  # the reset state and one frame after every step
    assert frames.std() > 5  # a scene, not a blank image
    assert "success rate" in result.output  # the evaluation still runs beside the videos


def test_replayed_frames_are_the_recorded_states_and_a_mismatch_is_refused(expert_episodes):
    ep = expert_episodes
    frames = render_episodes("push", ep["seed"], ep["action"], ep["observation"],
                             cameras=["default", "external_camera_0"], size=(32, 48))
    assert frames["default"].shape == (2, 51, 32, 48, 3)
    assert frames["external_camera_0"].dtype == np.uint8
    assert not np.array_equal(frames["default"][0, 0], frames["default"][0, -1])  # it moved
    again = render_episodes("push", ep["seed"][:1], ep["action"][:1], size=(32, 48))
    np.testing.assert_array_equal(again["default"][0], frames["default"][0])  # deterministic
    wrong = ep["observation"].copy()
    wrong[0, 10, 3] += 0.05  # the block 5 cm off where the replay puts it
    with pytest.raises(DgailError, match="does not reproduce its recorded observation at step 10"):
        render_episodes("push", ep["seed"][:1], ep["action"][:1], wrong[:1], size=(16, 16))
    with pytest.raises(DgailError, match="no camera 'nope'.*external_camera_0"):
        render_episodes("push", ep["seed"][:1], ep["action"][:1], cameras=["nope"])


def test_without_an_opengl_backend_the_error_names_what_to_install(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "not-a-backend"}
    code = ("import sys; from cli.main import main; sys.argv = ['dgail', 'eval', '--policy', "
            f"'builtin:dgail-push', '--episodes', '1', '--workers', '0', '--video', "
            f"'{tmp_path / 'v'}', '--video-episodes', '1', '--size', '16']; main()")
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 2, result.stderr
    assert "MUJOCO_GL=not-a-backend" in result.stderr and "MUJOCO_GL=egl" in result.stderr
    assert "libegl1" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "v").exists()


def test_rendering_does_not_change_the_replayed_dynamics_on_pick_and_place():
    # Fetch's mocap control reads body positions that env.render()'s mj_forward refreshes; a
    # renderer that left them refreshed would replay a different pick-and-place episode
    with VecEnv("pick-and-place", 2, workers=0) as venv:
        ep = rollout(venv, load_expert("pick-and-place"), task_seeds("heldout", 0, 2))
    frames = render_episodes("pick-and-place", ep["seed"], ep["action"], ep["observation"],
                             size=(16, 16))  # raises if a replayed observation differs
    assert frames["default"].shape == (2, 51, 16, 16, 3)


def test_report_embeds_the_previews_of_filmed_runs(tmp_path, demo_file, cli):
    run = tmp_path / "bc-run"
    result = cli("train", "--method", "bc", "--demos", demo_file, "--epochs", "1", "--cycles",
                 "1", "--updates", "5", "--n-envs", "2", "--test-episodes", "2", "--workers",
                 "0", "--run-dir", run)
    assert result.exit_code == 0, result.output
    result = cli("eval", run, "--episodes", "2", "--workers", "0", "--video", run / "videos",
                 "--video-episodes", "1", "--size", "32")
    assert result.exit_code == 0, result.output
    out = tmp_path / "report"
    assert cli("report", run, "--out", out).exit_code == 0
    page = (out / "videos.md").read_text()
    gifs = list((out / "videos").glob("*.gif"))
    assert len(gifs) == 1 and f"videos/{gifs[0].name}" in page and ".mp4" in page
