"""Episode-major replay: arrays [capacity, T(+1), dim]; HER 'future' relabelling as a pure function.

Storing whole episodes keeps a transition's future inside its own row, so relabelling with a goal
achieved later in the same episode is three array operations (Andrychowicz et al., 2017).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

if TYPE_CHECKING:
    from dgail.data import Demos

ComputeReward = Callable[[np.ndarray, np.ndarray], np.ndarray]

# Per-episode keys and whether they have T+1 entries (states) or T (transitions).
EPISODE_KEYS = {"observation": True, "achieved_goal": True, "desired_goal": True, "action": False}


def her_future_probability(k: int) -> float:
    """Fraction of relabelled samples for k relabelled goals per real one: 1 - 1/(1+k)."""
    return 1.0 - 1.0 / (1.0 + k) if k > 0 else 0.0


@dataclass(frozen=True)
class Draw:
    """The random part of sampling one batch: which (episode, t) rows, which of them get a goal
    from a later step, and from which step. Drawing is separate from gathering the arrays so a
    trainer can draw every batch of a cycle in order (the same random stream as sampling them
    one by one) and gather and preprocess them all in one call."""

    ep: np.ndarray
    t: np.ndarray
    relabel: np.ndarray
    future_t: np.ndarray


def draw_transitions(n_episodes: int, horizon: int, batch_size: int, rng: np.random.Generator,
                     future_p: float = 0.0) -> Draw:
    """Uniform (episode, t) from the first `n_episodes` rows; with probability `future_p` a row is
    relabelled with the achieved goal of a uniformly chosen later step t+1..T ('future')."""
    if n_episodes <= 0:
        raise ValueError("cannot sample from an empty replay buffer")
    ep = rng.integers(0, n_episodes, size=batch_size)
    t = rng.integers(0, horizon, size=batch_size)
    relabel = rng.random(batch_size) < future_p
    future_t = t + 1 + (rng.random(batch_size) * (horizon - t)).astype(np.int64)
    return Draw(ep, t, relabel, future_t)


def draw_from_rows(rows: np.ndarray, horizon: int, batch_size: int, rng: np.random.Generator,
                   future_p: float = 0.0) -> Draw:
    """As draw_transitions, but uniform over the flat (episode * horizon + t) indices `rows`
    only; relabelling 'future' as there."""
    if len(rows) == 0:
        raise ValueError("cannot sample from an empty set of rows")
    pick = rows[rng.integers(0, len(rows), size=batch_size)]
    ep, t = pick // horizon, pick % horizon
    relabel = rng.random(batch_size) < future_p
    future_t = t + 1 + (rng.random(batch_size) * (horizon - t)).astype(np.int64)
    return Draw(ep, t, relabel, future_t)


def gather_transitions(episodes: dict[str, np.ndarray], draws: Draw | Sequence[Draw],
                       compute_reward: ComputeReward | None = None) -> dict[str, np.ndarray]:
    """The transitions of one or several draws, their rows one draw after another: obs, obs_next,
    ag, ag_next, goal (relabelled where drawn), action, reward if `compute_reward` is given
    (recomputed from the achieved goal after the step and the goal, so relabelled rewards are
    consistent), and the indices: episode_index, t, relabelled."""
    if isinstance(draws, Draw):
        draws = [draws]
    ep, t, relabel, future_t = (np.concatenate([getattr(d, f) for d in draws])
                                for f in ("ep", "t", "relabel", "future_t"))
    batch = {
        "obs": episodes["observation"][ep, t],
        "obs_next": episodes["observation"][ep, t + 1],
        "ag": episodes["achieved_goal"][ep, t],
        "ag_next": episodes["achieved_goal"][ep, t + 1],
        "goal": episodes["desired_goal"][ep, t],
        "action": episodes["action"][ep, t],
        "episode_index": ep,
        "t": t,
    }
    batch["goal"][relabel] = episodes["achieved_goal"][ep[relabel], future_t[relabel]]
    batch["relabelled"] = relabel
    if compute_reward is not None:
        batch["reward"] = np.asarray(compute_reward(batch["ag_next"], batch["goal"]), np.float32)
    return batch


def sample_transitions(
    episodes: dict[str, np.ndarray],
    n_episodes: int,
    batch_size: int,
    rng: np.random.Generator,
    future_p: float = 0.0,
    compute_reward: ComputeReward | None = None,
) -> dict[str, np.ndarray]:
    """One batch of uniform transitions from the first `n_episodes` rows of `episodes`, goals
    relabelled 'future' with probability `future_p` (draw_transitions + gather_transitions)."""
    draw = draw_transitions(n_episodes, episodes["action"].shape[1], batch_size, rng, future_p)
    return gather_transitions(episodes, draw, compute_reward)


class EpisodeReplay:
    """A ring buffer of whole episodes; `keep_rows` restricts sampling to some of its steps."""

    def __init__(self, capacity: int, horizon: int, dims: dict[str, int]):
        self.capacity, self.horizon = capacity, horizon
        self.rows: np.ndarray | None = None  # flat (episode * horizon + t) indices drawn from
        self.data = {
            key: np.zeros((capacity, horizon + (1 if is_state else 0), dims[key]), np.float32)
            for key, is_state in EPISODE_KEYS.items()
        }
        self.total_stored = 0  # episodes ever stored; the write position is total % capacity

    def __len__(self) -> int:
        return min(self.total_stored, self.capacity)

    def store(self, episodes: dict[str, np.ndarray]) -> None:
        if self.rows is not None:
            raise ValueError("a buffer restricted to some rows takes no more episodes")
        n = episodes["action"].shape[0]
        idx = (self.total_stored + np.arange(n)) % self.capacity
        for key in EPISODE_KEYS:
            self.data[key][idx] = episodes[key]
        self.total_stored += n

    def recent(self, n: int) -> dict[str, np.ndarray]:
        """The last n stored episodes, oldest first."""
        n = min(n, len(self))
        idx = (self.total_stored - n + np.arange(n)) % self.capacity
        return {key: arr[idx] for key, arr in self.data.items()}

    def sample(self, batch_size, rng, future_p=0.0, compute_reward=None) -> dict[str, np.ndarray]:
        return gather_transitions(self.data, self.draw(batch_size, rng, future_p), compute_reward)

    def keep_rows(self, keep: np.ndarray) -> None:
        """Draw only the steps where `keep` ((episodes stored, horizon) bool) is True; a fixed
        buffer's concern (the demonstrations'), so nothing may be stored after it."""
        if keep.shape != (len(self), self.horizon) or not keep.any():
            raise ValueError(f"keep must be a ({len(self)}, {self.horizon}) mask with a True")
        self.rows = np.flatnonzero(keep.reshape(-1))

    def draw(self, batch_size: int, rng: np.random.Generator, future_p: float = 0.0) -> Draw:
        if self.rows is not None:
            return draw_from_rows(self.rows, self.horizon, batch_size, rng, future_p)
        return draw_transitions(len(self), self.horizon, batch_size, rng, future_p)

    def gather(self, draws: Draw | Sequence[Draw],
               compute_reward: ComputeReward | None = None) -> dict[str, np.ndarray]:
        return gather_transitions(self.data, draws, compute_reward)


def demo_replay(demos: "Demos", task: str, num_demos: int | None, steps: int | None = None
                ) -> tuple[EpisodeReplay, float]:
    """The first `num_demos` episodes of `demos` as a replay buffer, and their success rate;
    episodes of `steps` steps (the task's episode by default)."""
    from dgail.envs import EPISODE_STEPS
    from dgail.errors import DgailError

    steps = EPISODE_STEPS if steps is None else steps

    if demos.task != task:
        raise DgailError(f"{demos.path}: demonstrations are for task {demos.task!r}, not {task!r}")
    if demos.n_episodes < 1:
        raise DgailError(f"{demos.path}: no demonstration episodes to learn from")
    if num_demos is not None and num_demos < 1:
        raise DgailError(f"--num-demos must be >= 1, not {num_demos}")
    if num_demos is not None and num_demos > demos.n_episodes:
        raise DgailError(f"{demos.path}: --num-demos {num_demos}, but the file holds only "
                         f"{demos.n_episodes} episodes")
    n = demos.n_episodes if num_demos is None else num_demos
    if demos.actions.shape[1] != steps:
        raise DgailError(f"{demos.path}: episodes have {demos.actions.shape[1]} steps, "
                         f"expected {steps}")
    arrays = {k: v[:n] for k, v in demos.episode_arrays().items()}
    buffer = EpisodeReplay(n, steps, {k: v.shape[-1] for k, v in arrays.items()})
    buffer.store(arrays)
    return buffer, float(demos.success[:n].mean())
