"""DDPGfD (Vecerik et al., 2017) as the DGAIL paper runs it: DDPG + HER over an exploration buffer
and a demonstration buffer sampled at a fixed ratio, with the environment's sparse reward.

It is DDPG+HER (`ddpg_her.DDPGHER`) plus a second, never-overwritten buffer of demonstrations:
each update draws `batch_size` HER-relabelled transitions from the exploration buffer and
`demo_ratio * batch_size` HER-relabelled transitions from the demonstrations. Optionally the
behaviour-cloning loss with the Q-filter of Nair et al. (2018) is added to the actor loss on the
demonstration rows: bc_weight * mean_demo ||mu(s) - a||^2 * [Q(s, a) > Q(s, mu(s))].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dgail.algos.ddpg_her import DDPGHER, HERConfig, check_her_config
from dgail.configs import check_probability
from dgail.data import Demos
from dgail.errors import DgailError
from dgail.offpolicy import bc_term
from dgail.data.imperfect import check_demo_handling
from dgail.symmetry import check_rotation


@dataclass(frozen=True)
class DDPGfDConfig(HERConfig):
    demo_ratio: float = 1.0
    """Demonstration transitions per exploration transition in each batch (paper: 1:1)."""
    bc_weight: float = 0.0
    """Weight of the behaviour-cloning loss on demonstration rows (Nair et al.); 0 = off."""
    q_filter: bool = True
    """Apply the BC loss only where the critic prefers the demonstrated action."""
    demo_relabel: float | None = None
    """Probability that a demonstration transition's goal is replaced by a goal achieved later in
    the same demonstration (expert relabelling; its reward is recomputed). None: HER's own
    probability her_k / (her_k + 1), as for the exploration buffer."""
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
    demos: str | None = None

    def __post_init__(self):
        check_her_config(self)
        if self.demo_ratio <= 0:
            raise DgailError(f"demo_ratio must be > 0, not {self.demo_ratio}")
        if self.bc_weight < 0:
            raise DgailError(f"bc_weight must be >= 0, not {self.bc_weight}")
        if self.demo_relabel is not None:
            check_probability("demo_relabel", self.demo_relabel)
        check_rotation(self.demo_rotate)
        check_demo_handling(self.demo_failures, self.demo_idle, self.demo_speed)


class DDPGfD(DDPGHER):
    method = "ddpgfd"

    def __init__(self, config: DDPGfDConfig, run, demos: Demos):
        super().__init__(config, run)
        self.use_demos(demos, config.num_demos)
        self.demo_batch = max(1, int(round(config.batch_size * config.demo_ratio)))
        if config.bc_weight > 0:
            self.actor_terms = [*self.actor_terms, bc_term(config.bc_weight, config.q_filter,
                                                           demo_rows=lambda: self.demo_batch)]

    def sample_batch(self, n: int = 1) -> dict[str, np.ndarray]:
        """n batches, each batch_size exploration rows then demo_batch demonstration rows."""
        cfg = self.config
        relabel = self.future_p if cfg.demo_relabel is None else cfg.demo_relabel
        gen_draws, demo_draws = self.draw_pairs(n, cfg.batch_size, self.future_p,
                                                self.demo_batch, relabel)
        gen = self.replay.gather(gen_draws, self.compute_reward)
        demo = self.gather_demos(demo_draws, self.compute_reward)
        gen["is_demo"] = np.zeros(n * cfg.batch_size, np.float32)
        demo["is_demo"] = np.ones(n * self.demo_batch, np.float32)
        keys = ("obs", "obs_next", "ag_next", "goal", "action", "reward", "is_demo")
        return {k: np.concatenate([gen[k].reshape(n, cfg.batch_size, -1),
                                   demo[k].reshape(n, self.demo_batch, -1)], axis=1)
                .reshape(n * (cfg.batch_size + self.demo_batch), *gen[k].shape[1:])
                for k in keys}
