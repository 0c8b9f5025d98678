"""The Fetch tasks: names, seeding, the flattened input s|g, and batched rollouts.

Every episode starts from an explicit reset seed, so a task (object and goal position) can be
replayed exactly later. Seeds come from disjoint ranges per purpose, so "evaluated on seeds never
used in training" is a property of the code, not a hope.

`VecEnv` runs N environments in W worker processes (each worker steps its share of the envs in a
loop), and the caller makes one batched policy call per step for all N.
"""

from __future__ import annotations

import contextlib
import io
import multiprocessing as mp
import os
import sys
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

from dgail.errors import DgailError

TASKS: dict[str, str] = {
    "push": "FetchPush-v4",
    "pick-and-place": "FetchPickAndPlace-v4",
    "reach": "FetchReach-v4",
    "slide": "FetchSlide-v4",
}
EPISODE_STEPS = 50

# Disjoint reset-seed ranges, one per purpose (all < 2**32, as gymnasium requires).
SEED_RANGES: dict[str, tuple[int, int]] = {
    "train": (0, 1_000_000_000),  # exploration rollouts while learning
    "monitor": (1_000_000_000, 1_500_000_000),  # per-epoch test episodes during training
    "heldout": (1_500_000_000, 2_000_000_000),  # `eval` commands: never seen while learning
    "record": (2_000_000_000, 2_500_000_000),  # demonstration recording
}


def task_seeds(purpose: str, seed: int, n: int, start: int = 0) -> np.ndarray:
    """n reset seeds for `purpose`, a deterministic function of (seed, start..start+n).

    Seeds are consecutive inside the purpose's range from an offset given by `seed`, so
    `task_seeds(p, s, 10)` is a prefix of `task_seeds(p, s, 20)`.
    """
    lo, hi = SEED_RANGES[purpose]
    span = hi - lo
    offset = (seed * 1_000_003) % span
    return (lo + (offset + start + np.arange(n, dtype=np.int64)) % span).astype(np.int64)


def env_id(task: str) -> str:
    """The gymnasium id for a task name, or a DgailError listing the valid names."""
    if task not in TASKS:
        raise DgailError(f"unknown task {task!r}; valid tasks: {', '.join(TASKS)}")
    return TASKS[task]


GL_HELP = ("offscreen rendering needs an OpenGL backend for MuJoCo: on a headless Linux machine "
           "set MUJOCO_GL=egl (Debian: apt install libegl1 libgl1-mesa-dri) or MUJOCO_GL=osmesa "
           "(apt install libosmesa6)")


def import_mujoco():
    """The mujoco module, imported the one way dgail does. MuJoCo binds its OpenGL backend when
    first imported, to glfw unless MUJOCO_GL says otherwise, and glfw needs a display: on a
    headless Linux machine with EGL, offscreen rendering (dgail.render) works only with
    MUJOCO_GL=egl, so that becomes the default there (an explicit MUJOCO_GL is kept). A backend
    that cannot load is a DgailError naming what to install."""
    if "mujoco" not in sys.modules and "MUJOCO_GL" not in os.environ \
            and sys.platform.startswith("linux") and not os.environ.get("DISPLAY") \
            and not os.environ.get("WAYLAND_DISPLAY"):
        import ctypes.util

        if ctypes.util.find_library("EGL"):
            os.environ["MUJOCO_GL"] = "egl"
    try:
        import mujoco
    except (ImportError, RuntimeError, OSError) as exc:
        raise DgailError(f"MuJoCo cannot load with MUJOCO_GL="
                         f"{os.environ.get('MUJOCO_GL', 'unset')} ({exc}); {GL_HELP}") from None
    return mujoco


def make_env(task: str, **kwargs):
    """A single gymnasium-robotics Fetch env for `task` (kwargs go to gymnasium.make)."""
    import gymnasium as gym

    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()), \
            contextlib.redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        import_mujoco()
        import gymnasium_robotics  # prints a note about Adroit envs on import

        gym.register_envs(gymnasium_robotics)
        return gym.make(env_id(task), disable_env_checker=True, **kwargs)


@dataclass(frozen=True)
class TaskSpec:
    """Shapes of a task, read from a real env."""

    task: str
    env_id: str
    obs_dim: int
    goal_dim: int
    action_dim: int
    max_action: float = 1.0

    @property
    def input_dim(self) -> int:
        """Size of s|g, the actor's input (28 for push)."""
        return self.obs_dim + self.goal_dim


_SPEC_CACHE: dict[str, TaskSpec] = {}


def task_spec(task: str) -> TaskSpec:
    if task not in _SPEC_CACHE:
        env = make_env(task)
        space = env.observation_space
        _SPEC_CACHE[task] = TaskSpec(
            task=task,
            env_id=env_id(task),
            obs_dim=space["observation"].shape[0],
            goal_dim=space["desired_goal"].shape[0],
            action_dim=env.action_space.shape[0],
            max_action=float(env.action_space.high[0]),
        )
        env.close()
    return _SPEC_CACHE[task]


_THRESHOLD_CACHE: dict[str, float] = {}


def success_threshold(task: str) -> float:
    """The task's success test: the achieved goal within this many metres of the goal (Fetch's
    `distance_threshold`, read from a real env)."""
    if task not in _THRESHOLD_CACHE:
        env = make_env(task)
        _THRESHOLD_CACHE[task] = float(env.unwrapped.distance_threshold)
        env.close()
    return _THRESHOLD_CACHE[task]


def flatten_input(obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """s|g: observation and desired goal concatenated on the last axis."""
    return np.concatenate([obs, goal], axis=-1)


def eef_position(obs: np.ndarray) -> np.ndarray:
    """End-effector (gripper) position: the first three entries of a Fetch observation."""
    return obs[..., :3]


class RewardFn:
    """The task's own `compute_reward`, batched (Fetch's is vectorised over leading axes)."""

    def __init__(self, task: str):
        self.task = task
        self._env = make_env(task)
        self._compute = self._env.unwrapped.compute_reward

    def __call__(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        return np.asarray(self._compute(achieved_goal, desired_goal, None), dtype=np.float32)


# --------------------------------------------------------------------------- vectorised envs


def _step_all(envs, actions):
    obs, rew, succ = [], [], []
    for env, a in zip(envs, actions):
        o, r, _, _, info = env.step(a)
        obs.append(o)
        rew.append(r)
        succ.append(info["is_success"])
    return _stack(obs), np.asarray(rew, np.float32), np.asarray(succ, np.float32)


def _reset_all(envs, seeds):
    return _stack([env.reset(seed=int(s))[0] for env, s in zip(envs, seeds)])


def _stack(obs_list):
    return {k: np.stack([o[k] for o in obs_list]).astype(np.float32) for k in obs_list[0]}


def _worker(conn, task: str, n: int, env_kwargs: dict, parent_pid: int):
    from threadpoolctl import threadpool_limits

    # one BLAS thread per worker: the policy's small matmuls gain nothing from more, and idle
    # OpenBLAS threads spin on the cores the other worker's MuJoCo needs (measured: 2x slower)
    threadpool_limits(1)
    envs = [make_env(task, **env_kwargs) for _ in range(n)]
    try:
        while True:
            # forked siblings hold copies of the pipe, so a killed parent gives no EOF here:
            # check that it is still alive while idle
            if not conn.poll(1.0):
                if os.getppid() != parent_pid:
                    break
                continue
            cmd, data = conn.recv()
            if cmd == "reset":
                conn.send(_reset_all(envs, data))
            elif cmd == "step":
                conn.send(_step_all(envs, data))
            elif cmd == "episodes":  # a whole rollout here, with a picklable numpy policy
                policy, seeds, steps = data
                conn.send(_rollout(_EnvList(envs), policy, seeds, steps))
            elif cmd == "close":
                break
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        for env in envs:
            env.close()
        conn.close()


class _EnvList:
    """A worker's envs behind the reset/step interface `_rollout` uses."""

    def __init__(self, envs):
        self.envs, self.n_envs = envs, len(envs)

    def reset(self, seeds):
        return _reset_all(self.envs, seeds)

    def step(self, actions):
        return _step_all(self.envs, actions)


def default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


class VecEnv:
    """N Fetch envs for one task, stepped in `workers` processes (0: all in this process)."""

    def __init__(self, task: str, n_envs: int, workers: int | None = None, **env_kwargs):
        env_id(task)  # validate the name before starting processes
        self.task = task
        self.n_envs = n_envs
        workers = default_workers() if workers is None else workers
        self.workers = min(workers, n_envs)
        self._local = []
        self._conns = []
        self._procs = []
        if self.workers == 0:
            self._local = [make_env(task, **env_kwargs) for _ in range(n_envs)]
            self._splits = [n_envs]
        else:
            self._splits = [len(c) for c in np.array_split(np.arange(n_envs), self.workers)]
            # fork: workers only run MuJoCo/numpy, and 'spawn' would re-run a user's script.
            ctx = mp.get_context("fork")
            for n in self._splits:
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_worker, daemon=True,
                                   args=(child, task, n, env_kwargs, os.getpid()))
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)
        self._bounds = np.cumsum([0] + self._splits)

    def _scatter(self, cmd: str, data: np.ndarray):
        parts = [data[a:b] for a, b in zip(self._bounds[:-1], self._bounds[1:])]
        for conn, part in zip(self._conns, parts):
            conn.send((cmd, part))
        return [conn.recv() for conn in self._conns]

    def reset(self, seeds: np.ndarray) -> dict[str, np.ndarray]:
        seeds = np.asarray(seeds)
        if len(seeds) != self.n_envs:
            raise ValueError(f"need {self.n_envs} seeds, got {len(seeds)}")
        if self._local:
            return _reset_all(self._local, seeds)
        parts = self._scatter("reset", seeds)
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def step(self, actions: np.ndarray):
        """Step every env; returns (obs dict, env reward (N,), is_success (N,))."""
        if self._local:
            return _step_all(self._local, actions)
        parts = self._scatter("step", np.asarray(actions, np.float32))
        obs = {k: np.concatenate([p[0][k] for p in parts]) for k in parts[0][0]}
        return obs, np.concatenate([p[1] for p in parts]), np.concatenate([p[2] for p in parts])

    def run_episodes(self, policy, seeds: np.ndarray, steps: int) -> dict[str, np.ndarray]:
        """One episode per env, each worker running its share with `policy` (picklable)."""
        seeds = np.asarray(seeds)
        for conn, a, b in zip(self._conns, self._bounds[:-1], self._bounds[1:]):
            part = policy.slice(a, b) if hasattr(policy, "slice") else policy
            conn.send(("episodes", (part, seeds[a:b], steps)))
        parts = [conn.recv() for conn in self._conns]
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def close(self):
        for conn in self._conns:
            try:
                conn.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for proc in self._procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
        for env in self._local:
            env.close()
        self._conns, self._procs, self._local = [], [], []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


Policy = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""A batched policy: (observation (N, obs_dim), desired goal (N, goal_dim)) -> actions (N, act)."""


def rollout(vec_env: VecEnv, policy: Policy, seeds: np.ndarray, steps: int = EPISODE_STEPS):
    """Run one episode in every env of `vec_env`, from the given reset seeds.

    Returns episode-major arrays: observation/achieved_goal/desired_goal (N, T+1, dim),
    action (N, T, act), env_reward (N, T), is_success (N, T) (after each step), seed (N,).
    The env reward is returned for reporting only; learners decide whether to use it.
    A policy with a `numpy_policy(n, steps)` method (DDPG and checkpoint actors, with their
    exploration noise drawn in advance) is run as that numpy policy,
    inside the worker processes, whole episodes at a time (the same arithmetic with or without
    workers); any other policy is called here once per step.
    """
    to_numpy = getattr(policy, "numpy_policy", None)
    if to_numpy is not None:
        if len(seeds) != vec_env.n_envs:
            raise ValueError(f"need {vec_env.n_envs} seeds, got {len(seeds)}")
        policy = to_numpy(vec_env.n_envs, steps)
        if vec_env.workers > 0:
            return vec_env.run_episodes(policy, seeds, steps)
    with single_torch_thread(vec_env.workers > 0):
        return _rollout(vec_env, policy, seeds, steps)


def rollout_tasks(vec_env: VecEnv, policy: Policy, seeds: np.ndarray,
                  keys: tuple[str, ...] = ("observation", "desired_goal", "is_success"),
                  steps: int = EPISODE_STEPS) -> dict[str, np.ndarray]:
    """One episode per seed in `seeds` (any number), n_envs at a time; the last chunk is padded
    with its own last seed and the padding dropped. Returns the `keys` arrays, seed order."""
    parts = []
    for i in range(0, len(seeds), vec_env.n_envs):
        chunk = seeds[i:i + vec_env.n_envs]
        padded = np.concatenate([chunk, np.full(vec_env.n_envs - len(chunk), chunk[-1])])
        out = rollout(vec_env, policy, padded, steps)
        parts.append({k: out[k][: len(chunk)] for k in keys})
    return {k: np.concatenate([p[k] for p in parts]) for k in keys}


@contextlib.contextmanager
def single_torch_thread(active: bool):
    """While worker processes step the envs, one torch thread for inference: idle intra-op
    threads spin and steal the cores the workers need (measured: ~1.5x fewer steps/s)."""
    import torch

    before = torch.get_num_threads()
    if active:
        torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _rollout(vec_env: VecEnv, policy: Policy, seeds: np.ndarray, steps: int):
    obs = vec_env.reset(seeds)
    n = vec_env.n_envs
    start = getattr(policy, "start_episodes", None)  # a stateful policy: new episodes begin
    if start is not None:
        start(n)
    out = {k: np.empty((n, steps + 1, v.shape[-1]), np.float32) for k, v in obs.items()}
    actions, rewards, success = None, np.empty((n, steps), np.float32), np.empty((n, steps), np.float32)
    for t in range(steps):
        for k, v in obs.items():
            out[k][:, t] = v
        act = np.asarray(policy(obs["observation"], obs["desired_goal"]), np.float32)
        if actions is None:
            actions = np.empty((n, steps, act.shape[-1]), np.float32)
        actions[:, t] = act
        obs, rewards[:, t], success[:, t] = vec_env.step(act)
    for k, v in obs.items():
        out[k][:, steps] = v
    out["action"] = actions
    out["env_reward"] = rewards
    out["is_success"] = success
    out["seed"] = np.asarray(seeds, np.int64)
    return out
