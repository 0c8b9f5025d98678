"""A success classifier learned from the demonstrations' own success labels.

C(s|g) is the probability that state s meets goal g, learned from the demonstration transitions
alone: each one's next state labelled by the file's per-step `is_success` (what the recorder
stored, never the environment's test at training time). A method may add lambda * C(s'|g) to
its reward, so that the critic values reaching the goal sooner than the demonstrations do: an
imitation reward alone pays a policy for moving at the demonstrator's pace, however slow.
Example-based control in the sense of VICE (Singh et al. 2019), but trained on demonstration
states only: the generator's states are never its negatives, so a policy that succeeds is not
taught to look unsuccessful.

What C reads (`success_inputs`): 'state', the whole normalised s'|g, or 'goals', only the gap
between the goal achieved after the step and the desired one, ag(s') - g, scaled by the
demonstrations' RMS gap. Success in these tasks is a predicate of that pair (a goal-conditioned
env's test), so a classifier of the gap alone learnt from the demonstrations' labels holds on
states the demonstrations never visited, and on rows whose goal was relabelled (`gen_relabel`:
the generator's transitions with a goal achieved later in their episode, which it then pays as
HER pays them, from the file's labels instead of the env's test).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from dgail.envs import TaskSpec
from dgail.errors import DgailError
from dgail.nets import HIDDEN, adam, mlp, run_mlp


SUCCESS_INPUTS = ("state", "goals")
"""What the classifier reads: the normalised s'|g, or the goal gap ag(s') - g (scaled)."""


def success_key(inputs: str) -> str:
    """The batch key of the classifier's input for `inputs` (SUCCESS_INPUTS)."""
    return {"state": "x_next", "goals": "goal_gap"}[inputs]


def gap_scale(achieved_next: np.ndarray, desired: np.ndarray) -> float:
    """The RMS length of the goal gaps ag(s') - g over the demonstrations' steps (a fixed scale,
    so that C's input is of order one whatever the task's units)."""
    gap = np.asarray(achieved_next, np.float64) - np.asarray(desired, np.float64)
    rms = float(np.sqrt(np.mean(np.sum(gap ** 2, axis=-1)))) if gap.size else 0.0
    return rms if rms > 0 else 1.0


def goal_gap(achieved_next: np.ndarray, goal: np.ndarray, scale: float) -> np.ndarray:
    """C's input with `success_inputs` 'goals': (ag(s') - g) / scale, one row per transition."""
    return ((np.asarray(achieved_next) - np.asarray(goal)) / scale).astype(np.float32)


class SuccessClassifier:
    def __init__(self, spec: TaskSpec, lr: float = 1e-3, seed: int = 0,
                 hidden: tuple[int, ...] = HIDDEN, device: str | torch.device = "cpu",
                 inputs: str = "state"):
        if inputs not in SUCCESS_INPUTS:
            raise ValueError(f"inputs must be one of {SUCCESS_INPUTS}, not {inputs!r}")
        self.inputs = inputs
        in_dim = spec.input_dim if inputs == "state" else spec.goal_dim
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed + 104729)
            self.net = mlp(in_dim, 1, hidden).to(device)
        self.opt = adam(self.net, lr, (0.9, 0.999))

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        return run_mlp(self.net, x).squeeze(-1)

    def update(self, x: torch.Tensor, label: torch.Tensor, autocast=None,
               weight: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """One step of binary cross-entropy on normalised inputs `x` and 0/1 labels (`weight`:
        per row, 0 for rows without a recorded label)."""
        context = autocast if autocast is not None else torch.autocast("cpu", enabled=False)

        def logits(x):
            with context:
                return self.logits(x)

        loss, logit = success_loss(logits, x, label, weight)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        return success_metrics(loss.detach(), logit, label, weight)

    @torch.no_grad()
    def prob(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.logits(x).float())


def success_loss(logits, x: torch.Tensor, label: torch.Tensor,
                 weight: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """The classifier's loss, binary cross-entropy of `logits(x)` against the 0/1 labels (the
    mean over the rows of nonzero `weight`, where given); (loss, the logits detached). Written
    once: SuccessClassifier.update and dgail.fused run it."""
    logit = logits(x)
    if weight is None:
        return F.binary_cross_entropy_with_logits(logit.float(), label.float()), logit.detach()
    rows = F.binary_cross_entropy_with_logits(logit.float(), label.float(), reduction="none")
    return (rows * weight).sum() / weight.sum().clamp_min(1.0), logit.detach()


def success_metrics(loss: torch.Tensor, logit: torch.Tensor, label: torch.Tensor,
                    weight: torch.Tensor | None = None) -> dict:
    with torch.no_grad():
        right = ((logit > 0).float() == label.float()).float()
        if weight is None:
            accuracy, positive = right.mean(), label.float().mean()
        else:
            total = weight.sum().clamp_min(1.0)
            accuracy, positive = (right * weight).sum() / total, (label * weight).sum() / total
        return {"success/loss": loss, "success/accuracy": accuracy,
                "success/positive": positive}


def demo_success_labels(is_success: np.ndarray, ep: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The recorded success after step t of episode ep (is_success[t] is the test on state t+1),
    one float per drawn transition."""
    return np.asarray(is_success, np.float32)[ep, t]


def check_success_labels(is_success: np.ndarray, path, n_episodes: int) -> None:
    """Refuse to learn the classifier from per-step success labels of one class only (nothing
    to tell apart): which file, what it holds, what to do."""
    share = float(np.mean(is_success)) if np.size(is_success) else 0.0
    if share in (0.0, 1.0):
        raise DgailError(
            f"{path}: --success-reward learns from the demonstrations' per-step success "
            f"(is_success), but every step of the {n_episodes} episodes used is a "
            f"{'success' if share else 'failure'}: nothing to tell apart; drop --success-reward")
