"""DDPG + HER with the environment's sparse reward (Andrychowicz et al., 2017).

This is both the `ddpg-her` baseline and the recipe behind the shipped experts.
Per cycle: `rollouts_per_cycle` x `n_envs` exploration episodes, then `updates_per_cycle` DDPG
updates on HER-relabelled batches, then one soft target update.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dgail.configs import check_probability
from dgail.envs import RewardFn
from dgail.errors import DgailError
from dgail.offpolicy import action_l2_term, split_batch
from dgail.replay import her_future_probability, sample_transitions
from dgail.loop import LoopConfig, Trainer, mean_metrics


@dataclass(frozen=True)
class HERConfig:
    loop: LoopConfig = field(default_factory=LoopConfig)
    rollouts_per_cycle: int = 2
    updates_per_cycle: int = 40
    batch_size: int = 1024
    her_k: int = 4
    """Relabelled goals per real goal ('future' strategy): a sample is relabelled w.p. k/(k+1)."""
    noise_eps: float = 0.2
    random_eps: float = 0.3
    action_l2: float = 1.0

    def __post_init__(self):
        check_her_config(self)


def check_her_config(config: "HERConfig") -> None:
    for name in ("rollouts_per_cycle", "updates_per_cycle", "batch_size"):
        if getattr(config, name) < 1:
            raise DgailError(f"{name} must be >= 1, not {getattr(config, name)}")
    for name in ("her_k", "noise_eps", "action_l2"):
        if getattr(config, name) < 0:
            raise DgailError(f"{name} must be >= 0, not {getattr(config, name)}")
    check_probability("random_eps", config.random_eps)


class DDPGHER(Trainer):
    method = "ddpg-her"

    def __init__(self, config: HERConfig, run):
        super().__init__(config, run)
        self.compute_reward = RewardFn(self.loop.task)
        self.future_p = her_future_probability(config.her_k)
        self.actor_terms = ([action_l2_term(config.action_l2, self.spec.max_action)]
                            if config.action_l2 else [])
        self.update = lambda batch: self.agent.update(batch, actor_terms=self.actor_terms)
        if self.loop.ddpg.compile_updates:  # the same losses in one compiled graph (dgail.fused)
            from dgail.fused import CompiledDDPG

            compiled = CompiledDDPG(self.agent)
            self.update = lambda batch: compiled.update(batch, self.actor_terms)

    def cycle(self) -> dict[str, float]:
        cfg = self.config
        for _ in range(cfg.rollouts_per_cycle):
            episodes = self.collect(cfg.noise_eps, cfg.random_eps)
            self._update_normalizers(episodes)
        n = cfg.updates_per_cycle
        metrics = [self.update(batch)
                   for batch in split_batch(self.agent.to_batch(self.sample_batch(n)), n)]
        self.agent.soft_update()
        return mean_metrics(metrics, "train/")

    def sample_batch(self, n: int = 1) -> dict[str, np.ndarray]:
        """n HER-relabelled batches with the env's reward recomputed, one after another in each
        array (DDPGfD adds demos), drawn in the order n calls for one batch would draw them."""
        cfg = self.config
        draws = [self.replay.draw(cfg.batch_size, self.rng, self.future_p) for _ in range(n)]
        return self.replay.gather(draws, self.compute_reward)

    def _update_normalizers(self, episodes) -> None:
        """Statistics over the new episodes' transitions with HER goals, as the baselines do."""
        n = episodes["action"].shape[0] * episodes["action"].shape[1]
        sample = sample_transitions(episodes, episodes["action"].shape[0], n, self.rng,
                                    self.future_p)
        self.agent.update_normalizers(sample["obs"], sample["goal"])
