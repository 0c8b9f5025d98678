"""Running mean/std normaliser with clipping (numpy only), as in the HER baselines."""

from __future__ import annotations

import numpy as np


class Normalizer:
    """Tracks sum, sum of squares and count; normalises to (x - mean) / std, clipped.

    std is floored at `eps` so constant inputs (e.g. a fixed gripper coordinate) do not blow up.
    """

    def __init__(self, size: int, eps: float = 1e-2, clip: float = 5.0):
        self.size, self.eps, self.clip = size, eps, clip
        self.sum = np.zeros(size, np.float64)
        self.sumsq = np.zeros(size, np.float64)
        self.count = 0.0
        self.mean = np.zeros(size, np.float32)
        self.std = np.ones(size, np.float32)

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, np.float64).reshape(-1, self.size)
        self.sum += x.sum(axis=0)
        self.sumsq += np.square(x).sum(axis=0)
        self.count += x.shape[0]
        mean = self.sum / self.count
        var = np.maximum(self.eps**2, self.sumsq / self.count - np.square(mean))
        self.mean = mean.astype(np.float32)
        self.std = np.sqrt(var).astype(np.float32)

    def normalize(self, x: np.ndarray) -> np.ndarray:
        return np.clip((x - self.mean) / self.std, -self.clip, self.clip).astype(np.float32)

    def clipped_rows(self, x: np.ndarray) -> np.ndarray:
        """Per row of `x`: does normalising clip any entry (the policy cannot tell it apart)?"""
        z = (np.asarray(x).reshape(-1, self.size) - self.mean) / self.std
        return (np.abs(z) > self.clip).any(axis=1)

    def state_dict(self) -> dict:
        return {
            "size": self.size, "eps": self.eps, "clip": self.clip, "count": self.count,
            "sum": self.sum.tolist(), "sumsq": self.sumsq.tolist(),
            "mean": self.mean.tolist(), "std": self.std.tolist(),
        }

    @classmethod
    def from_state_dict(cls, state: dict) -> "Normalizer":
        norm = cls(int(state["size"]), float(state["eps"]), float(state["clip"]))
        norm.load_state_dict(state)
        return norm

    def load_state_dict(self, state: dict) -> None:
        if int(state["size"]) != self.size:
            raise ValueError(f"normalizer size {state['size']} != expected {self.size}")
        self.count = float(state["count"])
        self.sum = np.asarray(state["sum"], np.float64)
        self.sumsq = np.asarray(state["sumsq"], np.float64)
        self.mean = np.asarray(state["mean"], np.float32)
        self.std = np.asarray(state["std"], np.float32)
