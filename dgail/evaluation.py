"""Success rate, steps to first success, completion time and EWMA smoothing (paper eq. 17); a
policy's imitation of demonstrations (trajectory MSE), and the validation of a training run on
held-out demonstrations (`DemoValidation`: val/* in metrics.csv)."""

from __future__ import annotations

import numpy as np


def ewma(previous: float, value: float, beta: float = 0.9) -> float:
    """S~ <- beta * S~ + (1 - beta) * S."""
    return beta * previous + (1.0 - beta) * value


def ewma_series(values, beta: float = 0.9) -> np.ndarray:
    """EWMA of a curve, started at its first value (no bias towards 0)."""
    out = np.empty(len(values), np.float64)
    for i, v in enumerate(values):
        out[i] = v if i == 0 else ewma(out[i - 1], v, beta)
    return out


def first_success_step(is_success: np.ndarray) -> np.ndarray:
    """1-based step of the first success per episode (is_success (N, T)); T+1 where never."""
    is_success = np.asarray(is_success) > 0.5
    horizon = is_success.shape[1]
    first = np.argmax(is_success, axis=1) + 1
    return np.where(is_success.any(axis=1), first, horizon + 1)


def success_stats(is_success: np.ndarray) -> dict[str, float]:
    """success_rate: fraction successful at the last step (the Fetch convention);
    mean_steps_to_success: mean first-success step over episodes that ever succeed;
    completion_time: mean first-success step with never-completed episodes counted as T."""
    is_success = np.asarray(is_success)
    horizon = is_success.shape[1]
    first = first_success_step(is_success)
    ever = first <= horizon
    return {
        "episodes": int(len(is_success)),
        "success_rate": float(np.mean(is_success[:, -1] > 0.5)),
        "ever_success_rate": float(np.mean(ever)),
        "mean_steps_to_success": float(first[ever].mean()) if ever.any() else float("nan"),
        "completion_time": float(np.minimum(first, horizon).mean()),
    }


START_DISTANCE_BINS_CM = (0.0, 10.0, 20.0, 30.0, float("inf"))


def outcome_breakdown(achieved_goal: np.ndarray, desired_goal: np.ndarray,
                      is_success: np.ndarray) -> dict:
    """How a policy fails: achieved/desired goal (N, T+1, 3) and is_success (N, T) of N episodes.

    failures: episodes not successful at the last step; lost_after_success: of those, the ones
    that met the goal at some step and then left it; final_distance_cm_*: the object's final
    distance to the goal (median over all episodes, and over the failures); by_start_distance:
    episodes and success rate by the object's initial distance to the goal, in 10 cm bins."""
    met = np.asarray(is_success) > 0.5
    final, ever = met[:, -1], met.any(axis=1)
    start = 100 * np.linalg.norm(achieved_goal[:, 0] - desired_goal[:, 0], axis=-1)
    end = 100 * np.linalg.norm(achieved_goal[:, -1] - desired_goal[:, -1], axis=-1)
    bins = []
    for lo, hi in zip(START_DISTANCE_BINS_CM[:-1], START_DISTANCE_BINS_CM[1:]):
        inside = (start >= lo) & (start < hi)
        bins.append({"from_cm": lo, "to_cm": hi if np.isfinite(hi) else None,
                     "episodes": int(inside.sum()),
                     "success_rate": float(final[inside].mean()) if inside.any() else None})
    return {
        "failures": int((~final).sum()),
        "lost_after_success": int((~final & ever).sum()),
        "final_distance_cm_median": float(np.median(end)),
        "final_distance_cm_median_of_failures": float(np.median(end[~final])) if (~final).any()
        else None,
        "by_start_distance": bins,
    }


def evaluate_policy(venv, policy, seeds: np.ndarray, breakdown: bool = False) -> dict:
    """Success statistics of `policy` on the tasks of `seeds`, batched over the envs of venv;
    with `breakdown`, also how it fails (`outcomes`: outcome_breakdown)."""
    from dgail.envs import rollout_tasks

    keys = ("is_success", "achieved_goal", "desired_goal") if breakdown else ("is_success",)
    out = rollout_tasks(venv, policy, seeds, keys=keys)
    stats = success_stats(out["is_success"])
    if breakdown:
        stats["outcomes"] = outcome_breakdown(out["achieved_goal"], out["desired_goal"],
                                              out["is_success"])
    return stats


VAL_ROWS = 10_000
"""At most this many held-out (and as many training) demonstration steps per check."""


def demo_steps(obs: np.ndarray, goal: np.ndarray, action: np.ndarray, limit: int):
    """The first `limit` (observation, goal, action) steps of episode-major arrays."""
    n, horizon = action.shape[:2]
    flat = (obs[:, :horizon].reshape(n * horizon, -1), goal[:, :horizon].reshape(n * horizon, -1),
            action.reshape(n * horizon, -1))
    return tuple(np.ascontiguousarray(a[:limit], dtype=np.float32) for a in flat)


class DemoValidation:
    """A run's check on held-out demonstrations (LoopConfig.val_demos), each epoch: `val/bc_mse`,
    the mean ||mu(s) - a||^2 of the deterministic policy on the held-out demonstrations' steps,
    `val/bc_mse_train` on as many steps of the training demonstrations; `val/d_demo(_train)`:
    D's mean output on those expert pairs (methods with a discriminator). The held-out file is
    read and checked against `task` here, before anything is trained."""

    def __init__(self, path, task: str, rows: int = VAL_ROWS):
        from dgail.data import load_demos

        held = load_demos(path, task)
        self.held = demo_steps(held.observations, held.desired_goals, held.actions, rows)
        self.train = None

    def metrics(self, agent, demo_buffer=None, disc=None) -> dict[str, float]:
        """The val/* metrics of `agent` (its deterministic policy; with `disc`, D's output on
        the agent's preprocessed inputs); the training rows are taken from `demo_buffer` (the
        method's demonstrations, if it has any) on the first call."""
        import torch

        if self.train is None and demo_buffer is not None:
            data = demo_buffer.data
            self.train = demo_steps(data["observation"], data["desired_goal"], data["action"],
                                    len(self.held[0]))
        out = {}
        policy = agent.policy()
        for suffix, rows in (("", self.held), ("_train", self.train)):
            if rows is None:
                continue
            obs, goal, action = rows
            error = np.square(np.asarray(policy(obs, goal)) - action).sum(-1)
            out[f"val/bc_mse{suffix}"] = float(error.mean())
            if disc is not None:
                with torch.no_grad():
                    x = agent.preprocess(obs, goal)
                    a = torch.as_tensor(action, device=x.device)
                    out[f"val/d_demo{suffix}"] = float(torch.sigmoid(disc.logits(x, a)).mean())
        return out


def evaluate_checkpoint(policy: str, episodes: int = 100, seed: int = 0, task: str | None = None,
                        n_envs: int = 20, workers: int | None = None,
                        device: str = "cpu") -> dict:
    """Success statistics of a saved policy ('builtin:NAME', a checkpoint or a run directory)
    on `episodes` held-out tasks (seeds never used while learning), its actor computing on
    `device` (dgail.device.resolve_device); the result records the device and the versions."""
    from dgail.checkpoints import PolicyCheckpoint, resolve_policy_path
    from dgail.device import resolve_device
    from dgail.envs import VecEnv, task_seeds

    device = resolve_device(device)
    loaded = PolicyCheckpoint(resolve_policy_path(policy), task)
    seeds = task_seeds("heldout", seed, episodes)
    with VecEnv(loaded.spec.task, min(n_envs, episodes), workers=workers) as venv:
        stats = evaluate_policy(venv, loaded.on_device(device), seeds, breakdown=True)
    return {"task": loaded.spec.task, "policy": str(loaded.path),
            "checkpoint_epoch": loaded.epoch, "seed": seed,
            "seed_range": [int(seeds.min()), int(seeds.max())], **stats,
            **computed_with(device)}


def computed_with(device: str) -> dict:
    """Where and with what a result was computed: the torch device of the policy and the
    versions of dgail, torch, mujoco, gymnasium, gymnasium_robotics and numpy."""
    from dgail.versions import software_versions

    return {"device": device, "versions": software_versions()}


def heldout_json_path(run_dir, checkpoint: str | None, episodes: int, seed: int):
    """Where `dgail eval RUN` keeps a run's held-out success (read back by `dgail report`)."""
    from pathlib import Path

    return Path(run_dir) / "eval" / f"heldout-{checkpoint or 'best'}-n{episodes}-s{seed}.json"


def mse_json_path(run_dir, demos, episodes: int, checkpoint: str | None, policy):
    """Where `dgail eval RUN --mse` keeps a run's imitation result (read back by `dgail report`):
    RUN/eval/mse-<demos stem>-n<episodes>[-<checkpoint stem>].json, no suffix for the best."""
    from pathlib import Path

    suffix = "" if checkpoint in (None, "best") else "-" + Path(policy).stem
    return Path(run_dir) / "eval" / f"mse-{Path(demos).stem}-n{episodes}{suffix}.json"


M_TO_CM = 100.0


def trajectory_mse_cm2(policy_eef: np.ndarray, demo_eef: np.ndarray) -> np.ndarray:
    """Per-episode mean over steps of the squared Euclidean distance (cm^2) between two
    end-effector paths (N, T+1, 3) in metres. Steps 1..T are compared (step 0 is the reset,
    identical for the same seed); Fetch episodes never end early, so both paths have T steps."""
    if policy_eef.shape != demo_eef.shape:
        raise ValueError(f"trajectory shapes differ: {policy_eef.shape} vs {demo_eef.shape}")
    diff = (policy_eef[:, 1:] - demo_eef[:, 1:]) * M_TO_CM
    return (diff ** 2).sum(-1).mean(-1)


def mse_readings(mse: np.ndarray, success: np.ndarray,
                 reference_success: np.ndarray) -> dict[str, float]:
    """Per-task trajectory MSEs (`trajectory_mse_cm2`: cm^2 of the squared Euclidean distance
    per step) in the readings the paper's "MSE" may have (it states no convention): ours, the
    mean over tasks; the same per coordinate (/3); in m^2; over only the tasks both succeed at
    (final step); the median task; and the root of each task's MSE in cm, mean over tasks."""
    both = (np.asarray(success)[:, -1] > 0.5) & (np.asarray(reference_success)[:, -1] > 0.5)
    return {
        "mse_cm2": float(mse.mean()),
        "mse_cm2_per_coordinate": float(mse.mean() / 3.0),
        "mse_m2": float(mse.mean() / M_TO_CM ** 2),
        "mse_cm2_both_successful": float(mse[both].mean()) if both.any() else float("nan"),
        "both_successful_tasks": int(both.sum()),
        "mse_cm2_median": float(np.median(mse)),
        "rmse_cm": float(np.sqrt(mse).mean()),
    }


def compare_demos(demos, reference, episodes: int = 500) -> dict:
    """Two demonstration sets of the same task recorded on the same tasks (reset seeds), e.g. the
    expert against another, noisier run of itself: `mse_readings`, success and completion time
    of each, over the first `episodes` common episodes."""
    from dgail.errors import DgailError

    if demos.task != reference.task:
        raise DgailError(f"{demos.path} is {demos.task!r}, {reference.path} is "
                         f"{reference.task!r}: compare demonstrations of one task")
    n = min(episodes, demos.n_episodes, reference.n_episodes)
    if n < 1:
        raise DgailError(f"{demos.path}, {reference.path}: no episodes to compare")
    if not np.array_equal(demos.seeds[:n], reference.seeds[:n]):
        first = int(np.flatnonzero(demos.seeds[:n] != reference.seeds[:n])[0])
        raise DgailError(f"{demos.path} and {reference.path} were recorded on other tasks: "
                         f"episode {first} has seed {int(demos.seeds[first])} against "
                         f"{int(reference.seeds[first])} (record both with the same --seed)")
    stats, ref_stats = success_stats(demos.is_success[:n]), success_stats(reference.is_success[:n])
    return {
        "task": demos.task, "demos": str(demos.path), "reference": str(reference.path),
        "episodes": int(n),
        **mse_readings(trajectory_mse_cm2(demos.eef_pos[:n], reference.eef_pos[:n]),
                       demos.is_success[:n], reference.is_success[:n]),
        "success_rate": stats["success_rate"], "completion_time": stats["completion_time"],
        "reference_success_rate": ref_stats["success_rate"],
        "reference_completion_time": ref_stats["completion_time"],
    }


def imitation_metrics(policy: str, demos, episodes: int = 500, n_envs: int = 20,
                      workers: int | None = None, keep_trajectories: int = 3,
                      device: str = "cpu") -> dict:
    """Paper 4.3.2: run `policy` on the recorded tasks of the first `episodes` demonstrations
    (same reset seeds) and compare: trajectory MSE (cm^2), completion time (steps to first
    success, never-completed = T), success rate; the same numbers for the demonstrations.
    The actor computes on `device`; the result records it and the versions."""
    from dgail.checkpoints import PolicyCheckpoint, resolve_policy_path
    from dgail.device import resolve_device
    from dgail.envs import VecEnv, rollout_tasks
    from dgail.errors import DgailError

    device = resolve_device(device)
    loaded = PolicyCheckpoint(resolve_policy_path(policy), demos.task)
    n = min(episodes, demos.n_episodes)
    if n < 1:
        raise DgailError(f"{demos.path}: no episodes to compare against")
    seeds = demos.seeds[:n]
    with VecEnv(loaded.spec.task, min(n_envs, n), workers=workers) as venv:
        out = rollout_tasks(venv, loaded.on_device(device), seeds)
    eef = out["observation"][..., :3]
    goals = out["desired_goal"][:, 0]
    if not np.allclose(goals, demos.desired_goals[:n, 0], atol=1e-6):
        raise DgailError(f"{demos.path}: replaying the recorded seeds gives other goals; the "
                         f"dataset's seeds do not reproduce its tasks")
    mse = trajectory_mse_cm2(eef, demos.eef_pos[:n])
    readings = mse_readings(mse, out["is_success"], demos.is_success[:n])
    policy_stats = success_stats(out["is_success"])
    demo_stats = success_stats(demos.is_success[:n])
    trajectories = [{"seed": int(seeds[i]), "goal": goals[i].tolist(),
                     "demo_eef": demos.eef_pos[i].tolist(), "policy_eef": eef[i].tolist()}
                    for i in range(min(keep_trajectories, n))]
    return {
        "task": loaded.spec.task, "policy": str(loaded.path),
        "checkpoint_epoch": loaded.epoch, "demos": str(demos.path),
        "episodes": int(n), "mse_cm2": float(mse.mean()), "mse_cm2_std": float(mse.std()),
        "mse_cm2_median": float(np.median(mse)),
        "completion_time": policy_stats["completion_time"],
        "success_rate": policy_stats["success_rate"],
        "demo_completion_time": demo_stats["completion_time"],
        "demo_success_rate": demo_stats["success_rate"],
        "mse_readings": readings,
        "trajectories": trajectories,
        **computed_with(device),
    }
