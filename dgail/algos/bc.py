"""Behaviour cloning: the DDPG actor fitted to the demonstrated actions, nothing else.

The same actor (3x256, tanh), input normaliser, epoch loop, evaluation, checkpoints and run
directory as every other method, but no environment interaction except the evaluation: an epoch
is `cycles_per_epoch` x `updates_per_cycle` Adam steps on mean ||mu(s|g) - a||^2 over
`batch_size` demonstration pairs (the defaults, 10 x 120, make as many actor updates as a DGAIL
epoch). With `demo_relabel` > 0 a sampled pair's goal is, with that probability, replaced by the
goal achieved at a later step of the same demonstration (expert relabelling, Ding et al. 2019:
a demonstration that moves the block through x is also a demonstration for the goal x).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from dgail.configs import check_probability
from dgail.data import Demos
from dgail.errors import DgailError
from dgail.loop import LoopConfig, Trainer
from dgail.offpolicy import split_batch
from dgail.data.imperfect import check_demo_handling
from dgail.symmetry import check_rotation


@dataclass(frozen=True)
class BCConfig:
    loop: LoopConfig = field(default_factory=LoopConfig)
    updates_per_cycle: int = 120
    """Gradient steps per cycle (an epoch has loop.cycles_per_epoch cycles)."""
    batch_size: int = 256
    """Demonstration pairs per gradient step."""
    demo_relabel: float = 0.0
    """Probability that a sampled pair's goal is replaced by a goal achieved later in the same
    demonstration (expert relabelling); 0 = the recorded goals only."""
    demo_rotate: str = "none"
    """Beyond the paper: turn each sampled demonstration pair about the vertical axis through
    its block, 'c4' by a random quarter turn, 'so2' by a random angle (dgail.symmetry); 'none'
    = as recorded."""
    demo_failures: str = "keep"
    """'relabel': each demonstration that misses its goal gets the goal it reached
    (dgail.data.imperfect); 'keep' = as recorded."""
    demo_idle: str = "keep"
    """'skip': no idle step taken before a demonstration reaches its goal is sampled."""
    demo_speed: str = "keep"
    """'scale' or 'contract': demonstrations made faster than recorded (dgail.data.imperfect:
    full_speed, contract_time); 'keep' = as recorded."""
    num_demos: int | None = None
    """Use only the first N demonstration episodes (None: all)."""
    demos: str | None = None

    def __post_init__(self):
        if self.updates_per_cycle < 1 or self.batch_size < 1:
            raise DgailError("updates_per_cycle and batch_size must be >= 1")
        check_probability("demo_relabel", self.demo_relabel)
        check_rotation(self.demo_rotate)
        check_demo_handling(self.demo_failures, self.demo_idle, self.demo_speed)


class BC(Trainer):
    method = "bc"
    uses_replay = False
    """BC keeps no exploration replay: it never acts in the environment while learning."""

    def __init__(self, config: BCConfig, run, demos: Demos):
        super().__init__(config, run)
        self.use_demos(demos, config.num_demos)

    def cycle(self) -> dict[str, float]:
        cfg = self.config
        n = cfg.updates_per_cycle
        draws = [self.demo_buffer.draw(cfg.batch_size, self.rng, cfg.demo_relabel)
                 for _ in range(n)]
        batches = split_batch(self.agent.to_batch(self.gather_demos(draws)), n)
        losses = [self.agent.bc_step(batch) for batch in batches]
        return {"train/loss/bc": torch.stack(losses).mean().item()}
