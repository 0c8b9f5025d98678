"""Success rate, steps to first success, completion time and EWMA smoothing (paper eq. 17)."""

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


def evaluate_checkpoint(policy: str, episodes: int = 100, seed: int = 0, task: str | None = None,
                        n_envs: int = 20, workers: int | None = None) -> dict:
    """Success statistics of a saved policy ('builtin:NAME', a checkpoint or a run directory)
    on `episodes` held-out tasks (seeds never used while learning)."""
    from dgail.checkpoints import PolicyCheckpoint, resolve_policy_path
    from dgail.envs import VecEnv, task_seeds
    from dgail.training import evaluate_policy

    loaded = PolicyCheckpoint(resolve_policy_path(policy), task)
    seeds = task_seeds("heldout", seed, episodes)
    with VecEnv(loaded.spec.task, min(n_envs, episodes), workers=workers) as venv:
        stats = evaluate_policy(venv, loaded, seeds)
    return {"task": loaded.spec.task, "policy": str(loaded.path), "seed": seed,
            "seed_range": [int(seeds.min()), int(seeds.max())], **stats}
