"""The teleoperation controls: one key press moves the end effector along one axis by a fixed
step, or toggles the gripper; every control is one env step, so a person sets the pace.

A Fetch action is (dx, dy, dz, gripper) in [-1, 1]; the env moves the end effector by 5 cm per
unit of dx, dy, dz (gymnasium-robotics' pos_ctrl scale), and the gripper opens for a positive
last entry and closes for a negative one. A control sets one axis to +-STEP and leaves the others
at 0; the gripper entry is the toggled state, held until toggled again.
"""

from __future__ import annotations

import numpy as np

STEP = 0.5
"""Action per key press on one axis: 2.5 cm of end-effector motion."""
MOVE_M = 0.05 * STEP
"""End-effector motion per key press, metres."""

CONTROLS = {  # control -> (axis, sign); keys and buttons of the page map onto these
    "x+": (0, 1.0), "x-": (0, -1.0), "y+": (1, 1.0), "y-": (1, -1.0),
    "z+": (2, 1.0), "z-": (2, -1.0), "wait": (None, 0.0), "gripper": (None, 0.0),
}
GRIPPER_OPEN, GRIPPER_CLOSED = 1.0, -1.0


def control_action(control: str, gripper: float) -> np.ndarray:
    """The action of one control given the gripper's held state (after a 'gripper' toggle the
    caller passes the new state)."""
    if control not in CONTROLS:
        raise ValueError(f"unknown control {control!r}; controls: {', '.join(CONTROLS)}")
    axis, sign = CONTROLS[control]
    action = np.zeros(4, np.float32)
    if axis is not None:
        action[axis] = sign * STEP
    action[3] = GRIPPER_OPEN if gripper > 0 else GRIPPER_CLOSED
    return action
