"""The one DDPG core that every off-policy method here composes.

A method plugs in two things:
- a *reward source*: `reward_fn(agent, batch, pi) -> rewards (B,)` evaluated when a batch is
  sampled, pi = mu(s) of the batch (the env's sparse reward after HER relabelling, or a
  discriminator's output), and
- *extra actor-loss terms*: `term(nets, batch, pi_action) -> (loss, metrics)` added to -zeta1*Q
  (an action L2 penalty, DGAIL's IM loss and action loss, a behaviour-cloning loss, ...).

The losses are written once, as functions of the networks given as callables (`Nets`):
`td_target`, `critic_loss`, `actor_loss` and the terms. `DDPG.critic_step` and `actor_step` run
them on the modules with autograd and torch.optim.Adam (the eager reference); `dgail.fused`
runs the same functions on the same parameters inside one `torch.compile` graph (`--compile`).
"""

from __future__ import annotations

import contextlib
import copy
from dataclasses import dataclass
from typing import Callable, NamedTuple, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from dgail.envs import TaskSpec
from dgail.errors import DgailError
from dgail.nets import HIDDEN, Actor, Critic, adam, frozen
from dgail.normalizer import INPUT_FRAMES, InputPipeline, Normalizer

Batch = dict[str, torch.Tensor]
RewardFn = Callable[["DDPG", Batch, torch.Tensor], torch.Tensor]
Metrics = dict[str, "torch.Tensor | float"]
"""An update's metrics: detached 0-dim tensors on the agent's device (or floats), read on the
host once per cycle (loop.mean_metrics), so that an update never waits for a GPU."""
ActorTerm = Callable[["Nets", Batch, torch.Tensor], tuple[torch.Tensor, Metrics]]


class Nets(NamedTuple):
    """The networks a loss reads, as callables: the modules themselves (the eager path), or
    dgail.fused's functions of the same parameter tensors (one compiled graph). actor(x) ->
    mu(s|g); critic(x, a) and critic_target(x, a) -> Q; disc(x, a) -> D's logit, success(x) ->
    the success classifier's logit (DGAIL's; None elsewhere)."""

    actor: Callable
    critic: Callable
    actor_target: Callable
    critic_target: Callable
    disc: Callable | None = None
    success: Callable | None = None


# ---------------------------------------------------------------- the losses, written once
def td_target(nets: Nets, x_next: torch.Tensor, reward: torch.Tensor, gamma: float,
              lo: float, hi: float) -> torch.Tensor:
    """Eq. (13)'s target r + gamma Q'(s', mu'(s')), clipped to the return's range [lo, hi]
    (called without gradient)."""
    q_next = nets.critic_target(x_next, nets.actor_target(x_next))
    return (reward + gamma * q_next).clamp(lo, hi)


def critic_loss(nets: Nets, x: torch.Tensor, action: torch.Tensor,
                target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(mean (Q(s, a) - target)^2, Q(s, a) detached)."""
    q = nets.critic(x, action)
    return F.mse_loss(q, target), q.detach()


def critic_metrics(loss: torch.Tensor, q: torch.Tensor, reward: torch.Tensor) -> Metrics:
    return {"loss/critic": loss, "q/mean": q.mean(), "reward/mean": reward.mean()}


def actor_loss(nets: Nets, batch: Batch, pi: torch.Tensor, terms: Sequence[ActorTerm] = (),
               q_weight: float = 1.0) -> tuple[torch.Tensor, Metrics]:
    """-q_weight * mean Q(s, mu(s)) plus each term's loss, over the rows of `batch` (pi =
    mu(s) of them); (loss, the terms' metrics)."""
    loss = -q_weight * nets.critic(batch["x"], pi).mean()
    metrics = {}
    for term in terms:
        value, term_metrics = term(nets, batch, pi)
        loss = loss + value
        metrics.update(term_metrics)
    return loss, metrics


@dataclass(frozen=True)
class DDPGConfig:
    """DDPG hyperparameters (defaults: the HER baselines / the DGAIL paper where they agree)."""

    gamma: float = 0.98
    """Discount factor."""
    lr_actor: float = 1e-3
    lr_critic: float = 1e-3
    adam_betas: tuple[float, float] = (0.9, 0.999)
    polyak: float = 0.95
    """Soft target update: target <- polyak * target + (1 - polyak) * main (delta = 1 - polyak)."""
    hidden: tuple[int, ...] = HIDDEN
    clip_obs: float = 200.0
    """Raw observations and goals are clipped to +-clip_obs before normalising."""
    norm_clip: float = 5.0
    """Normalised inputs are clipped to +-norm_clip std (the HER baselines' 5, kept here for the
    expert recipes; `dgail train` uses 10: on pick-and-place 5 hides block heights above ~0.35 m
    over the table while goals reach 0.45 m, docs/RESULTS.md section 2.2.7)."""
    norm_eps: float = 0.01
    input_frame: str = "absolute"
    """'absolute': s|g as the env gives them; 'relative': translation-invariant inputs, the goal
    as an offset from the object and no absolute positions (normalizer.to_frame)."""
    matmul_dtype: str = "float32"
    """'bfloat16' runs the updates' hidden layers under CPU autocast (fast on CPUs with AMX);
    weights, optimiser state, outputs and losses stay float32. Acting is always float32."""
    compile_updates: bool = False
    """Run each learning iteration as one `torch.compile` graph (dgail.fused; ~40-90 s of
    compilation when training starts). Off: the eager reference code."""
    target_clip: tuple[float, float] | None = None
    """Clip TD targets to this range; None derives it: [-1/(1-gamma), 0] for the env's sparse reward."""

    def __post_init__(self):
        if self.input_frame not in INPUT_FRAMES:
            raise DgailError(f"input_frame must be one of {INPUT_FRAMES}, not {self.input_frame!r}")
        if self.matmul_dtype not in ("float32", "bfloat16"):
            raise DgailError(f"matmul_dtype must be 'float32' or 'bfloat16', not {self.matmul_dtype!r}")
        if not 0.0 <= self.gamma < 1.0:
            raise DgailError(f"gamma must be in [0, 1), not {self.gamma}")
        if not 0.0 <= self.polyak <= 1.0:
            raise DgailError(f"polyak must be in [0, 1], not {self.polyak}")
        for name in ("lr_actor", "lr_critic"):  # 0 freezes a network (a fork may want that)
            if getattr(self, name) < 0:
                raise DgailError(f"{name} must be >= 0, not {getattr(self, name)}")
        for name in ("norm_clip", "clip_obs"):
            if getattr(self, name) <= 0:
                raise DgailError(f"{name} must be > 0, not {getattr(self, name)}")

    def resolved_target_clip(self) -> tuple[float, float]:
        return self.target_clip if self.target_clip is not None else (-1.0 / (1.0 - self.gamma), 0.0)


def split_batch(batch: Batch, n: int) -> list[Batch]:
    """`batch` as n equal blocks of consecutive rows (views, no copies): the batches of a cycle
    that were sampled and preprocessed in one call."""
    rows = len(batch["x"])
    if rows % n:
        raise ValueError(f"cannot split {rows} rows into {n} equal batches")
    size = rows // n
    return [{k: v[i * size:(i + 1) * size] for k, v in batch.items()} for i in range(n)]


def best_matmul_dtype() -> str:
    """'bfloat16' where the CPU has native bf16 matrix units (AMX or AVX512-BF16), else 'float32'."""
    try:
        flags = open("/proc/cpuinfo").read()
    except OSError:
        return "float32"
    return "bfloat16" if ("amx_bf16" in flags or "avx512_bf16" in flags) else "float32"


def env_reward(agent: "DDPG", batch: Batch, pi: torch.Tensor) -> torch.Tensor:
    """Reward source: the (HER-relabelled) reward stored in the sampled batch."""
    return batch["reward"]


def action_l2_term(weight: float, max_action: float) -> ActorTerm:
    """Penalty weight * mean((mu/max_action)^2), as in the HER baselines."""

    def term(nets: Nets, batch: Batch, pi: torch.Tensor):
        loss = weight * (pi / max_action).pow(2).mean()
        return loss, {"loss/action_l2": loss.detach()}

    return term


class _Deterministic:
    def __init__(self, agent: "DDPG"):
        self.agent = agent

    def __call__(self, obs, goal):
        return self.agent.act(obs, goal)

    def numpy_policy(self, n: int, steps: int):
        from dgail.numpy_policy import NumpyActor

        return NumpyActor(self.agent.actor, self.agent.inputs)


class _Noisy(_Deterministic):
    """Exploration: Gaussian noise and random actions from `rng` (see DDPG.act)."""

    def __init__(self, agent: "DDPG", noise_eps: float = 0.0, random_eps: float = 0.0,
                 rng: np.random.Generator | None = None):
        assert rng is not None, "exploration needs an explicit rng"
        super().__init__(agent)
        self.noise = {"noise_eps": noise_eps, "random_eps": random_eps, "rng": rng}

    def __call__(self, obs, goal):
        return self.agent.act(obs, goal, **self.noise)

    def numpy_policy(self, n: int, steps: int):
        from dgail.numpy_policy import NoisyNumpyActor

        return NoisyNumpyActor(super().numpy_policy(n, steps), self.noise["noise_eps"],
                               self.noise["random_eps"], self.noise["rng"], n, steps,
                               self.agent.spec.action_dim)


def action_error(pi: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """Per-row behaviour-cloning error ||mu(s) - a||^2 (float32 even under autocast)."""
    return (pi.float() - action).pow(2).sum(-1)


def bc_term(weight: float, q_filter: bool, demo_rows: Callable[[], int]) -> ActorTerm:
    """Behaviour cloning on the batch's demonstration rows, its last `demo_rows()` rows (a slice:
    nothing waits for a GPU), optionally with the Q-filter of Nair et al. (2018):
    weight * mean_demo ||mu(s) - a||^2 * [Q(s, a) > Q(s, mu(s))]."""

    def term(nets: Nets, batch: Batch, pi: torch.Tensor):
        demo = slice(len(pi) - demo_rows(), None)
        error = action_error(pi[demo], batch["action"][demo])
        keep = torch.ones_like(error)
        if q_filter:
            with torch.no_grad():
                x, a = batch["x"][demo], batch["action"][demo]
                keep = (nets.critic(x, a) > nets.critic(x, pi[demo])).float()
        loss = weight * (error * keep).mean()
        return loss, {"loss/bc": loss.detach(), "bc/q_filter_pass": keep.mean()}

    return term


class DDPG:
    """Actor, critic, their targets, optimisers and input normalisers for one task (a
    training.Agent)."""

    actor_output = "tanh"

    def __init__(self, spec: TaskSpec, config: DDPGConfig = DDPGConfig(), seed: int = 0,
                 device: str = "cpu"):
        self.spec, self.config, self.device = spec, config, torch.device(device)
        gen = torch.Generator().manual_seed(seed)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(torch.randint(0, 2**31 - 1, (1,), generator=gen)))
            self.actor = Actor(spec.input_dim, spec.action_dim, spec.max_action, config.hidden)
            self.critic = Critic(spec.input_dim, spec.action_dim, spec.max_action, config.hidden)
        self.actor.to(self.device)
        self.critic.to(self.device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = adam(self.actor, config.lr_actor, config.adam_betas)
        self.critic_opt = adam(self.critic, config.lr_critic, config.adam_betas)
        self.inputs = InputPipeline.create(spec.obs_dim, spec.goal_dim, config.norm_eps,
                                           config.norm_clip, config.clip_obs, config.input_frame)

    # ------------------------------------------------------------------ inputs and acting
    def update_normalizers(self, obs: np.ndarray, goal: np.ndarray) -> None:
        self.inputs.update(obs, goal)

    def preprocess(self, obs: np.ndarray, goal: np.ndarray) -> torch.Tensor:
        """Normalised s|g (the input pipeline) as a tensor on the agent's device."""
        return torch.as_tensor(self.inputs(obs, goal), device=self.device)

    @torch.no_grad()
    def act(self, obs: np.ndarray, goal: np.ndarray, noise_eps: float = 0.0,
            random_eps: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:
        """Batched actions; with noise: Gaussian noise_eps*max_action, and with probability
        random_eps a uniformly random action instead (the HER baselines' exploration)."""
        action = self.actor(self.preprocess(obs, goal)).cpu().numpy()
        if noise_eps > 0 or random_eps > 0:
            assert rng is not None, "exploration needs an explicit rng"
            max_a = self.spec.max_action
            action = np.clip(action + noise_eps * max_a * rng.standard_normal(action.shape),
                             -max_a, max_a)
            uniform = rng.uniform(-max_a, max_a, size=action.shape)
            pick = rng.random(action.shape[0]) < random_eps
            action[pick] = uniform[pick]
        return action.astype(np.float32)

    def policy(self, **noise) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """A batched policy; without noise it can also run inside env workers (numpy_policy)."""
        if any(noise.get(k, 0) for k in ("noise_eps", "random_eps")):
            return _Noisy(self, **noise)
        return _Deterministic(self)

    # ------------------------------------------------------------------ learning
    @property
    def nets(self) -> Nets:
        """The networks as the losses take them (the modules themselves)."""
        return Nets(self.actor, self.critic, self.actor_target, self.critic_target)

    def to_batch(self, sample: dict[str, np.ndarray]) -> Batch:
        """Tensors for an update: x, x_next (normalised s|g), action, and any extra arrays."""
        batch = {
            "x": self.preprocess(sample["obs"], sample["goal"]),
            "x_next": self.preprocess(sample["obs_next"], sample["goal"]),
            "action": torch.as_tensor(sample["action"], device=self.device),
        }
        for key in ("reward", "is_demo"):
            if key in sample:
                batch[key] = torch.as_tensor(sample[key], device=self.device)
        return batch

    def autocast(self):
        """Context for update-time forward passes (a no-op in float32)."""
        if self.config.matmul_dtype != "bfloat16":
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=torch.bfloat16)

    def update(self, batch: Batch, reward_fn: RewardFn = env_reward,
               actor_terms: Sequence[ActorTerm] = (), q_weight: float = 1.0,
               actor_rows: torch.Tensor | slice | None = None) -> Metrics:
        """One critic and one actor step, the reward from `reward_fn(agent, batch, mu(s))`.
        `actor_rows` (a slice, or a bool mask) restricts the actor loss to some rows of the
        batch (e.g. exploration samples only)."""
        pi = self.policy_actions(batch)
        with torch.no_grad(), self.autocast():
            reward = reward_fn(self, batch, pi.detach()).float()
        metrics = self.critic_step(batch, reward)
        metrics.update(self.actor_step(batch, pi, actor_terms, q_weight, actor_rows))
        return metrics

    def policy_actions(self, batch: Batch) -> torch.Tensor:
        """mu(s) of the batch, with its graph: computed once before the critic step, it serves
        the reward (detached) and the actor step (the actor's weights do not change between)."""
        with self.autocast():
            return self.actor(batch["x"])

    def critic_step(self, batch: Batch, reward: torch.Tensor) -> Metrics:
        """One critic step on the TD targets r + gamma Q'(s', mu'(s')), clipped to the
        return's range."""
        lo, hi = self.config.resolved_target_clip()
        nets = self.nets
        with torch.no_grad(), self.autocast():
            target = td_target(nets, batch["x_next"], reward, self.config.gamma, lo, hi)
        with self.autocast():
            loss, q = critic_loss(nets, batch["x"], batch["action"], target)
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_opt.step()
        return critic_metrics(loss.detach(), q, reward)

    def actor_step(self, batch: Batch, pi: torch.Tensor, actor_terms: Sequence[ActorTerm] = (),
                   q_weight: float = 1.0, actor_rows: torch.Tensor | slice | None = None,
                   nets: Nets | None = None) -> Metrics:
        """One actor step on -q_weight * Q(s, mu(s)) plus the extra terms, over `actor_rows`
        of the batch (all rows if None); `pi` is policy_actions(batch); `nets`: the networks
        the terms read (default: this agent's)."""
        if actor_rows is not None:
            batch, pi = {k: v[actor_rows] for k, v in batch.items()}, pi[actor_rows]
        with self.autocast(), frozen(self.critic):
            loss, metrics = actor_loss(self.nets if nets is None else nets, batch, pi,
                                       actor_terms, q_weight)
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.actor_opt.step()
        metrics["loss/actor"] = loss.detach()
        return metrics

    def bc_step(self, batch: Batch) -> torch.Tensor:
        """One actor step of plain behaviour cloning, mean ||mu(s) - a||^2 (pretraining on
        demonstrations; no critic, no reward); returns the loss, detached."""
        with self.autocast():
            pi = self.actor(batch["x"])
        loss = action_error(pi, batch["action"]).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.actor_opt.step()
        return loss.detach()

    @torch.no_grad()
    def sync_targets(self) -> None:
        """Hard copy of the main networks into their targets."""
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.load_state_dict(self.critic.state_dict())

    @torch.no_grad()
    def soft_update(self) -> None:
        tau = 1.0 - self.config.polyak
        for net, target in ((self.actor, self.actor_target), (self.critic, self.critic_target)):
            targets = list(target.parameters())
            torch._foreach_mul_(targets, 1.0 - tau)
            torch._foreach_add_(targets, list(net.parameters()), alpha=tau)

    # ------------------------------------------------------------------ state for checkpoints
    def modules(self) -> dict[str, torch.nn.Module]:
        return {"actor": self.actor, "critic": self.critic, "actor_target": self.actor_target,
                "critic_target": self.critic_target}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.actor_opt, "critic": self.critic_opt}

    def apply_config(self) -> None:
        """Learning rates and the normalisers' clip from the config, after a checkpoint restored
        the saved ones (a forked run may have changed them)."""
        for opt, lr in ((self.actor_opt, self.config.lr_actor),
                        (self.critic_opt, self.config.lr_critic)):
            for group in opt.param_groups:
                group["lr"] = lr
        for norm in self.normalizers().values():
            norm.clip = self.config.norm_clip

    def normalizers(self) -> dict[str, Normalizer]:
        return self.inputs.normalizers()
