"""One learning iteration compiled whole (opt-in: `dgail train --compile`).

The reference is the eager code: `DDPG.update` (DDPG+HER) and `DGAIL.learn` (D step, critic
step, actor step). This module states the same arithmetic once more as a pure tensor function of
the networks' parameters, their Adam moments and the batch, which `torch.compile` turns into one
graph: every network's forward and backward pass and every Adam step, with the elementwise work
fused between the matrix products. The parameters and moments are the modules' and optimisers'
own tensors, updated in place, so checkpoints, resume and evaluation do not change.
tests/test_fused.py checks it against the reference (the same losses and parameters after several
iterations, within float32 or bfloat16 rounding: the fused kernels round and sum in another
order). bench/bench_compile.py times it.

Supported: float32 and bfloat16 hidden layers (`--matmul-dtype`), the tanh actor, every DGAIL
option except the discriminator's gradient penalty; DDPG+HER with its action L2 term (not
DDPGfD's BC term). Anything else is refused with the option to drop.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch.func import grad

from dgail.errors import DgailError
from dgail.discriminator import disc_loss as discriminator_loss, neg_log_d, reward_from_logit


# ---------------------------------------------------------------- the networks, functionally
_HIDDEN_DTYPE = {"float32": torch.float32, "bfloat16": torch.bfloat16}


def _mlp(params: list[torch.Tensor], x: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """nets.run_mlp: Linear layers [W0, b0, W1, b1, ...] with ReLU between them, the hidden
    layers in `dtype` (bfloat16: what CPU autocast does, inputs and weights cast), the output
    layer in float32."""
    n = len(params) // 2
    x = x.to(dtype)
    for i in range(n - 1):
        w, b = params[2 * i].to(dtype), params[2 * i + 1].to(dtype)
        x = torch.relu(torch.addmm(b, x, w.t()))
    return torch.addmm(params[-1], x.float(), params[-2].t())


def _actor(params, x, max_action: float, dtype=torch.float32):
    return max_action * torch.tanh(_mlp(params, x, dtype))


def _state_action(params, x, action, max_action: float, dtype=torch.float32):
    """nets.StateActionMLP: the critic's and the discriminator's f(s|g, a)."""
    if max_action != 1.0:
        action = action / max_action
    return _mlp(params, torch.cat([x, action.to(x.dtype)], dim=-1), dtype).squeeze(-1)


# ---------------------------------------------------------------- Adam, as torch.optim.Adam
def _adam(params, grads, moments, hp) -> None:
    """One Adam step in place (torch.optim.Adam without weight decay or amsgrad)."""
    lr, (beta1, beta2), eps = hp
    for p, g, (step, m, v) in zip(params, grads, moments):
        step.add_(1.0)
        m.lerp_(g, 1.0 - beta1)
        v.mul_(beta2).addcmul_(g, g, value=1.0 - beta2)
        bias1 = 1.0 - beta1 ** step
        bias2 = 1.0 - beta2 ** step
        p.sub_(m / ((v.sqrt() / bias2.sqrt()) + eps) * (lr / bias1))


def _moments(opt: torch.optim.Optimizer) -> list[tuple[torch.Tensor, ...]]:
    """The optimiser's (step, exp_avg, exp_avg_sq) per parameter, created as Adam would."""
    out = []
    for p in opt.param_groups[0]["params"]:
        state = opt.state[p]
        if not state:
            state["step"] = torch.zeros((), dtype=torch.float32)
            state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
        out.append((state["step"], state["exp_avg"], state["exp_avg_sq"]))
    return out


def _hyper(opt: torch.optim.Optimizer) -> tuple:
    group = opt.param_groups[0]
    if group["weight_decay"] or group["amsgrad"] or group["maximize"]:
        raise DgailError("--compile supports plain Adam only")
    return float(group["lr"]), tuple(float(b) for b in group["betas"]), float(group["eps"])


def _params(net: torch.nn.Module) -> list[torch.Tensor]:
    return list(net.parameters())


def check_agent(agent) -> None:
    if agent.actor.output != "tanh":
        raise DgailError("--compile supports the DDPG (tanh) actor only")


# ---------------------------------------------------------------- DDPG + HER
def _ddpg_step(actor, critic, actor_t, critic_t, actor_m, critic_m, actor_hp, critic_hp,
               x, x_next, action, reward, gamma, lo, hi, max_action, action_l2, dtype):
    dt = _HIDDEN_DTYPE[dtype]
    loss_c, q = _critic_step(critic, actor_t, critic_t, critic_m, critic_hp, x, x_next, action,
                             reward, gamma, lo, hi, max_action, dt)

    def actor_loss(params):
        pi = _actor(params, x, max_action, dt)
        l2 = action_l2 * (pi / max_action).pow(2).mean()
        return -_state_action(critic, x, pi, max_action, dt).mean() + l2, l2.detach()

    actor_grads, (loss_a, l2) = grad(lambda p: _with_value(actor_loss, p), has_aux=True)(actor)
    with torch.no_grad():
        _adam(actor, actor_grads, actor_m, actor_hp)
    return loss_c, q.mean(), reward.mean(), loss_a, l2


def _critic_step(critic, actor_t, critic_t, critic_m, critic_hp, x, x_next, action, reward,
                 gamma, lo, hi, max_action, dt):
    """DDPG.critic_step: one Adam step on the TD targets r + gamma Q'(s', mu'(s')), clipped."""
    with torch.no_grad():
        q_next = _state_action(critic_t, x_next, _actor(actor_t, x_next, max_action, dt),
                               max_action, dt)
        target = (reward + gamma * q_next).clamp(lo, hi)

    def critic_loss(params):
        q = _state_action(params, x, action, max_action, dt)
        return F.mse_loss(q, target), q.detach()

    critic_grads, (loss_c, q) = grad(lambda p: _with_value(critic_loss, p), has_aux=True)(critic)
    with torch.no_grad():
        _adam(critic, critic_grads, critic_m, critic_hp)
    return loss_c, q


def _with_value(fn, params):
    """(loss, (loss, aux)): torch.func.grad's has_aux form that also hands back the loss."""
    loss, aux = fn(params)
    return loss, (loss.detach(), aux)


class CompiledDDPG:
    """DDPG.update(batch, actor_terms=[action_l2_term(w)]) as one compiled graph."""

    def __init__(self, agent, action_l2: float):
        check_agent(agent)
        self.agent, self.action_l2 = agent, float(action_l2)
        self.step = torch.compile(_ddpg_step, dynamic=False)

    def update(self, batch) -> dict[str, float]:
        a = self.agent
        lo, hi = a.config.resolved_target_clip()
        out = self.step(_params(a.actor), _params(a.critic), _params(a.actor_target),
                        _params(a.critic_target), _moments(a.actor_opt), _moments(a.critic_opt),
                        _hyper(a.actor_opt), _hyper(a.critic_opt), batch["x"], batch["x_next"],
                        batch["action"], batch["reward"], float(a.config.gamma), float(lo),
                        float(hi), float(a.spec.max_action), self.action_l2,
                        a.config.matmul_dtype)
        loss_c, q, r, loss_a, l2 = out
        metrics = {"loss/critic": loss_c, "q/mean": q, "reward/mean": r, "loss/actor": loss_a}
        if self.action_l2:
            metrics["loss/action_l2"] = l2
        return metrics


# ---------------------------------------------------------------- DGAIL

def _dgail_step(actor, critic, actor_t, critic_t, disc, actor_m, critic_m, disc_m, actor_hp,
                critic_hp, disc_hp, gen_x, gen_xn, gen_a, demo_x, demo_xn, demo_a, s):
    ma, dt = s["max_action"], _HIDDEN_DTYPE[s["dtype"]]
    # 1. the discriminator, eq. (12): N_d steps (the generator's pairs stored, (s, mu(s)), or
    #    mu at the demonstration states)
    d_gen_x, d_gen_a = gen_x, gen_a
    if s["disc_gen_action"] != "stored":
        if s["disc_gen_action"] == "demo-states":
            d_gen_x = demo_x
        with torch.no_grad():
            d_gen_a = _actor(actor, d_gen_x, ma, dt)
    d_x, d_a = torch.cat([demo_x, d_gen_x]), torch.cat([demo_a, d_gen_a])
    n_demo = demo_x.shape[0]
    d_out = []
    for _ in range(s["disc_updates"]):
        def disc_loss(params):
            logits = _state_action(params, d_x, d_a, ma, dt)
            demo_l, gen_l = logits[:n_demo], logits[n_demo:]
            return discriminator_loss(demo_l, gen_l, s["pu_prior"]), logits.detach()

        disc_grads, (loss_d, logits) = grad(lambda p: _with_value(disc_loss, p),
                                            has_aux=True)(disc)
        with torch.no_grad():
            _adam(disc, disc_grads, disc_m, disc_hp)
            d_demo = torch.sigmoid(logits[:n_demo])
            d_gen = torch.sigmoid(logits[n_demo:])
            accuracy = 0.5 * ((d_demo > 0.5).float().mean() + (d_gen < 0.5).float().mean())
            d_out = [loss_d, d_demo.mean(), d_gen.mean(), accuracy]
    # 2. the critic on both halves, r = D(s, mu(s)) (or D(s, a)) from the current D
    x, x_next = torch.cat([gen_x, demo_x]), torch.cat([gen_xn, demo_xn])
    action = torch.cat([gen_a, demo_a])
    n_gen = gen_x.shape[0]
    with torch.no_grad():
        pi_all = _actor(actor, x, ma, dt)
        judged = pi_all if s["reward_action"] == "policy" else action
        reward = reward_from_logit(_state_action(disc, x, judged, ma, dt), s["reward_form"],
                                   s["reward_clip"], s["log_eps"])
    loss_c, q = _critic_step(critic, actor_t, critic_t, critic_m, critic_hp, x, x_next, action,
                             reward, s["gamma"], s["lo"], s["hi"], ma, dt)

    # 3. the actor, eq. (16), on the exploration rows (or all rows)
    rows = slice(0, n_gen) if not s["actor_on_demos"] else slice(0, x.shape[0])
    xr, ar = x[rows], action[rows]
    demo_part = slice(n_gen, None)  # the demonstration rows, after the exploration ones
    im_part = {"all": slice(None), "demos": demo_part, "exploration": slice(0, n_gen)}[s["im_rows"]]
    im_on = s["zeta2"] and (s["actor_on_demos"] or s["im_rows"] != "demos")

    def actor_loss(params):
        pi = _actor(params, xr, ma, dt)
        loss = -s["zeta1"] * _state_action(critic, xr, pi, ma, dt).mean()
        terms = {}
        if im_on:  # (slices, not masks: the compiler keeps static shapes)
            xi, pii = xr[im_part], pi[im_part]
            im = s["zeta2"] * neg_log_d(_state_action(disc, xi, pii, ma, dt),
                                        s["log_eps"]).mean()
            loss, terms["loss/im"] = loss + im, im
        if s["zeta3"]:
            mean = pi.mean(0) if s["action_loss_mean"] == "policy" else ar.mean(0)
            act = s["zeta3"] * (pi - mean).pow(2).sum(-1).mean()
            loss, terms["loss/action"] = loss + act, act
        if s["bc_weight"]:
            pd, xd, ad = pi[demo_part], xr[demo_part], ar[demo_part]
            error = (pd - ad).pow(2).sum(-1)
            keep_bc = torch.ones_like(error)
            if s["bc_q_filter"]:
                with torch.no_grad():
                    keep_bc = (_state_action(critic, xd, ad, ma, dt)
                               > _state_action(critic, xd, pd, ma, dt)).float()
            terms["bc/q_filter_pass"] = keep_bc.mean()  # 1 without the filter, as eagerly
            bc = s["bc_weight"] * (error * keep_bc).mean()
            loss, terms["loss/bc"] = loss + bc, bc
        return loss, {k: v.detach() for k, v in terms.items()}

    actor_grads, (loss_a, terms) = grad(lambda p: _with_value(actor_loss, p),
                                        has_aux=True)(actor)
    with torch.no_grad():
        _adam(actor, actor_grads, actor_m, actor_hp)
    return d_out, [loss_c, q.mean(), reward.mean(), loss_a], terms


class CompiledDGAIL:
    """DGAIL.learn(gen, demo) as one compiled graph."""

    def __init__(self, trainer):
        cfg = trainer.config
        check_agent(trainer.agent)
        if cfg.disc.sees != "state-action":
            raise DgailError("--compile supports D(s|g, a) only: drop --compile or --disc-sees")
        if cfg.disc.input_noise > 0:
            raise DgailError("--compile does not support the discriminator's input noise: "
                             "drop --compile or --disc-input-noise")
        if cfg.disc.grad_penalty > 0:
            raise DgailError("--compile does not support the discriminator's gradient penalty: "
                             "drop --grad-penalty or --compile")
        if cfg.minibatch_per != "iteration":  # the graph computes each iteration's own reward
            raise DgailError("--compile does not support --minibatch-per cycle: drop --compile "
                             "or --minibatch-per")
        self.trainer = trainer
        lo, hi = trainer.agent.config.resolved_target_clip()
        self.settings = {
            "max_action": float(trainer.spec.max_action), "disc_updates": int(cfg.disc_updates),
            "reward_action": cfg.reward_action, "reward_form": cfg.disc.reward_form,
            "pu_prior": float(cfg.disc.pu_prior), "reward_clip": float(cfg.disc.reward_clip),
            "log_eps": float(cfg.disc.log_eps), "disc_gen_action": cfg.disc_gen_action,
            "gamma": float(trainer.agent.config.gamma), "lo": float(lo), "hi": float(hi),
            "actor_on_demos": bool(cfg.actor_on_demos), "zeta1": float(cfg.zeta1),
            "zeta2": float(cfg.zeta2), "zeta3": float(cfg.zeta3), "im_rows": cfg.im_rows,
            "action_loss_mean": cfg.action_loss_mean, "bc_weight": float(cfg.bc_weight),
            "bc_q_filter": bool(cfg.bc_q_filter), "dtype": trainer.agent.config.matmul_dtype}
        self.step = torch.compile(_dgail_step, dynamic=False)

    def learn(self, gen, demo) -> dict[str, float]:
        t = self.trainer
        a, disc = t.agent, t.disc
        d_out, core, terms = self.step(
            _params(a.actor), _params(a.critic), _params(a.actor_target),
            _params(a.critic_target), _params(disc.net), _moments(a.actor_opt),
            _moments(a.critic_opt), _moments(disc.opt), _hyper(a.actor_opt),
            _hyper(a.critic_opt), _hyper(disc.opt), gen["x"], gen["x_next"], gen["action"],
            demo["x"], demo["x_next"], demo["action"], self.settings)
        metrics = {}
        if d_out:
            metrics.update(zip(("disc/loss", "disc/d_demo", "disc/d_gen", "disc/accuracy"),
                               d_out))
        metrics.update(zip(("loss/critic", "q/mean", "reward/mean", "loss/actor"), core))
        metrics.update(terms)
        return metrics
