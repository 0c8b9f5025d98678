import numpy as np
import pytest

from dgail.envs import (SEED_RANGES, VecEnv, eef_position, flatten_input, rollout, task_seeds,
                        task_spec)


def test_push_shapes():
    spec = task_spec("push")
    assert (spec.obs_dim, spec.goal_dim, spec.action_dim, spec.input_dim) == (25, 3, 4, 28)
    assert spec.env_id == "FetchPush-v4"
    assert task_spec("pick-and-place").env_id == "FetchPickAndPlace-v4"


def test_unknown_task_lists_valid_ones(cli):
    result = cli("expert", "train", "--env", "pushh")
    assert result.exit_code == 2
    for name in ("push", "pick-and-place", "reach", "slide"):
        assert name in result.output


def test_seed_ranges_are_disjoint():
    ranges = sorted(SEED_RANGES.values())
    assert all(a[1] <= b[0] for a, b in zip(ranges, ranges[1:]))
    seeds = task_seeds("heldout", 3, 1000)
    lo, hi = SEED_RANGES["heldout"]
    assert len(set(seeds)) == 1000 and seeds.min() >= lo and seeds.max() < hi
    np.testing.assert_array_equal(task_seeds("heldout", 3, 10), seeds[:10])


def test_same_seed_same_task_and_workers_match_in_process():
    seeds = np.array([11, 12, 11, 13])
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(50, 4, 4)).astype(np.float32)
    results = []
    for workers in (0, 2):
        steps = iter(actions)
        with VecEnv("push", 4, workers=workers) as venv:
            results.append(rollout(venv, lambda o, g, steps=steps: next(steps), seeds))
    a, b = results
    # same reset seed -> same object and goal
    np.testing.assert_array_equal(a["desired_goal"][0, 0], a["desired_goal"][2, 0])
    np.testing.assert_array_equal(a["achieved_goal"][0, 0], a["achieved_goal"][2, 0])
    assert not np.allclose(a["desired_goal"][0, 0], a["desired_goal"][1, 0])
    for key in ("observation", "achieved_goal", "desired_goal", "is_success", "env_reward"):
        np.testing.assert_array_equal(a[key], b[key])
    assert a["observation"].shape == (4, 51, 25) and a["action"].shape == (4, 50, 4)
    x = flatten_input(a["observation"][:, 0], a["desired_goal"][:, 0])
    assert x.shape == (4, 28)
    np.testing.assert_array_equal(eef_position(a["observation"])[..., 0, :],
                                  a["observation"][:, 0, :3])
    # the gripper moved under random actions, so observation[:3] really is a position
    assert np.linalg.norm(a["observation"][0, -1, :3] - a["observation"][0, 0, :3]) > 0.01


def test_vecenv_rejects_wrong_number_of_seeds():
    with VecEnv("push", 2, workers=0) as venv, pytest.raises(ValueError):
        venv.reset(np.array([1, 2, 3]))


def test_workers_exit_when_their_parent_is_killed(tmp_path):
    import os
    import select
    import signal
    import subprocess
    import sys
    import time

    script = ("import sys, time\n"
              "from dgail.envs import VecEnv\n"
              "venv = VecEnv('push', 2, workers=2)\n"
              "print(' '.join(str(p.pid) for p in venv._procs), flush=True)\n"
              "time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:  # the worker pids, or a failure within 600 s (a loaded machine starts slowly)
        ready, _, _ = select.select([proc.stdout], [], [], 600)
        line = proc.stdout.readline() if ready else ""
    except BaseException:
        proc.kill()
        raise
    if not ready or not line:
        proc.kill()
        proc.wait(timeout=60)
        pytest.fail(f"the child printed no worker pids ({'timed out' if not ready else 'exited'}"
                    f" with code {proc.returncode})")
    pids = [int(p) for p in line.split()]
    assert len(pids) == 2
    os.kill(proc.pid, signal.SIGKILL)  # the parent only, not its process group
    proc.wait(timeout=60)
    deadline = time.time() + 60
    alive = pids
    while alive and time.time() < deadline:
        time.sleep(0.2)
        alive = [p for p in pids if _alive(p)]
    assert not alive, f"orphaned env workers {alive}"


def _alive(pid):
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is dead for our purposes
        return f.read().split()[2] != "Z"


def test_a_noisy_ddpg_rollout_is_the_same_in_workers_and_in_process():
    from dgail.offpolicy import DDPG

    agent = DDPG(task_spec("push"), seed=3)
    seeds = task_seeds("train", 0, 4)
    out = []
    for workers in (0, 2):
        rng = np.random.default_rng(7)
        with VecEnv("push", 4, workers=workers) as venv:
            out.append(rollout(venv, agent.policy(noise_eps=0.2, random_eps=0.3, rng=rng), seeds))
    for key in ("observation", "action", "is_success"):
        np.testing.assert_array_equal(out[0][key], out[1][key])
    assert np.abs(out[0]["action"]).max() <= 1.0


def test_rollout_tasks_runs_any_number_of_seeds_in_order():
    """7 tasks on 3 envs: chunks of 3, 3 and a padded 1, the padding dropped; each task's episode
    is the one a full batch gives it."""
    from dgail.envs import rollout_tasks

    def reach(obs, goal):
        return np.clip(np.concatenate([10 * (obs[:, 3:6] - obs[:, :3]),
                                       np.zeros((len(obs), 1))], axis=1), -1, 1).astype(np.float32)

    seeds = task_seeds("heldout", 0, 7)
    with VecEnv("push", 3, workers=0) as venv:
        out = rollout_tasks(venv, reach, seeds, keys=("desired_goal", "is_success"))
        assert out["desired_goal"].shape == (7, 51, 3) and out["is_success"].shape == (7, 50)
        alone = rollout(venv, reach, np.array([seeds[6]] * 3))
    np.testing.assert_array_equal(out["desired_goal"][6], alone["desired_goal"][0])
