"""One learning iteration compiled whole (`dgail train --compile`; by default in runs of 20
epochs or more, where a C++ compiler is found: dgail.defaults.COMPILE_EPOCHS).

The losses are not written here. DDPG's (dgail.offpolicy: `td_target`, `critic_loss`,
`actor_loss` and its terms), the discriminator's (dgail.discriminator: `disc_step_loss`), the
success classifier's (dgail.success: `success_loss`) and DGAIL's reward and actor terms
(dgail.algos.dgail) are the functions the eager path runs. This module is their second
execution: the networks as functions of the modules' own parameter tensors (an offpolicy.Nets
of closures), each gradient by torch.func.grad, each Adam step written out as torch.optim.Adam
computes it, so that `torch.compile` turns the whole iteration into one graph: every network's
forward and backward pass and every Adam step, with the elementwise work fused between the
matrix products. The parameters and moments are updated in place, so checkpoints, resume and
evaluation do not change. tests/test_fused.py checks it against the eager path (the same losses
and parameters after several iterations, within float32 or bfloat16 rounding: the fused kernels
round and sum in another order). bench/bench_compile.py times it.

Runs: float32 and bfloat16 hidden layers (`--matmul-dtype`), the tanh actor, every DGAIL option
but one, DDPG+HER and DDPGfD with their terms. Refused, each with its reason
(docs/methods.md, "--compile"): the discriminator's gradient penalty, which differentiates D's
input gradient a second time (a double backward this graph does not take), optimisers other
than plain Adam (which the written-out step does not compute) and an actor other than DDPG's
tanh one.
"""

from __future__ import annotations

from functools import lru_cache

import torch
from torch.func import grad

from dgail.dgail_losses import actor_terms, dgail_reward, disc_generator_pairs
from dgail.discriminator import disc_metrics, disc_step_loss, seen_action, with_noise
from dgail.errors import DgailError
from dgail.offpolicy import Nets, actor_loss, critic_loss, critic_metrics, td_target
from dgail.success import success_loss, success_metrics


@lru_cache(maxsize=1)
def cpp_compiler() -> str | None:
    """The C++ compiler torch.compile's CPU code generation would use (its own search: $CXX,
    then g++ and clang++), or None where none is found."""
    try:
        from torch._inductor.cpp_builder import get_cpp_compiler
        return get_cpp_compiler()
    except Exception:  # no compiler found (or an inductor without the search): eager only
        return None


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


def functional_nets(p: dict[str, list[torch.Tensor]], max_action: float, dtype: str,
                    sees: str = "state-action") -> Nets:
    """The networks of parameter lists `p` (actor, critic, their targets, and disc, success
    where given) as the losses take them."""
    dt = _HIDDEN_DTYPE[dtype]

    def disc(x, a):
        return _state_action(p["disc"], x, seen_action(a, sees), max_action, dt)

    return Nets(actor=lambda x: _actor(p["actor"], x, max_action, dt),
                critic=lambda x, a: _state_action(p["critic"], x, a, max_action, dt),
                actor_target=lambda x: _actor(p["actor_target"], x, max_action, dt),
                critic_target=lambda x, a: _state_action(p["critic_target"], x, a, max_action,
                                                         dt),
                disc=disc if "disc" in p else None,
                success=(lambda x: _mlp(p["success"], x, dt).squeeze(-1)) if "success" in p
                else None)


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
        raise DgailError("--compile supports plain Adam only: the compiled graph writes out "
                         "Adam's step without weight decay, amsgrad or maximize")
    return float(group["lr"]), tuple(float(b) for b in group["betas"]), float(group["eps"])


def check_agent(agent) -> None:
    if agent.actor.output != "tanh":
        raise DgailError("--compile supports the DDPG (tanh) actor only: the compiled graph "
                         "writes out mu(s) = max_action * tanh(f(s)), not a clipped output")


def _state(named: dict[str, tuple[torch.nn.Module, torch.optim.Optimizer | None]]):
    """(parameters, Adam moments, Adam hyperparameters) by network, those with an optimiser
    trained."""
    params = {name: list(net.parameters()) for name, (net, _) in named.items()}
    moments = {name: _moments(opt) for name, (_, opt) in named.items() if opt is not None}
    hyper = {name: _hyper(opt) for name, (_, opt) in named.items() if opt is not None}
    return params, moments, hyper


def _adam_step(p, moments, hyper, net: str, make_nets, loss_fn):
    """One Adam step of network `net` on loss_fn(nets) -> (loss, aux), the gradient by
    torch.func.grad with respect to that network's parameters only; (loss, aux), detached."""

    def value(params):
        loss, aux = loss_fn(make_nets({**p, net: params}))
        return loss, (loss.detach(), aux)

    grads, (loss, aux) = grad(value, has_aux=True)(p[net])
    with torch.no_grad():
        _adam(p[net], grads, moments[net], hyper[net])
    return loss, aux


# ---------------------------------------------------------------- DDPG + HER (and DDPGfD)
def _ddpg_step(p, moments, hyper, batch, s, terms):
    """DDPG.update: the critic step, then the actor step on -Q(s, mu(s)) and `terms`."""
    def make_nets(params):
        return functional_nets(params, s["max_action"], s["dtype"])

    nets = make_nets(p)
    with torch.no_grad():
        target = td_target(nets, batch["x_next"], batch["reward"], s["gamma"], s["lo"], s["hi"])
    loss_c, q = _adam_step(p, moments, hyper, "critic", make_nets,
                           lambda nets: critic_loss(nets, batch["x"], batch["action"], target))
    loss_a, metrics = _adam_step(p, moments, hyper, "actor", make_nets,
                                 lambda nets: actor_loss(nets, batch, nets.actor(batch["x"]),
                                                         terms))
    return {**critic_metrics(loss_c, q, batch["reward"]), **metrics, "loss/actor": loss_a}


class CompiledDDPG:
    """DDPG.update(batch, actor_terms=terms) as one compiled graph."""

    def __init__(self, agent):
        check_agent(agent)
        self.agent = agent
        lo, hi = agent.config.resolved_target_clip()
        self.settings = {"max_action": float(agent.spec.max_action),
                         "dtype": agent.config.matmul_dtype, "gamma": float(agent.config.gamma),
                         "lo": float(lo), "hi": float(hi)}
        self.step = torch.compile(_ddpg_step, dynamic=False)

    def update(self, batch, terms=()) -> dict[str, torch.Tensor]:
        a = self.agent
        p, moments, hyper = _state({"actor": (a.actor, a.actor_opt),
                                    "critic": (a.critic, a.critic_opt),
                                    "actor_target": (a.actor_target, None),
                                    "critic_target": (a.critic_target, None)})
        rows = {k: batch[k] for k in ("x", "x_next", "action", "reward")}
        return self.step(p, moments, hyper, rows, self.settings, tuple(terms))


# ---------------------------------------------------------------- DGAIL
def _dgail_step(p, moments, hyper, gen, demo, noise, reward, s):
    """DGAIL.learn, the same steps in the same order."""
    def make_nets(params):
        return functional_nets(params, s["max_action"], s["dtype"], s["disc_sees"])

    nets = make_nets(p)
    metrics = {}
    # 1. the discriminator, eq. (12): N_d steps on the demonstrations' and the generator's pairs
    d_gen_x, d_gen_a = disc_generator_pairs(nets, s, gen, demo)
    d_x, d_a = torch.cat([demo["x"], d_gen_x]), torch.cat([demo["action"], d_gen_a])
    n_demo = demo["x"].shape[0]
    for k in range(s["disc_updates"]):
        x_k, a_k = with_noise(d_x, d_a, None if noise is None else noise[k])
        loss_d, logits = _adam_step(
            p, moments, hyper, "disc", make_nets,
            lambda nets: disc_step_loss(nets.disc, x_k, a_k, n_demo, s["pu_prior"]))
        metrics.update(disc_metrics(loss_d, logits, n_demo))
    if s["success_reward"]:  # the success classifier's step on the demonstrations' next states
        loss_s, logit = _adam_step(
            p, moments, hyper, "success", make_nets,
            lambda nets: success_loss(nets.success, demo[s["success_key"]], demo["success"],
                                      demo.get("success_weight")))
        metrics.update(success_metrics(loss_s, logit, demo["success"], demo.get("success_weight")))
    # 2. the critic on both halves, r from the current D (and C), or as given
    x, x_next = torch.cat([gen["x"], demo["x"]]), torch.cat([gen["x_next"], demo["x_next"]])
    action = torch.cat([gen["action"], demo["action"]])
    n_gen = gen["x"].shape[0]
    if reward is None:
        joined = {"x": x, "x_next": x_next, "action": action}
        if "goal_gap" in gen:  # the success classifier's input (success_inputs 'goals')
            joined["goal_gap"] = torch.cat([gen["goal_gap"], demo["goal_gap"]])
        with torch.no_grad():
            pi_all = nets.actor(x)
            reward = dgail_reward(nets, s, joined, pi_all)
    with torch.no_grad():
        target = td_target(nets, x_next, reward, s["gamma"], s["lo"], s["hi"])
    loss_c, q = _adam_step(p, moments, hyper, "critic", make_nets,
                           lambda nets: critic_loss(nets, x, action, target))
    # 3. the actor, eq. (16), on the exploration rows (or all rows)
    rows = slice(0, n_gen) if not s["actor_on_demos"] else slice(0, x.shape[0])
    actor_batch = {"x": x[rows], "action": action[rows]}
    terms = actor_terms(s, lambda: n_demo)
    loss_a, term_metrics = _adam_step(
        p, moments, hyper, "actor", make_nets,
        lambda nets: actor_loss(nets, actor_batch, nets.actor(actor_batch["x"]), terms,
                                s["zeta1"]))
    return {**metrics, **critic_metrics(loss_c, q, reward), **term_metrics, "loss/actor": loss_a}


class CompiledDGAIL:
    """DGAIL.learn(gen, demo, reward) as one compiled graph."""

    def __init__(self, trainer):
        cfg = trainer.config
        check_agent(trainer.agent)
        if cfg.disc.grad_penalty > 0:
            raise DgailError("--compile does not run the discriminator's gradient penalty: it "
                             "differentiates D's input gradient a second time, a double "
                             "backward the compiled graph does not take; drop --grad-penalty "
                             "or --compile")
        self.trainer = trainer
        self.step = torch.compile(_dgail_step, dynamic=False)

    def learn(self, gen, demo, reward=None) -> dict[str, torch.Tensor]:
        t = self.trainer
        a, disc, cfg = t.agent, t.disc, t.config
        named = {"actor": (a.actor, a.actor_opt), "critic": (a.critic, a.critic_opt),
                 "actor_target": (a.actor_target, None), "critic_target": (a.critic_target, None),
                 "disc": (disc.net, disc.opt)}
        demo_rows = {k: demo[k] for k in ("x", "x_next", "action")}
        if t.success is not None:
            named["success"] = (t.success.net, t.success.opt)
            demo_rows["success"] = demo["success"]
            if "success_weight" in demo:  # the rows of the generator's own judged episodes: 0
                demo_rows["success_weight"] = demo["success_weight"]
        p, moments, hyper = _state(named)
        noise = None
        if cfg.disc.input_noise > 0:  # drawn here, in the order the eager D steps draw it
            n_gen = len(demo["x"] if cfg.disc_gen_action == "demo-states" else gen["x"])
            rows = len(demo["x"]) + n_gen  # D's batch: the demonstrations', the generator's
            noise = [tuple(n.to(a.device) for n in disc.draw_noise(t.rng, rows))
                     for _ in range(cfg.disc_updates)]
        gen_rows = {k: gen[k] for k in ("x", "x_next", "action")}
        if "goal_gap" in gen:  # the success classifier's input (success_inputs 'goals')
            gen_rows["goal_gap"], demo_rows["goal_gap"] = gen["goal_gap"], demo["goal_gap"]
        return self.step(p, moments, hyper, gen_rows, demo_rows, noise, reward, t.settings)
