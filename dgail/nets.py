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
    if x.device.type not in ("cpu", "cuda") or not torch.is_autocast_enabled(x.device.type):
        return net[-1](x)  # (the 'meta' device of the device checks has no autocast)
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
    fused = next(net.parameters()).device.type in ("cpu", "cuda")  # not on the checks' 'meta'
    return torch.optim.Adam(net.parameters(), lr, betas=tuple(betas), fused=fused)


def flush_denormals() -> None:
    """Compute float32 values below 1.2e-38 as zero (FTZ/DAZ) on this thread, and in the
    threads it starts later (torch's OpenMP pool inherits it if this runs before the first
    parallel op, so the CLI calls it at start).

    Adam's running moments of weights whose gradient stays ~0 (units a ReLU switched off) decay
    geometrically into the subnormal range and stay there for thousands of steps: in a
    DDPG+HER checkpoint at 10 000 episodes a fifth of all optimiser entries were subnormal, and
    every operation on one costs ~100 cycles, so the critic's Adam step ran 24x slower than on
    normal numbers (bench/profile_update.py --checkpoint). Flushing them changes no parameter:
    such a moment moves a weight by < 1e-30."""
    torch.set_flush_denormal(True)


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
        if self.max_action != 1.0:  # Fetch's bound is 1: skip a no-op pass over the actions
            action = action / self.max_action
        return run_mlp(self.net, torch.cat([x, action], dim=-1)).squeeze(-1)


class Critic(StateActionMLP):
    """Q(s|g, a): linear output."""


class Discriminator(StateActionMLP):
    """D(s|g, a) as a logit; D = sigmoid(logit), applied in the losses for numerical stability."""
