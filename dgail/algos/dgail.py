"""DGAIL (Zuo et al.): a DDPG generator rewarded by a discriminator, with demonstrations in its replay.

Per cycle (an "episode" of Algorithm 1, batched over n_envs environments):
  collect n_envs exploration episodes with Gaussian noise into R_E;
  repeat `updates_per_cycle` times (N):
      sample B transitions from R_E and B from R_D (random sampling, 1:1; fresh each iteration,
          or, Algorithm 1's steps 11-13 read literally, one minibatch and its reward per cycle);
      N_d discriminator steps by eq. (12) (the generator's pairs: stored, (s, mu(s)), or
          mu at the demonstration states);
      one critic step by eqs. (13)-(15) on both halves, the reward computed now from the current
      D (eq. 15: r = D(s|g, mu(s|g)); or D(s|g, a_stored) as an option), never stored;
      one actor step by eq. (16) on the exploration half:
          -zeta1 Q(s, mu(s)) - zeta2 log D(s, mu(s)) + zeta3 ||mu(s) - mean_batch mu||^2;
  one soft target update (delta = 1 - polyak).
The environment's reward is never read: it is used only by the evaluation's success rate.

One learning iteration is written once, top to bottom in `DGAIL.learn`, its losses as the
functions below (and dgail.offpolicy's, dgail.discriminator's, dgail.success's): the eager path
runs them on the modules with autograd and torch.optim.Adam; `--compile` (dgail.fused) runs the
same functions on the same parameters inside one torch.compile graph.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import torch

from dgail.configs import check_probability
from dgail.data.imperfect import check_demo_handling
from dgail.data import Demos
from dgail.discriminator import Discriminator, DiscriminatorConfig
from dgail.errors import DgailError
from dgail.dgail_losses import actor_terms, dgail_reward, disc_generator_pairs
from dgail.offpolicy import Nets, split_batch
from dgail.replay import Draw
from dgail.success import (SUCCESS_INPUTS, SuccessClassifier, check_success_labels,
                           demo_success_labels, gap_scale, goal_gap, success_key)
from dgail.symmetry import check_rotation
from dgail.loop import LoopConfig, Trainer, mean_metrics

REWARD_ACTIONS = ("policy", "stored")
DISC_GEN_ACTIONS = ("stored", "policy", "demo-states")
IM_ROWS = ("all", "demos", "exploration")
MINIBATCH_PER = ("iteration", "cycle")
ACTION_MEANS = ("policy", "stored")


@dataclass(frozen=True)
class DGAILConfig:
    loop: LoopConfig = field(default_factory=LoopConfig)
    disc: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    zeta1: float = 1.0
    """Weight of -Q(s, mu(s)) in the actor loss (eq. 16)."""
    zeta2: float = 20.0
    """Weight of the IM loss -log D(s, mu(s))."""
    zeta3: float = 1.0
    """Weight of the action loss ||mu(s) - mean mu||^2."""
    updates_per_cycle: int = 120
    """N: learning iterations per cycle (the paper leaves it open; 120 learnt push faster than
    40 in our measurements, docs/RESULTS.md)."""
    disc_updates: int = 1
    """N_d: discriminator steps per learning iteration."""
    target_updates: str = "cycle"
    """Soft target updates: 'episode' = one after each episode's share of the N iterations
    (n_envs per cycle, as Algorithm 1 updates the targets after every episode), 'cycle' = one
    per cycle of n_envs parallel episodes (the HER baselines' schedule)."""
    batch_size: int = 256
    """Mini-batch from each buffer (paper: 256)."""
    demo_ratio: float = 1.0
    """Demonstration samples per exploration sample in the critic batch (paper: 1:1)."""
    noise_eps: float = 0.1
    """Gaussian exploration noise std, as a fraction of the action bound."""
    random_eps: float = 0.0
    """Probability of a uniformly random action (off: the paper uses Gaussian noise only)."""
    reward_action: str = "policy"
    """'policy': r = D(s, mu(s)) as eq. (15); 'stored': r = D(s, a) of the replayed pair."""
    disc_gen_action: str = "stored"
    """A reading of eq. (12) the paper leaves open: D's generator pairs are (s, a_stored), the
    replayed action with its exploration noise ('stored'), or (s, mu(s)) from the current actor,
    detached, the pair eqs. (15)-(16) feed D ('policy'), or the actor's detached action at the
    demonstration states, (s_demo, mu(s_demo)) ('demo-states': D then compares the policy's
    action with the expert's "in the current state", section 4.2's wording, and cannot tell the
    halves apart by their states)."""
    minibatch_per: str = "iteration"
    """Algorithm 1 samples its minibatch (step 11) and computes its reward by eq. (15) (step 12)
    before the loop of N learning iterations (step 13). 'iteration': a fresh minibatch and a
    reward from the current D and actor in every iteration (as the HER baselines sample);
    'cycle': the literal reading, one minibatch per cycle (Algorithm 1's episode) and its reward
    computed once from the D and actor of the cycle's start, then the N iterations' D, critic
    and actor steps all on it."""
    action_loss_mean: str = "policy"
    """Mean in the action loss: 'policy' (batch mean of mu(s)) or 'stored' (of replayed actions)."""
    actor_on_demos: bool = True
    """Apply the actor loss to the demonstration half too. Eq. (16) uses exploration pairs only
    (False); on demo states D can only tell the policy's action from the expert's, so the IM loss
    there is a direct imitation signal, and it learnt push faster (docs/RESULTS.md)."""
    im_rows: str = "all"
    """Rows of the actor batch the IM loss -log D(s, mu(s)) is averaged over: 'all' (those the
    actor loss uses), 'demos' (demonstration states only: there D can only judge the action) or
    'exploration'."""
    bc_weight: float = 0.0
    """Beyond the paper: weight of a behaviour-cloning loss ||mu(s) - a||^2 on the demonstration
    rows of the actor batch (needs actor_on_demos); 0 = off (the paper's eq. 16)."""
    bc_q_filter: bool = False
    """Apply the BC loss only where Q(s, a_demo) > Q(s, mu(s)) (Nair et al.)."""
    pretrain_steps: int = 0
    """Beyond the paper: behaviour-cloning steps (batch_size demo pairs each) on the actor before
    the first epoch, no env interaction; the targets then copy the actor. 0 = off."""
    demo_relabel: float = 0.0
    """Beyond the paper: probability that a sampled demonstration pair's goal is replaced by a
    goal achieved later in the same demonstration (expert relabelling, Ding et al. 2019). It
    applies to every use of the demonstration batch: D's expert pairs, the critic's demo rows,
    the IM/BC rows and pretraining. 0 = off."""
    gen_relabel: float = 0.0
    """Beyond the paper: the same 'future' relabelling for the generator's own transitions (in
    D's generator pairs and the critic's exploration rows; goalGAIL's HER for D), so D cannot
    tell the halves apart by their goals alone. 0 = off."""
    demo_rotate: str = "none"
    """Beyond the paper: turn each sampled demonstration pair about the vertical axis through
    its block, 'c4' by a random quarter turn, 'so2' by a random angle (dgail.symmetry); 'none'
    = as recorded."""
    demo_failures: str = "keep"
    """Beyond the paper: 'relabel' gives each demonstration that misses its goal its final
    achieved goal as the goal (dgail.data.imperfect: it shows how to reach that one); 'keep' =
    as recorded."""
    demo_idle: str = "keep"
    """Beyond the paper: 'skip' leaves the idle steps a demonstration takes before reaching its
    goal (no motion commanded, the gripper unchanged) out of every demonstration batch; 'keep'
    = every step."""
    demo_speed: str = "keep"
    """Beyond the paper: 'scale' or 'contract': demonstrations made faster than recorded
    (dgail.data.imperfect: full_speed, contract_time); 'keep' = as recorded."""
    success_reward: float = 0.0
    """Beyond the paper: weight lambda of a learned success bonus, r = r_D + lambda * C(s'|g),
    C a classifier of the demonstrations' next states by their recorded per-step success
    (dgail.success), so that reaching the goal sooner than the demonstrator pays. 0 = off."""
    success_inputs: str = "state"
    """What the success classifier C reads: 'state', the normalised s'|g; 'goals', only the gap
    ag(s') - g between the goal achieved after the step and the desired one (success is a
    predicate of the two, so C then holds off the demonstrations' states and on relabelled
    goals: with gen_relabel it pays the generator's relabelled rows too; dgail.success)."""
    self_demos: float = 0.0
    """Beyond the paper: a growing expert set. The share of each demonstration batch drawn
    from the generator's own episodes that the success classifier judges successful at their
    last step (C > 0.5 after the episode's last step), once there is one: they join D's expert
    side, the critic's demonstration rows and the BC and IM rows (Goal-SAGAIL's growing
    demonstration set, the classifier standing in for the task's success test); C itself
    learns from the file's rows only. Needs success_reward > 0. 0 = off."""
    self_demos_keep: int = 0
    """Draw the self-demonstrations from the newest N episodes judged successful only (a set
    that moves with the policy instead of growing with the run); 0 = all still in the replay."""
    num_demos: int | None = None
    """Use only the first N demonstration episodes (None: all)."""
    demos: str | None = None
    """Where the demonstrations came from (recorded for the record and for --resume)."""

    def __post_init__(self):
        if self.reward_action not in REWARD_ACTIONS:
            raise DgailError(f"reward_action must be one of {REWARD_ACTIONS}")
        if self.disc_gen_action not in DISC_GEN_ACTIONS:
            raise DgailError(f"disc_gen_action must be one of {DISC_GEN_ACTIONS}")
        if self.target_updates not in ("episode", "cycle"):
            raise DgailError("target_updates must be 'episode' or 'cycle'")
        if self.im_rows not in IM_ROWS:
            raise DgailError(f"im_rows must be one of {IM_ROWS}")
        if self.action_loss_mean not in ACTION_MEANS:
            raise DgailError(f"action_loss_mean must be one of {ACTION_MEANS}")
        if self.minibatch_per not in MINIBATCH_PER:
            raise DgailError(f"minibatch_per must be one of {MINIBATCH_PER}, "
                             f"not {self.minibatch_per!r}")
        check_probability("random_eps", self.random_eps)
        for name in ("zeta1", "zeta2", "zeta3", "demo_ratio", "noise_eps", "bc_weight",
                     "success_reward"):
            if getattr(self, name) < 0:
                raise DgailError(f"{name} must be >= 0, not {getattr(self, name)}")
        if self.updates_per_cycle < 1 or self.disc_updates < 0 or self.batch_size < 1:
            raise DgailError("updates_per_cycle and batch_size must be >= 1, disc_updates >= 0")
        if self.pretrain_steps < 0:
            raise DgailError(f"pretrain_steps must be >= 0, not {self.pretrain_steps}")
        if not 0.0 <= self.self_demos < 1.0:
            raise DgailError(f"self_demos is a share of the demonstration batch, in [0, 1), "
                             f"not {self.self_demos}")
        if self.self_demos_keep < 0:
            raise DgailError(f"self_demos_keep is a number of episodes, >= 0 (0: all), not "
                             f"{self.self_demos_keep}")
        if self.success_inputs not in SUCCESS_INPUTS:
            raise DgailError(f"success_inputs must be one of {SUCCESS_INPUTS}, "
                             f"not {self.success_inputs!r}")
        check_probability("demo_relabel", self.demo_relabel)
        check_probability("gen_relabel", self.gen_relabel)
        check_rotation(self.demo_rotate)
        check_demo_handling(self.demo_failures, self.demo_idle, self.demo_speed)
        if self.success_reward > 0 and self.demo_relabel > 0:
            raise DgailError("success_reward learns from the demonstrations' recorded success, "
                             "which a relabelled goal does not have: set demo_relabel to 0")

    def resolved(self) -> "DGAILConfig":
        """Fill the TD-target clip from the reward's range (the env's [-1/(1-g), 0] would be wrong);
        check what one field needs of another (here, where the options are all set, whatever
        order they were set in)."""
        if self.self_demos > 0 and self.success_reward <= 0:
            raise DgailError("self_demos judges the generator's episodes with the success "
                             "classifier: it needs success_reward > 0")
        if self.self_demos_keep and not self.self_demos:
            raise DgailError("self_demos_keep bounds the self-demonstrations: it needs "
                             "self_demos > 0")
        ddpg = self.loop.ddpg
        if ddpg.target_clip is None:
            lo, hi = self.disc.return_range(ddpg.gamma)
            hi += self.success_reward / (1.0 - ddpg.gamma)  # the bonus's share of the return
            ddpg = replace(ddpg, target_clip=(lo, hi))
        return replace(self, loop=replace(self.loop, ddpg=ddpg))


# ---------------------------------------------------------------- the losses' settings
# The losses themselves are in dgail.dgail_losses, written once for DGAIL.learn (the modules)
# and dgail.fused (one compiled graph); they read these plain values (DGAIL.settings).
def loss_settings(config: DGAILConfig, max_action: float) -> dict:
    """The values the losses read, from the config (one dict: the compiled graph is specialised
    on them)."""
    ddpg, disc = config.loop.ddpg, config.disc
    lo, hi = ddpg.resolved_target_clip()
    return {
        "max_action": float(max_action), "dtype": ddpg.matmul_dtype, "gamma": float(ddpg.gamma),
        "lo": float(lo), "hi": float(hi), "disc_updates": int(config.disc_updates),
        "disc_gen_action": config.disc_gen_action, "disc_sees": disc.sees,
        "pu_prior": float(disc.pu_prior), "reward_action": config.reward_action,
        "reward_form": disc.reward_form, "reward_clip": float(disc.reward_clip),
        "log_eps": float(disc.log_eps), "success_reward": float(config.success_reward),
        "success_key": success_key(config.success_inputs),
        "actor_on_demos": bool(config.actor_on_demos), "zeta1": float(config.zeta1),
        "zeta2": float(config.zeta2), "zeta3": float(config.zeta3), "im_rows": config.im_rows,
        "action_loss_mean": config.action_loss_mean, "bc_weight": float(config.bc_weight),
        "bc_q_filter": bool(config.bc_q_filter)}


class DGAIL(Trainer):
    method = "dgail"

    def __init__(self, config: DGAILConfig, run, demos: Demos):
        super().__init__(config, run)
        self.use_demos(demos, config.num_demos)
        self.disc = Discriminator(self.spec, config.disc, seed=self.loop.seed,
                                  device=self.agent.device)
        self.demo_batch = max(1, int(round(config.batch_size * config.demo_ratio)))
        self.demo_rows = self.demo_batch  # the demonstration rows of the batch `learn` is on
        if config.bc_weight > 0 and not config.actor_on_demos:
            raise DgailError("bc_weight needs the actor loss on demonstration rows "
                             "(actor_on_demos)")
        self.settings = loss_settings(config, self.spec.max_action)
        self.actor_terms = actor_terms(self.settings, demo_rows=lambda: self.demo_rows)
        self.success = None
        if config.success_reward > 0:
            check_success_labels(self.demo_is_success, demos.path, len(self.demo_buffer))
            self.success = SuccessClassifier(self.spec, seed=self.loop.seed,
                                             device=self.agent.device,
                                             inputs=config.success_inputs)
        self.gap_scale = None
        """The goal gaps' scale where C reads them (dgail.success.gap_scale, from the
        demonstrations learnt from)."""
        if self.success is not None and config.success_inputs == "goals":
            data, n = self.demo_buffer.data, len(self.demo_buffer)
            self.gap_scale = gap_scale(data["achieved_goal"][:n, 1:],
                                       data["desired_goal"][:n, :-1])
        self.self_demo_ids: list[int] = []
        """The generator's episodes (numbered from 0 as collected) judged successful, those
        still in the replay drawn as demonstrations (self_demos)."""
        self.self_rows = 0 if config.self_demos == 0 else \
            min(self.demo_batch - 1, max(1, round(config.self_demos * self.demo_batch)))
        self.compiled = None
        if self.loop.ddpg.compile_updates:
            from dgail.fused import CompiledDGAIL

            self.compiled = CompiledDGAIL(self)

    @property
    def nets(self) -> Nets:
        """The networks as the losses take them: the modules (D and C without weight
        gradients: the losses other than their own read them so)."""
        return self.agent.nets._replace(
            disc=self.disc.frozen_logits,
            success=self.success.logits if self.success is not None else None)

    # ------------------------------------------------------------------ one cycle
    def cycle(self) -> dict[str, float]:
        """Collect n_envs exploration episodes into R_E, then N learning iterations (a soft
        target update after each episode's share of them, or once at the end)."""
        cfg = self.config
        episodes = self.collect(cfg.noise_eps, cfg.random_eps)
        self.agent.update_normalizers(episodes["observation"], episodes["desired_goal"])
        if self.self_rows:
            self.judge(episodes)
        k = self.loop.n_envs if cfg.target_updates == "episode" else 1
        soft_after = {round((j + 1) * cfg.updates_per_cycle / k) - 1 for j in range(k)}
        metrics = []
        if cfg.minibatch_per == "cycle":  # Algorithm 1, steps 11-13: one minibatch, one reward
            gen, demo = self.sample_batches(1)[0]
            reward = self.reward_of(self.joined(gen, demo))
            batches = [(gen, demo)] * cfg.updates_per_cycle
        else:
            reward, batches = None, self.sample_batches(cfg.updates_per_cycle)
        for it, (gen, demo) in enumerate(batches):
            metrics.append(self.learn(gen, demo, reward))
            if it in soft_after:
                self.agent.soft_update()
        out = mean_metrics(metrics, "train/")
        if self.self_rows:
            out["train/self_demos"] = float(len(self.self_demo_ids))
        return out

    # ------------------------------------------------------------------ a growing expert set
    def judge(self, episodes: dict) -> None:
        """Number the just-collected episodes whose last step the success classifier calls a
        success among the self-demonstrations (self_demos)."""
        ag, goal = episodes["achieved_goal"][:, -1], episodes["desired_goal"][:, -2]
        if self.gap_scale is not None:
            x = torch.as_tensor(goal_gap(ag, goal, self.gap_scale), device=self.agent.device)
        else:
            x = self.agent.preprocess(episodes["observation"][:, -1], goal)
        with self.agent.autocast():
            won = self.success.prob(x).cpu().numpy() > 0.5
        first = self.episodes - len(won)
        self.self_demo_ids.extend(int(first + i) for i in np.flatnonzero(won))

    def self_demo_positions(self) -> np.ndarray:
        """The replay rows of the self-demonstrations still in the replay (the oldest leave it
        as the ring buffer overwrites them, and the list with them), the newest
        self_demos_keep of them where that is set."""
        oldest = self.replay.total_stored - len(self.replay)
        self.self_demo_ids = [i for i in self.self_demo_ids if i >= oldest]
        if self.config.self_demos_keep:  # the newest ones only
            self.self_demo_ids = self.self_demo_ids[-self.config.self_demos_keep:]
        return np.asarray(self.self_demo_ids, np.int64) % self.replay.capacity

    def sample_batches(self, n: int) -> list[tuple[dict, dict]]:
        """n pairs (B exploration pairs, B * demo_ratio demonstration pairs), drawn in the order
        n one-pair samples would draw them, gathered and preprocessed in one call per buffer."""
        cfg = self.config
        positions = self.self_demo_positions() if self.self_rows else np.zeros(0, np.int64)
        if len(positions):
            gen_draws, demo_draws, own_draws = self.draw_with_own(n, positions)
        else:
            gen_draws, demo_draws = self.draw_pairs(n, cfg.batch_size, cfg.gen_relabel,
                                                    self.demo_batch, cfg.demo_relabel)
        gen_gathered = self.replay.gather(gen_draws)
        gen = self.agent.to_batch(gen_gathered)
        if len(positions):  # per pair: the file's rows, then the generator's judged ones
            gathered = self.turned(_interleave(self.demo_buffer.gather(demo_draws),
                                               self.replay.gather(own_draws), n))
        else:
            gathered = self.gather_demos(demo_draws)
        demo = self.agent.to_batch(gathered)
        if self.success is not None:  # the recorded success after each drawn step
            ep, t = gathered["episode_index"], gathered["t"]
            own = np.arange(len(ep)) % self.demo_batch >= \
                self.demo_batch - (self.self_rows if len(positions) else 0)
            labels = demo_success_labels(self.demo_is_success, np.where(own, 0, ep), t)
            if self.self_rows:  # the generator's own rows have no recorded label: weight 0
                labels = np.where(own, 0.0, labels).astype(np.float32)
                demo["success_weight"] = torch.as_tensor((~own).astype(np.float32),
                                                         device=self.agent.device)
            demo["success"] = torch.as_tensor(labels, device=self.agent.device)
        if self.gap_scale is not None:  # C's input: each row's goal gap (relabelled goals too)
            for batch, rows in ((gen, gen_gathered), (demo, gathered)):
                batch["goal_gap"] = torch.as_tensor(
                    goal_gap(rows["ag_next"], rows["goal"], self.gap_scale),
                    device=self.agent.device)
        gen, demo = split_batch(gen, n), split_batch(demo, n)
        return list(zip(gen, demo))

    def draw_with_own(self, n: int, positions: np.ndarray) -> tuple[list, list, list]:
        """draw_pairs with each demonstration batch's last self_rows rows drawn from the
        self-demonstrations' replay rows (uniform episode, uniform step, no relabelling)."""
        cfg, horizon, rows = self.config, self.replay.horizon, self.self_rows

        def own() -> Draw:
            ep = positions[self.rng.integers(0, len(positions), size=rows)]
            t = self.rng.integers(0, horizon, size=rows)
            return Draw(ep, t, np.zeros(rows, bool), t + 1)

        return self.draw_pairs(n, cfg.batch_size, cfg.gen_relabel, self.demo_batch - rows,
                               cfg.demo_relabel, extra=own)

    @staticmethod
    def joined(gen: dict, demo: dict) -> dict:
        """The critic's batch: the exploration rows, then the demonstration rows (and their
        goal gaps where the success classifier reads them)."""
        keys = ("x", "x_next", "action") + (("goal_gap",) if "goal_gap" in gen else ())
        return {k: torch.cat([gen[k], demo[k]]) for k in keys}

    def reward_of(self, batch: dict, pi: torch.Tensor | None = None) -> torch.Tensor:
        """Eq. (15): r = D(s|g, mu(s|g)) from the current D and actor (`pi`: mu(s) if already
        computed), or D(s|g, a_stored) of the replayed pair."""
        with torch.no_grad(), self.agent.autocast():
            if self.config.reward_action != "stored":
                pi = self.agent.actor(batch["x"]) if pi is None else pi.detach()
            return dgail_reward(self.nets, self.settings, batch, pi)

    def learn(self, gen: dict, demo: dict, reward: torch.Tensor | None = None
              ) -> dict[str, float]:
        """One learning iteration on B exploration pairs `gen` and B demonstration pairs `demo`;
        `reward` (the critic's rows, exploration then demonstration) fixed by the caller, or
        None: computed from the D this iteration has just updated."""
        self.demo_rows = len(demo["x"])
        if self.compiled is not None:  # the same losses in one compiled graph (dgail.fused)
            return self.compiled.learn(gen, demo, reward)
        cfg, agent, nets = self.config, self.agent, self.nets
        # 1. the discriminator, eq. (12): N_d steps, demonstrations towards 1, the generator's
        #    pairs towards 0
        metrics = {}
        gen_x, gen_action = gen["x"], gen["action"]
        if cfg.disc_updates:
            with agent.autocast():
                gen_x, gen_action = disc_generator_pairs(nets, self.settings, gen, demo)
        for _ in range(cfg.disc_updates):
            metrics = self.disc.update(demo["x"], demo["action"], gen_x, gen_action,
                                       agent.autocast(), self.rng)
        if self.success is not None:
            metrics.update(self.success.update(demo[self.settings["success_key"]],
                                               demo["success"], agent.autocast(),
                                               demo.get("success_weight")))
        batch = self.joined(gen, demo)
        # 2. the critic, eqs. (13)-(15), on both halves: r = D(s|g, mu(s|g)) from the current
        #    D, never stored (or D(s|g, a) of the replayed pair)
        pi = agent.policy_actions(batch)
        if reward is None:
            reward = self.reward_of(batch, pi)
        metrics.update(agent.critic_step(batch, reward))
        # 3. the actor, eq. (16): -zeta1 Q(s, mu(s)) - zeta2 log D(s, mu(s)) + zeta3 ||mu(s) -
        #    mean mu||^2 (+ the BC term), on the exploration half (or both halves)
        rows = None if cfg.actor_on_demos else slice(0, len(gen["x"]))
        metrics.update(agent.actor_step(batch, pi, self.actor_terms, cfg.zeta1, rows,
                                        nets=nets))
        return metrics

    # ------------------------------------------------------------------ before the first epoch
    def pretrain(self, callbacks):
        steps = self.config.pretrain_steps
        if steps == 0:
            return {}
        losses = []
        for step in range(1, steps + 1):
            self.governor.poll()
            demo = self.agent.to_batch(self.gather_demos(self.demo_buffer.draw(
                self.config.batch_size, self.rng, self.config.demo_relabel)))
            losses.append(self.agent.bc_step(demo))
            if step % 250 == 0 or step == steps:
                callbacks.on_pretrain(step, steps)
        self.agent.sync_targets()
        tail = torch.stack(losses[-100:]).mean().item()
        return {"pretrain/steps": float(steps), "pretrain/bc_loss": tail}

    # ------------------------------------------------------------------ checkpoint extras
    def extra_state(self):
        modules, optimizers = {"discriminator": self.disc.net}, {"discriminator": self.disc.opt}
        if self.success is not None:
            modules["success"], optimizers["success"] = self.success.net, self.success.opt
        return modules, optimizers, ({"self_demos": list(self.self_demo_ids)}
                                     if self.self_rows else {})

    def restore_extra(self, doc: dict) -> None:
        self.self_demo_ids = [int(i) for i in (doc.get("extra") or {}).get("self_demos", [])]


def _interleave(first: dict, second: dict, n: int) -> dict:
    """Two gathered batches of n blocks each as one: block i of `first`, then block i of
    `second` (the keys both have)."""
    out = {}
    for key in first.keys() & second.keys():
        a, b = np.asarray(first[key]), np.asarray(second[key])
        a, b = a.reshape(n, -1, *a.shape[1:]), b.reshape(n, -1, *b.shape[1:])
        out[key] = np.concatenate([a, b], axis=1).reshape(-1, *a.shape[2:])
    return out
