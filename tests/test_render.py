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


def untrained_policy(path):
    """A policy checkpoint of a freshly initialised actor (it does not push the block)."""
    from dgail.checkpoints import policy_meta, save_checkpoint
    from dgail.envs import task_spec
    from dgail.offpolicy import DDPG

    agent = DDPG(task_spec("push"), seed=3)
    return save_checkpoint(path, policy_meta(agent, {"kind": "policy"}), {"actor": agent.actor})


def outcomes(policy, n, seed=0):
    """Per held-out task of `seed`: (task seed, 1-based first step whose is_success is 1, or
    None), from a fresh rollout of `policy`, and its actions: what each video must show."""
    from dgail.checkpoints import PolicyCheckpoint, resolve_policy_path
    from dgail.envs import rollout_tasks

    loaded = PolicyCheckpoint(resolve_policy_path(policy), "push")
    seeds = task_seeds("heldout", seed, n)
    with VecEnv("push", n, workers=0) as venv:
        ep = rollout_tasks(venv, loaded, seeds, keys=("observation", "action", "is_success"))
    firsts = [int(np.argmax(s > 0.5)) + 1 if (s > 0.5).any() else None for s in ep["is_success"]]
    return list(zip(seeds.tolist(), firsts)), ep


def mean_abs(a, b):
    return float(np.abs(a.astype(np.float64) - b.astype(np.float64)).mean())


def test_eval_video_writes_one_mp4_per_episode_named_by_task_and_outcome(tmp_path, cli):
    # the trained policy completes its first tasks, an untrained one does not: the names must
    # follow what each episode did, so both kinds are filmed
    untrained = untrained_policy(tmp_path / "untrained.safetensors")
    seen = set()
    for name, policy in (("trained", "builtin:dgail-push"), ("untrained", untrained)):
        out = tmp_path / name
        result = cli("eval", "--policy", policy, "--episodes", "2", "--workers", "0",
                     "--video", out, "--video-episodes", "2", "--size", "64")
        assert result.exit_code == 0, result.output
        assert "success rate" in result.output  # the evaluation still runs beside the videos
        assert (out / "push-preview.gif").is_file()
        expected = []
        for i, (task_seed, first) in enumerate(outcomes(policy, 2)[0]):
            outcome = f"success-step{first}" if first else "fail"
            expected.append(f"push-{i:03d}-task{task_seed}-{outcome}.mp4")
            seen.add(outcome.split("-")[0])
        assert sorted(v.name for v in out.glob("*.mp4")) == expected
    assert seen == {"success", "fail"}, "the check needs a filmed success and a filmed failure"


def test_an_eval_video_shows_the_episode_frame_by_frame(tmp_path, cli):
    out = tmp_path / "videos"
    result = cli("eval", "--policy", "builtin:dgail-push", "--episodes", "1", "--workers", "0",
                 "--video", out, "--video-episodes", "1", "--size", "64")
    assert result.exit_code == 0, result.output
    (video,) = out.glob("*.mp4")
    frames = read_video(video)
    assert frames.shape == (51, 64, 64, 3)  # the reset state and one frame after every step
    assert frames.std() > 5  # a scene, not a blank image
    # the arm moves: the last frame is not the first, and the frames change along the way
    assert mean_abs(frames[0], frames[-1]) > 1.5
    assert len({f.tobytes() for f in frames}) > 25
    steps = [mean_abs(a, b) for a, b in zip(frames[:-1], frames[1:])]
    assert sum(d > 0.3 for d in steps) >= 8, steps
    # and the motion is this episode's: the change since the first frame, at a few steps,
    # matches the rendered episode's (the difference cancels the codec's colour shift)
    _, ep = outcomes("builtin:dgail-push", 1)
    rendered = render_episodes("push", task_seeds("heldout", 0, 1), ep["action"],
                               ep["observation"], size=(64, 64))["default"][0].astype(np.float64)
    video = frames.astype(np.float64)
    for t in (5, 10, 50):
        moved, expected = (video[t] - video[0]).ravel(), (rendered[t] - rendered[0]).ravel()
        assert moved.std() > 0 and np.corrcoef(moved, expected)[0, 1] > 0.8, t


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


def direct_frames(seed, actions, camera, size, at):
    """Frames of the env's own model and data drawn by mujoco.Renderer (not dgail's renderer
    nor gymnasium's), after reset with `seed` and the first t of `actions`, for t in `at`."""
    from dgail.envs import import_mujoco, make_env

    mujoco = import_mujoco()
    env = make_env("push")
    try:
        env.reset(seed=int(seed))
        model, data = env.unwrapped.model, env.unwrapped.data
        out = {}
        with mujoco.Renderer(model, *size) as renderer:
            for t in range(max(at) + 1):
                if t in at:
                    renderer.update_scene(data, camera=camera)
                    out[t] = renderer.render().copy()
                if t < len(actions):
                    env.step(np.asarray(actions[t], np.float32))
        return out
    finally:
        env.close()


def test_camera_frames_match_mujocos_own_renderer(expert_episodes):
    """A named camera's frames t = 0 and T against the scene drawn straight by MuJoCo: the
    right camera, the right step (the goal marker, drawn only by the env, may differ)."""
    ep = expert_episodes
    size, camera, last = (32, 48), "external_camera_0", ep["action"].shape[1]
    ours = render_episodes("push", ep["seed"][:1], ep["action"][:1], ep["observation"][:1],
                           cameras=["default", camera], size=size)
    direct = direct_frames(ep["seed"][0], ep["action"][0], camera, size, at=(0, last))
    frames = ours[camera][0]
    for t in (0, last):
        assert mean_abs(frames[t], direct[t]) < 2.0, t
    # the comparison tells cameras and steps apart
    assert mean_abs(frames[last], direct[0]) > 5 and mean_abs(frames[0], direct[last]) > 5
    assert mean_abs(ours["default"][0][0], direct[0]) > 5


def test_without_an_opengl_backend_the_error_names_what_to_install(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "not-a-backend"}
    code = ("import sys; from dgail.__main__ import main; sys.argv = ['dgail', 'eval', '--policy', "
            f"'builtin:dgail-push', '--episodes', '1', '--workers', '0', '--video', "
            f"'{tmp_path / 'v'}', '--video-episodes', '1', '--size', '16']; main()")
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                            text=True, timeout=600)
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
