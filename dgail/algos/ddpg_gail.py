"""DDPG-GAIL: GAIL with a DDPG generator and nothing else (the paper's unstable baseline).

The DGAIL trainer with its two additions switched off: the discriminator's reward, random replay
of both buffers 1:1 for the critic, and the actor loss -Q(s, mu(s)) on exploration pairs only
(zeta2 = zeta3 = 0: no IM loss, no action loss, no demonstrations in the actor loss).
"""

from __future__ import annotations

from dataclasses import replace

from dgail.algos.dgail import DGAIL, DGAILConfig
from dgail.errors import DgailError


def ddpg_gail_config(config: DGAILConfig) -> DGAILConfig:
    """`config` with what makes DGAIL more than DDPG-GAIL removed."""
    return replace(config, zeta2=0.0, zeta3=0.0, actor_on_demos=False, bc_weight=0.0,
                   im_rows="all")


class DDPGGAIL(DGAIL):
    method = "ddpg-gail"

    def __init__(self, config: DGAILConfig, run, demos):
        if config.zeta2 != 0 or config.zeta3 != 0 or config.actor_on_demos or config.bc_weight:
            raise DgailError("ddpg-gail has zeta2 = zeta3 = 0 and no demonstrations in the actor "
                             "loss; build its config with ddpg_gail_config()")
        super().__init__(config, run, demos)
