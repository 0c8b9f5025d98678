"""A keyboard-style demonstrator: a scripted policy that acts only as the teleoperation controls
allow (dgail.teleop.controls: one axis at a time at the fixed step, the gripper as a toggle) and
waits a few steps whenever it changes what it is doing, as a patient person pressing keys would.

Push: rise above the block, travel (one axis at a time) to the side of the block opposite the
goal along the axis with the larger distance to go, lower, and push along that axis until the
block is within reach of the goal on it; then the other axis. Pick-and-place: travel above the
block, open, lower, close, rise to the goal's height, travel to the goal, and hold.

`dgail demos record --expert keyboard` records with it; the file's metadata and the printout
give its success rate and mean steps to success.
"""

from __future__ import annotations

import numpy as np

from dgail.teleop.controls import GRIPPER_CLOSED, GRIPPER_OPEN, MOVE_M, control_action

HALF = MOVE_M / 2
"""A person stops pressing once the remaining distance is under half a step."""
CLEAR = 0.06
"""Height above the block at which the gripper travels."""
BEHIND = 0.05
"""Distance behind the block's centre at which a push starts."""
REACTION_STEPS = (0, 2)
"""Further steps of waiting (uniform in this range) after the step on which the demonstrator
changes phase."""


MARGIN = 0.035
"""Half the block (2.5 cm) and a finger's clearance: closer than this to the block's centre on
both horizontal axes, the gripper would hit it."""


def _clear_order(grip: np.ndarray, target: np.ndarray, block: np.ndarray):
    """The order of the two horizontal axes in which the gripper can travel from `grip` to
    `target` at its current height without crossing the block, or None if both orders cross."""
    for order in ((0, 1), (1, 0)):
        corner = grip[:2].copy()
        corner[order[0]] = target[order[0]]
        if not (_crosses(grip[:2], corner, block) or _crosses(corner, target[:2], block)):
            return order
    return None


def _crosses(a: np.ndarray, b: np.ndarray, block: np.ndarray) -> bool:
    """Whether the axis-aligned segment a-b passes within MARGIN of the block on both axes."""
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return bool(np.all(lo - MARGIN < block[:2]) and np.all(block[:2] < hi + MARGIN))


class KeyboardDemonstrator:
    """A batched policy (obs, goal) -> actions over n envs; `start_episodes(n)` resets it (the
    rollout calls it at each episode start)."""

    name = "keyboard"

    def __init__(self, task: str, seed: int = 0):
        if task not in ("push", "pick-and-place"):
            raise ValueError(f"the keyboard demonstrator knows push and pick-and-place, not "
                             f"{task!r}")
        self.task = task
        self.rng = np.random.default_rng([seed, 7])
        self.states: list[dict] = []

    def start_episodes(self, n: int) -> None:
        self.states = [{"phase": "start", "wait": 0, "gripper": GRIPPER_CLOSED, "axis": None}
                       for _ in range(n)]

    def __call__(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        if len(self.states) != len(obs):
            self.start_episodes(len(obs))
        return np.stack([self._act(s, o, g) for s, o, g in zip(self.states, obs, goal)])

    act = __call__

    # ------------------------------------------------------------------ one env
    def _act(self, state: dict, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        if state["wait"] > 0:
            state["wait"] -= 1
            return control_action("wait", state["gripper"])
        grip, block = obs[:3], obs[3:6]
        control = (self._push if self.task == "push" else self._pick)(state, grip, block, goal)
        if control == "gripper":
            state["gripper"] = GRIPPER_OPEN if state["gripper"] < 0 else GRIPPER_CLOSED
        return control_action(control, state["gripper"])

    def _phase(self, state: dict, phase: str) -> None:
        if state["phase"] != phase:
            state["phase"] = phase
            state["wait"] = int(self.rng.integers(*REACTION_STEPS, endpoint=True))

    @staticmethod
    def _toward(position: np.ndarray, target: np.ndarray, axes=(0, 1, 2)) -> str | None:
        """The control along the axis (of `axes`) with the largest remaining distance, if any
        is over half a step."""
        error = target - position
        axis = max(axes, key=lambda a: abs(error[a]))
        if abs(error[axis]) <= HALF:
            return None
        return f"{'xyz'[axis]}{'+' if error[axis] > 0 else '-'}"

    def _push(self, state: dict, grip, block, goal) -> str:
        to_go = goal[:2] - block[:2]
        if state["axis"] is None or abs(to_go[state["axis"]]) <= HALF:
            pending = [a for a in (0, 1) if abs(to_go[a]) > HALF]
            if not pending:
                self._phase(state, "done")
                return "wait"
            state["axis"] = max(pending, key=lambda a: abs(to_go[a]))
            self._phase(state, "rise")
        axis = state["axis"]
        sign = np.sign(to_go[axis])
        start = block.copy()
        start[axis] -= sign * BEHIND
        other = 1 - axis
        aligned = abs(grip[other] - block[other]) <= HALF and \
            sign * (block[axis] - grip[axis]) > 0
        if state["phase"] == "push":
            if not aligned or grip[2] > block[2] + HALF:
                self._phase(state, "rise")
            else:
                return f"{'xy'[axis]}{'+' if sign > 0 else '-'}"
        if state["phase"] == "lower":
            move = self._toward(grip, np.array([*grip[:2], block[2]]), axes=(2,))
            if move is None:
                self._phase(state, "push")
                return "wait"
            return move
        low = grip[2] < block[2] + CLEAR - HALF
        order = _clear_order(grip, start, block) if low else (other, axis)
        if state["phase"] in ("start", "rise", "done"):
            if order is not None:  # a way around the block at this height: no need to rise
                self._phase(state, "travel")
            else:
                self._phase(state, "rise")
                if low:
                    return "z+"
                self._phase(state, "travel")
        if order is None:  # the way ahead crosses the block (it moved): over it
            self._phase(state, "rise")
            return "z+"
        for a in order:  # one axis at a time, the first until it is done
            move = self._toward(grip, np.array([*start[:2], grip[2]]), axes=(a,))
            if move is not None:
                return move
        self._phase(state, "lower")
        return "wait"

    def _pick(self, state: dict, grip, block, goal) -> str:
        phase = state["phase"]
        held = state["gripper"] < 0 and np.linalg.norm(grip - block) < 0.03
        if phase in ("start", "travel"):
            self._phase(state, "travel")
            target = np.array([*block[:2], max(grip[2], block[2] + CLEAR)])
            if grip[2] < block[2] + CLEAR - HALF and np.linalg.norm(grip[:2] - block[:2]) > HALF:
                return "z+"
            move = self._toward(grip, target, axes=(0, 1))
            if move is not None:
                return move
            self._phase(state, "open")
            return "wait"
        if phase == "open":
            self._phase(state, "lower")
            return "gripper" if state["gripper"] < 0 else "wait"
        if phase == "lower":
            move = self._toward(grip, np.array([*block[:2], block[2]]), axes=(2,))
            if move is not None:
                return move
            self._phase(state, "close")
            return "wait"
        if phase == "close":
            self._phase(state, "carry")
            return "gripper" if state["gripper"] > 0 else "wait"
        if phase == "carry":
            if not held and np.linalg.norm(block[:2] - grip[:2]) > 0.03:
                self._phase(state, "travel")  # dropped it: start over
                if state["gripper"] < 0:
                    return "gripper"
                return "wait"
            move = self._toward(grip, np.array([*grip[:2], goal[2]]), axes=(2,))
            if move is None:
                move = self._toward(grip, goal, axes=(0, 1))
            return move or "wait"
        return "wait"
