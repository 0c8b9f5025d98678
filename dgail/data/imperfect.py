"""Imperfect demonstrations made usable: failed episodes relabelled with the goal they did reach,
and the idle steps of stop-and-go demonstrations left out of what is learnt from.

A demonstration of a goal-conditioned task that missed its goal still shows how to reach the goal
it did reach: its block's final position. `relabel_failures` gives such an episode that final
achieved goal as its desired goal at every step (Andrychowicz et al.'s hindsight, applied to the
demonstrations once, at load time), so every episode becomes a valid demonstration.

A person at a keyboard waits between key presses: steps with no motion before the task is done.
`moving_steps` marks the steps worth learning from: every step but those idle ones (the waiting
after success is kept: holding the block on the goal is what is demonstrated there).

A person at a keyboard also moves slower than the arm can: a key press commands a fixed share of
the largest step (the keyboard-style demonstrator: half of it, one axis at a time), and a policy
that imitates the actions moves as slowly, too slowly for far goals within the episode.
`full_speed` scales the motion part of every demonstration action by one factor per file, so that
the file's typical motion command becomes the largest the task allows; `contract_time` keeps the
demonstrated states and makes each two steps one, their motions added (two half steps along an
axis become one full step to the same state), so every transition stays one the arm can make.

`prepare_demos` applies what a method's config asks of these (demo_failures, demo_speed,
demo_idle) to the demonstrations it learns from.

Pure numpy on `Demos`; the inputs are never modified.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from dgail.data.hdf5 import Demos

DEMO_FAILURES = ("keep", "relabel")
DEMO_IDLE = ("keep", "skip")
DEMO_SPEED = ("keep", "scale", "contract")

IDLE_ACTION = 0.01
"""A step is idle when every motion entry of its action (all but the gripper's) is below this
in absolute value: 0.5 mm of commanded end-effector motion on a Fetch task."""


def check_demo_handling(failures: str, idle: str, speed: str = "keep") -> None:
    """A config's demo_failures, demo_idle and demo_speed, or a clear error."""
    from dgail.errors import DgailError

    if failures not in DEMO_FAILURES:
        raise DgailError(f"demo_failures must be one of {DEMO_FAILURES}, not {failures!r}")
    if idle not in DEMO_IDLE:
        raise DgailError(f"demo_idle must be one of {DEMO_IDLE}, not {idle!r}")
    if speed not in DEMO_SPEED:
        raise DgailError(f"demo_speed must be one of {DEMO_SPEED}, not {speed!r}")


def goal_reached(achieved: np.ndarray, desired: np.ndarray, threshold: float) -> np.ndarray:
    """Fetch's success test, batched: the achieved goal within `threshold` metres of the goal."""
    return np.linalg.norm(achieved - desired, axis=-1) < threshold


def failed_episodes(demos: Demos, threshold: float) -> np.ndarray:
    """(N,) bool: the episodes whose achieved goal is farther than `threshold` from the goal at
    the last step (judged from the goals, whatever the file's success metadata says)."""
    return ~goal_reached(demos.achieved_goals[:, -1], demos.desired_goals[:, -1], threshold)


def goal_done(demos: Demos, threshold: float) -> np.ndarray:
    """(N, T) bool: the episode's goal has been reached in state t or before (step t is taken
    after it)."""
    reached = goal_reached(demos.achieved_goals[:, :-1], demos.desired_goals[:, :-1], threshold)
    return np.maximum.accumulate(reached, axis=1)


def relabel_failures(demos: Demos, threshold: float) -> tuple[Demos, int]:
    """`demos` with each episode that fails at its last step (the achieved goal farther than
    `threshold` from the desired one, judged from the goals themselves, whatever the file's
    metadata says) given its final achieved goal as the desired goal at every step, and its
    per-step and final success recomputed; and how many episodes were relabelled."""
    failed = failed_episodes(demos, threshold)
    if not failed.any():
        return demos, 0
    desired = demos.desired_goals.copy()
    desired[failed] = demos.achieved_goals[failed, -1:, :]
    # is_success[t] is the test after step t, on the achieved goal of state t + 1
    is_success = goal_reached(demos.achieved_goals[:, 1:], desired[:, 1:], threshold)
    is_success = np.where(failed[:, None], is_success, demos.is_success).astype(
        demos.is_success.dtype)
    success = np.where(failed, 1, np.asarray(demos.success)).astype(np.asarray(demos.success).dtype)
    attrs = {**demos.attrs, "relabelled_failures": int(failed.sum()),
             "success_rate_as_recorded": float(demos.attrs.get("success_rate", 1 - failed.mean()))}
    attrs["success_rate"] = float(success.mean())
    return dataclasses.replace(demos, desired_goals=desired, is_success=is_success,
                               success=success, attrs=attrs), int(failed.sum())


def moving_steps(demos: Demos, threshold: float) -> np.ndarray:
    """(N, T) bool: the steps to learn from. False at an idle step (no motion commanded, the
    gripper's command unchanged from the step before) taken before the episode's goal is first
    reached; True everywhere else, so an episode keeps every step once its goal is reached."""
    actions = demos.actions
    still = np.all(np.abs(actions[..., :-1]) < IDLE_ACTION, axis=-1)
    gripper = np.sign(actions[..., -1])
    same_grip = np.ones_like(still)
    same_grip[:, 1:] = gripper[:, 1:] == gripper[:, :-1]
    return ~(still & same_grip & ~goal_done(demos, threshold))


def motion_command(demos: Demos, threshold: float) -> float:
    """The demonstrations' typical motion command: the median, over the steps that move before
    their episode's goal is first reached, of the largest motion entry's magnitude (0.0 when no
    step moves)."""
    motion = np.abs(demos.actions[..., :-1]).max(axis=-1)
    moving = motion[~goal_done(demos, threshold) & (motion >= IDLE_ACTION)]
    return float(np.median(moving)) if moving.size else 0.0


def full_speed(demos: Demos, threshold: float, max_action: float = 1.0) -> tuple[Demos, float]:
    """`demos` with the motion entries of every action (all but the gripper's) multiplied by
    max_action / motion_command(demos) and clipped to +-max_action, and that factor; `demos`
    itself and 1.0 when the typical command is already the largest (or nothing moves)."""
    command = motion_command(demos, threshold)
    if command <= 0.0 or command >= max_action:
        return demos, 1.0
    factor = max_action / command
    actions = demos.actions.copy()
    actions[..., :-1] = np.clip(actions[..., :-1] * factor, -max_action, max_action)
    attrs = {**demos.attrs, "motion_scaled_by": factor}
    return dataclasses.replace(demos, actions=actions, attrs=attrs), factor


def contract_time(demos: Demos, max_action: float = 1.0) -> Demos:
    """`demos` with each two consecutive steps made one: every second state, the two actions'
    motion entries added (clipped to +-max_action) and the second's gripper command, the reward
    and success after the second; episodes of T / 2 steps (T even)."""
    steps = demos.actions.shape[1]
    if steps % 2:
        raise ValueError(f"contract_time needs an even number of steps, not {steps}")
    first, second = demos.actions[:, 0::2], demos.actions[:, 1::2]
    actions = second.copy()
    actions[..., :-1] = np.clip(first[..., :-1] + second[..., :-1], -max_action, max_action)
    attrs = {**demos.attrs, "time_contracted": 2}
    return dataclasses.replace(
        demos, attrs=attrs, observations=demos.observations[:, ::2],
        achieved_goals=demos.achieved_goals[:, ::2], desired_goals=demos.desired_goals[:, ::2],
        eef_pos=demos.eef_pos[:, ::2], actions=actions, rewards=demos.rewards[:, 1::2],
        is_success=demos.is_success[:, 1::2])


def prepare_demos(demos: Demos, threshold: float, max_action: float = 1.0,
                  failures: str = "keep", idle: str = "keep",
                  speed: str = "keep") -> tuple[Demos, np.ndarray | None]:
    """The demonstrations as a method learns from them, by its config's demo_failures,
    demo_speed and demo_idle (check_demo_handling): failed episodes relabelled ('relabel'),
    then the motion scaled to the arm's largest ('scale') or each two steps made one
    ('contract'); and with idle 'skip' the (N, T') steps to learn from (moving_steps of the
    result), else None (every step). `threshold` is the task's success distance, `max_action`
    its largest action entry; `demos` itself when nothing changes it."""
    if failures == "relabel":  # every episode a valid demonstration
        demos, _ = relabel_failures(demos, threshold)
    if speed == "scale":  # the typical motion command made the arm's largest
        demos, _ = full_speed(demos, threshold, max_action)
    elif speed == "contract":  # two steps made one, to the same states
        demos = contract_time(demos, max_action)
    keep = moving_steps(demos, threshold) if idle == "skip" else None
    return demos, keep
