"""A success classifier learned from the demonstrations' own success labels.

C(s|g) is the probability that state s meets goal g, learned from the demonstration transitions
alone: each one's next state labelled by the file's per-step `is_success` (what the recorder
stored, never the environment's test at training time). A method may add lambda * C(s'|g) to
its reward, so that the critic values reaching the goal sooner than the demonstrations do: an
imitation reward alone pays a policy for moving at the demonstrator's pace, however slow.
Example-based control in the sense of VICE (Singh et al. 2019), but trained on demonstration
states only: the generator's states are never its negatives, so a policy that succeeds is not
taught to look unsuccessful.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from dgail.envs import TaskSpec
from dgail.nets import HIDDEN, adam, mlp, run_mlp


class SuccessClassifier:
    def __init__(self, spec: TaskSpec, lr: float = 1e-3, seed: int = 0,
                 hidden: tuple[int, ...] = HIDDEN, device: str | torch.device = "cpu"):
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed + 104729)
            self.net = mlp(spec.input_dim, 1, hidden).to(device)
        self.opt = adam(self.net, lr, (0.9, 0.999))

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        return run_mlp(self.net, x).squeeze(-1)

    def update(self, x: torch.Tensor, label: torch.Tensor, autocast=None) -> dict[str, torch.Tensor]:
        """One step of binary cross-entropy on normalised inputs `x` and 0/1 labels."""
        context = autocast if autocast is not None else torch.autocast("cpu", enabled=False)

        def logits(x):
            with context:
                return self.logits(x)

        loss, logit = success_loss(logits, x, label)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        return success_metrics(loss.detach(), logit, label)

    @torch.no_grad()
    def prob(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.logits(x).float())


def success_loss(logits, x: torch.Tensor, label: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor]:
    """The classifier's loss, binary cross-entropy of `logits(x)` against the 0/1 labels;
    (loss, the logits detached). Written once: SuccessClassifier.update and dgail.fused run it."""
    logit = logits(x)
    return F.binary_cross_entropy_with_logits(logit.float(), label.float()), logit.detach()


def success_metrics(loss: torch.Tensor, logit: torch.Tensor, label: torch.Tensor) -> dict:
    with torch.no_grad():
        accuracy = ((logit > 0).float() == label.float()).float().mean()
        return {"success/loss": loss, "success/accuracy": accuracy,
                "success/positive": label.float().mean()}


def demo_success_labels(is_success: np.ndarray, ep: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The recorded success after step t of episode ep (is_success[t] is the test on state t+1),
    one float per drawn transition."""
    return np.asarray(is_success, np.float32)[ep, t]
