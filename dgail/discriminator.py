"""The discriminator D(s|g, a) of GAIL-style methods, separate from any generator.

Trained by eq. (12): demonstration pairs towards 1, generator pairs towards 0 (binary cross-entropy
on logits), or, as an option, positive-unlabelled (`disc_loss`). It reads the generator's
normalised s|g, so both see the same inputs. A generator only sees `reward(x, a)` (and, for DGAIL,
`log_d(x, a)` in its actor loss).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from dgail.envs import TaskSpec
from dgail.errors import DgailError
from dgail.nets import HIDDEN, Discriminator as DiscriminatorNet, adam, frozen

REWARD_FORMS = ("d", "-log(1-d)", "logit", "logit-std")
STD_BOUND = 30.0
"""|reward| bound of 'logit-std' for the TD-target clip: a standardised value among n rows is at
most sqrt(n - 1) from the mean, 30 for batches of up to 901 rows."""


DISC_SEES = ("state-action", "state")


@dataclass(frozen=True)
class DiscriminatorConfig:
    lr: float = 2e-3
    """Paper: 0.002."""
    adam_betas: tuple[float, float] = (0.9, 0.99)
    hidden: tuple[int, ...] = HIDDEN
    reward_form: str = "d"
    """Reward from D: 'd' = D(s,a) as in eq. (15); '-log(1-d)' (GAIL); 'logit' = log D - log(1-D)
    (AIRL-style); 'logit-std' = the logit standardised over the rows it is computed for (zero
    mean, unit std: the log-odds' ranking of the batch at a fixed scale, however sure D grows)."""
    grad_penalty: float = 0.0
    """Optional gradient penalty on demo inputs (R1); 0 = off, as in the paper."""
    pu_prior: float = 0.0
    """Beyond the paper: positive-unlabelled training of D (see `disc_loss`); the share eta of
    the generator's pairs taken to be expert-like. 0 = eq. (12) as published."""
    reward_clip: float = 0.0
    """Beyond the paper: clip the reward to [-c, c] (0 = off). With 'logit' D's log-odds on the
    generator's pairs grow without bound as D sharpens on few demonstrations (-600 after 40
    epochs on 25), past what the TD-target clip assumes; c bounds both the reward and Q's range."""
    log_eps: float = 0.0
    """A reading of eq. (16) the paper leaves open: 0 = -log D computed exactly, as
    softplus(-logit), whose gradient per logit unit stays -1 however sure D is; eps > 0 = -log of
    D clipped to [eps, 1 - eps], as `log(clip(D, eps, 1 - eps))` of float32 code of the paper's
    era: rows where D < eps (logit below log(eps / (1 - eps)), -18.4 for 1e-8) give no gradient.
    The same clip applies to the reward forms that take a log of D ('-log(1-d)', 'logit')."""
    sees: str = "state-action"
    """What D judges: 'state-action' = D(s|g, a) as eq. (12); 'state' = D(s|g), the action
    input held at zero (a state-only reward: the critic, not D, rewards reaching the states the
    demonstrations pass through, and the IM term gives the actor no gradient)."""
    input_noise: float = 0.0
    """Beyond the paper: std of Gaussian noise added to D's training inputs (the normalised s|g
    and the action, both halves, fresh each step; instance noise, Sønderby et al. 2017), so that
    D cannot separate a handful of demonstrations perfectly. The reward and the IM loss read D
    without noise. 0 = off."""

    def __post_init__(self):
        if self.reward_form not in REWARD_FORMS:
            raise DgailError(f"reward form must be one of {REWARD_FORMS}, not {self.reward_form!r}")
        if self.sees not in DISC_SEES:
            raise DgailError(f"what D sees must be one of {DISC_SEES}, not {self.sees!r}")
        if not 0.0 <= self.pu_prior < 1.0:
            raise DgailError(f"the PU prior must be in [0, 1), not {self.pu_prior}")
        if not 0.0 <= self.log_eps < 0.5:
            raise DgailError(f"the log's eps must be in [0, 0.5), not {self.log_eps}")
        if min(self.lr, self.grad_penalty, self.reward_clip, self.input_noise) < 0:
            raise DgailError(f"discriminator lr, grad_penalty, reward_clip and input_noise must "
                             f"be >= 0, not {self.lr}, {self.grad_penalty}, {self.reward_clip}, "
                             f"{self.input_noise}")

    def return_range(self, gamma: float) -> tuple[float, float]:
        """Bounds of the discounted return under this reward, for clipping TD targets."""
        horizon = 1.0 / (1.0 - gamma)
        lo, hi = self._reward_range()
        if self.reward_clip > 0:
            lo, hi = max(lo, -self.reward_clip), min(hi, self.reward_clip)
        return lo * horizon, hi * horizon

    def _reward_range(self) -> tuple[float, float]:
        """Bounds of one step's reward (the log-odds' are assumed within +-20)."""
        if self.reward_form == "d":
            return 0.0, 1.0
        if self.reward_form == "-log(1-d)":
            return 0.0, 20.0
        if self.reward_form == "logit-std":
            return -STD_BOUND, STD_BOUND
        return -20.0, 20.0


def clip_logit(logit: torch.Tensor, eps: float) -> torch.Tensor:
    """The logit of D clipped to [eps, 1 - eps] (DiscriminatorConfig.log_eps); eps = 0: as is.
    Where the clip holds, the gradient through it is zero."""
    if eps == 0:
        return logit
    bound = math.log((1.0 - eps) / eps)
    return logit.clamp(-bound, bound)


def neg_log_d(logit: torch.Tensor, eps: float = 0.0) -> torch.Tensor:
    """-log D per row from D's logits: softplus(-logit), exactly (eps = 0), or -log of D clipped
    to [eps, 1 - eps] (no gradient where D < eps)."""
    return F.softplus(-clip_logit(logit, eps))


def reward_from_logit(logit: torch.Tensor, form: str, clip: float = 0.0,
                      log_eps: float = 0.0) -> torch.Tensor:
    """The generator's reward from D's logits, one per row (see DiscriminatorConfig.reward_form,
    .reward_clip and .log_eps)."""
    if form != "d":
        logit = clip_logit(logit, log_eps)
    if form == "d":
        reward = torch.sigmoid(logit)
    elif form == "-log(1-d)":
        reward = F.softplus(logit)  # -log(1 - sigmoid(l)) = softplus(l)
    elif form == "logit-std":
        reward = (logit - logit.mean()) / (logit.std() + 1e-6)
    else:
        reward = logit
    return reward.clamp(-clip, clip) if clip > 0 else reward


def disc_loss(demo_logit: torch.Tensor, gen_logit: torch.Tensor,
              pu_prior: float = 0.0) -> torch.Tensor:
    """D's loss on the logits of B demonstration pairs and B generator pairs.

    pu_prior = 0: eq. (12), binary cross-entropy with the demonstrations as 1 and the generator's
    pairs as 0. pu_prior = eta > 0: non-negative positive-unlabelled risk (Kiryo et al. 2017, as
    PU-GAIL, Xu & Denil 2019, uses it against a discriminator that overfits few demonstrations):
    the generator's pairs are unlabelled, a share eta of them expert-like, so
        eta * E_demo[-log D] + max(0, E_gen[-log(1 - D)] - eta * E_demo[-log(1 - D)]).
    Once the generator's pairs score no lower than eta times the demonstrations' would as
    negatives, D is not pushed to call all of them fake.
    """
    positive = F.binary_cross_entropy_with_logits(demo_logit, torch.ones_like(demo_logit))
    negative = F.binary_cross_entropy_with_logits(gen_logit, torch.zeros_like(gen_logit))
    if pu_prior == 0:
        return positive + negative
    demo_as_negative = F.binary_cross_entropy_with_logits(demo_logit,
                                                          torch.zeros_like(demo_logit))
    return pu_prior * positive + torch.clamp(negative - pu_prior * demo_as_negative, min=0.0)


def seen_action(action: torch.Tensor, sees: str) -> torch.Tensor:
    """The action input D judges (DiscriminatorConfig.sees): as given, or zeros ('state')."""
    return torch.zeros_like(action) if sees == "state" else action


def with_noise(x: torch.Tensor, action: torch.Tensor,
               noise: tuple[torch.Tensor, torch.Tensor] | None):
    """D's training inputs with instance noise (Discriminator.draw_noise) added, or as given."""
    if noise is None:
        return x, action
    return x + noise[0].to(x.device), action + noise[1].to(action.device)


def disc_step_loss(logits, x: torch.Tensor, action: torch.Tensor, n_demo: int,
                   pu_prior: float = 0.0) -> tuple[torch.Tensor, torch.Tensor]:
    """One step's loss of eq. (12) (`disc_loss`) on the pairs (x, action), the first n_demo rows
    the demonstrations', the rest the generator's; `logits(x, a)`: D's logits. (loss, the
    logits detached.) Written once: Discriminator.update and dgail.fused run it."""
    out = logits(x, action)
    return disc_loss(out[:n_demo], out[n_demo:], pu_prior), out.detach()


def disc_metrics(loss: torch.Tensor, logits: torch.Tensor, n_demo: int) -> dict:
    """What a D step reports: its loss, the mean D of each half and D's accuracy."""
    with torch.no_grad():
        d_demo, d_gen = torch.sigmoid(logits[:n_demo]), torch.sigmoid(logits[n_demo:])
        accuracy = 0.5 * ((d_demo > 0.5).float().mean() + (d_gen < 0.5).float().mean())
        return {"disc/loss": loss, "disc/d_demo": d_demo.mean(), "disc/d_gen": d_gen.mean(),
                "disc/accuracy": accuracy}


class Discriminator:
    def __init__(self, spec: TaskSpec, config: DiscriminatorConfig = DiscriminatorConfig(),
                 seed: int = 0, device: str | torch.device = "cpu"):
        self.spec, self.config = spec, config
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed + 7919)
            self.net = DiscriminatorNet(spec.input_dim, spec.action_dim, spec.max_action,
                                        config.hidden).to(device)
        self.opt = adam(self.net, config.lr, config.adam_betas)

    def logits(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self._net(x, action)

    def _net(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(x, seen_action(action, self.config.sees))

    def frozen_logits(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """D's logits, differentiable w.r.t. the inputs only (D's weights get no gradient: the
        IM loss and the reward read D this way)."""
        with frozen(self.net):
            return self._net(x, action)

    def update(self, demo_x, demo_a, gen_x, gen_a, autocast=None,
               rng: np.random.Generator | None = None) -> dict[str, float]:
        """One step of eq. (12). With config.input_noise > 0 the inputs get instance noise drawn
        from `rng`, the caller's generator (see `draw_noise`)."""
        x, a = torch.cat([demo_x, gen_x]), torch.cat([demo_a, gen_a])
        n_demo = len(demo_x)
        if self.config.input_noise > 0:
            if rng is None:
                raise DgailError("the discriminator's input noise needs the caller's generator")
            x, a = with_noise(x, a, self.draw_noise(rng, len(x)))
            demo_x, demo_a = x[:n_demo], a[:n_demo]  # the R1 penalty's inputs
        context = autocast if autocast is not None else torch.autocast("cpu", enabled=False)

        def logits(x, a):
            with context:
                return self._net(x, a)

        loss, out = disc_step_loss(logits, x, a, n_demo, self.config.pu_prior)
        if self.config.grad_penalty > 0:
            x = demo_x.detach().requires_grad_(True)
            a = demo_a.detach().requires_grad_(True)
            gx, ga = torch.autograd.grad(self._net(x, a).sum(), (x, a), create_graph=True)
            loss = loss + self.config.grad_penalty * (gx.pow(2).sum(-1) + ga.pow(2).sum(-1)).mean()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        return disc_metrics(loss.detach(), out, n_demo)

    def draw_noise(self, rng: np.random.Generator, rows: int
                   ) -> tuple[torch.Tensor, torch.Tensor] | None:
        """Instance noise (config.input_noise) for one step on `rows` pairs, from the caller's
        generator (so that a resumed run draws the same); None when off."""
        std = self.config.input_noise
        if std == 0:
            return None
        x_dim, a_dim = self.spec.input_dim, self.spec.action_dim
        draw = torch.from_numpy(rng.standard_normal((rows, x_dim + a_dim), dtype=np.float32))
        draw = draw * std
        return draw[:, :x_dim], draw[:, x_dim:]

    @torch.no_grad()
    def reward(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return reward_from_logit(self._net(x, action).float(), self.config.reward_form,
                                 self.config.reward_clip, self.config.log_eps)

    def neg_log_d(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """-log D(x, a) per row, differentiable w.r.t. the action (the IM loss of eq. 16); D's
        own weights get no gradient from it. With config.log_eps, D is clipped first."""
        with frozen(self.net):
            return neg_log_d(self._net(x, action).float(), self.config.log_eps)
