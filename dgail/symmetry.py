"""Demonstrations turned about the vertical axis: one recorded push, many directions.

A Fetch push or pick-and-place seen from above looks the same when the whole scene is rotated
about a vertical axis: positions and velocities rotate in the table plane, the block's yaw turns
by the same angle, heights and the gripper's opening stay. So a demonstration that pushes the
block 20 cm east is, rotated, one that pushes it 20 cm north. With few demonstrations the goal
directions they cover are sparse; rotated copies fill them in.

What is not symmetric: the gripper keeps its orientation in the world (its fingers are not turned
with the scene) and the arm's reach is not round. With `--input-frame relative` (the default below
1000 demonstrations) the networks do not see absolute positions, so only the first is left.

Modes: 'none'; 'c4', quarter turns (the cube, the action box and the observation are exactly
symmetric under them, up to the gripper); 'so2', any angle, where a turned (dx, dy) action can
leave the action box [-1, 1]^2 and is clipped as the env clips it.

Each sampled row gets its own angle, about a vertical axis through the block's position in that
row's observation (the block stays where it was; gripper, block path and goal turn around it).
"""

from __future__ import annotations

import numpy as np

from dgail.errors import DgailError
from dgail.normalizer import OBJECT_POS

ROTATIONS = ("none", "c4", "so2")

# Fetch observation layout (gymnasium-robotics fetch env `_get_obs`, 25 entries)
GRIP_POS = slice(0, 3)
"""A point, turned about the pivot like the object's position (OBJECT_POS)."""
VECTORS = (slice(6, 9), slice(14, 17), slice(17, 20), slice(20, 23))
"""Object relative to gripper, object linear and angular velocity, gripper velocity: turned."""
OBJECT_ROT = slice(11, 14)
"""The block's Euler angles (gymnasium_robotics.utils.rotations): re-derived from the turned matrix."""
FETCH_OBS_DIM = 25


def check_rotation(mode: str) -> None:
    if mode not in ROTATIONS:
        raise DgailError(f"demo_rotate must be one of {ROTATIONS}, not {mode!r}")


def draw_angles(mode: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """One angle (radians) per row: quarter turns uniformly for 'c4', uniform in [0, 2 pi)
    for 'so2'."""
    if mode == "c4":
        return rng.integers(0, 4, size=n) * (np.pi / 2)
    if mode == "so2":
        return rng.uniform(0.0, 2 * np.pi, size=n)
    raise DgailError(f"no angles to draw for demo_rotate {mode!r}")


def _turn_xy(xy: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    x, y = xy[..., 0], xy[..., 1]
    return np.stack([cos * x - sin * y, sin * x + cos * y], axis=-1)


def _turn_points(p: np.ndarray, pivot: np.ndarray, cos, sin) -> np.ndarray:
    out = np.array(p, np.float64, copy=True)
    out[:, :2] = _turn_xy(out[:, :2] - pivot, cos, sin) + pivot
    return out


def _turn_euler(euler: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    from gymnasium_robotics.utils import rotations

    rz = np.zeros((len(cos), 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = cos, -sin, sin, cos, 1.0
    return rotations.mat2euler(rz @ rotations.euler2mat(euler))


def _turn_obs(obs: np.ndarray, pivot: np.ndarray, cos, sin) -> np.ndarray:
    out = np.array(obs, np.float64, copy=True)
    for part in (GRIP_POS, OBJECT_POS):
        out[:, part] = _turn_points(out[:, part], pivot, cos, sin)
    for part in VECTORS:
        out[:, part][:, :2] = _turn_xy(out[:, part][:, :2], cos, sin)
    out[:, OBJECT_ROT] = _turn_euler(out[:, OBJECT_ROT], cos, sin)
    return out


def rotate_transitions(batch: dict[str, np.ndarray], angles: np.ndarray,
                       max_action: float = 1.0) -> dict[str, np.ndarray]:
    """A gathered batch (replay.gather_transitions: obs, obs_next, ag, ag_next, goal, action)
    with row i turned by angles[i] about the vertical axis through its block (obs[i, 3:5]).
    Rewards, which depend only on goal distances, are unchanged; other keys are kept as they
    are. The action's (dx, dy) turns and is clipped to +-max_action."""
    obs = batch["obs"]
    if obs.ndim != 2 or obs.shape[1] != FETCH_OBS_DIM:
        raise DgailError(f"demo rotation needs Fetch observations of {FETCH_OBS_DIM} entries, "
                         f"got shape {obs.shape}")
    angles = np.asarray(angles, np.float64)
    cos, sin = np.cos(angles), np.sin(angles)
    pivot = np.asarray(obs[:, OBJECT_POS][:, :2], np.float64)
    out = dict(batch)
    for key in ("obs", "obs_next"):
        out[key] = _turn_obs(batch[key], pivot, cos, sin).astype(batch[key].dtype)
    for key in ("ag", "ag_next", "goal"):
        if key in batch:
            out[key] = _turn_points(batch[key], pivot, cos, sin).astype(batch[key].dtype)
    action = np.array(batch["action"], np.float64, copy=True)
    action[:, :2] = np.clip(_turn_xy(action[:, :2], cos, sin), -max_action, max_action)
    out["action"] = action.astype(batch["action"].dtype)
    return out
