"""The three networks of the paper (section 4.2): 3 hidden layers of 256 ReLU units each."""

from __future__ import annotations

import contextlib

import torch
from torch import nn

HIDDEN = (256, 256, 256)


def mlp(in_dim: int, out_dim: int, hidden: tuple[int, ...] = HIDDEN) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(in_dim, width), nn.ReLU()]
        in_dim = width
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


def run_mlp(net: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
    """Hidden layers under whatever autocast is active; the output layer always in float32
    (so Q-values and logits keep full precision when the matmuls run in bfloat16)."""
    for layer in net[:-1]:
        x = layer(x)
    with torch.autocast(x.device.type, enabled=False):
        return net[-1](x.float())


@contextlib.contextmanager
def frozen(net: nn.Module):
    """Gradients flow through `net` to its inputs but not into its weights (e.g. the critic in
    the actor's loss: those weight gradients would only be thrown away, and cost a GEMM each)."""
    params = [p for p in net.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield net
    finally:
        for p in params:
            p.requires_grad_(True)


def adam(net: torch.nn.Module, lr: float, betas: tuple[float, float]) -> torch.optim.Adam:
    """Adam with the fused CPU kernel (one kernel per parameter instead of ~8 small ops; about
    7-20 % of a batch-256 DDPG update, bench/bench_optimizer.py). A checkpoint's saved param
    groups keep the implementation it was trained with on resume."""
    return torch.optim.Adam(net.parameters(), lr, betas=tuple(betas), fused=True)


ACTOR_OUTPUTS = ("tanh", "clip")


class Actor(nn.Module):
    """mu(s|g): tanh output scaled to the action bound (DDPG), or the linear output clipped to it
    ('clip': the deterministic action of a Gaussian policy such as PPO's)."""

    def __init__(self, input_dim: int, action_dim: int, max_action: float = 1.0, hidden=HIDDEN,
                 output: str = "tanh"):
        super().__init__()
        if output not in ACTOR_OUTPUTS:
            raise ValueError(f"actor output must be one of {ACTOR_OUTPUTS}, not {output!r}")
        self.net = mlp(input_dim, action_dim, hidden)
        self.max_action = max_action
        self.output = output

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = run_mlp(self.net, x)
        if self.output == "clip":
            return y.clamp(-self.max_action, self.max_action)
        return self.max_action * torch.tanh(y)


class StateActionMLP(nn.Module):
    """f(s|g, a) -> scalar, the shape shared by the critic and the discriminator."""

    def __init__(self, input_dim: int, action_dim: int, max_action: float = 1.0, hidden=HIDDEN):
        super().__init__()
        self.net = mlp(input_dim + action_dim, 1, hidden)
        self.max_action = max_action

    def forward(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return run_mlp(self.net, torch.cat([x, action / self.max_action], dim=-1)).squeeze(-1)


class Critic(StateActionMLP):
    """Q(s|g, a): linear output."""


class Discriminator(StateActionMLP):
    """D(s|g, a) as a logit; D = sigmoid(logit), applied in the losses for numerical stability."""
