"""DGAIL's losses, written once: eq. (12)'s generator pairs for D, eq. (15)'s reward and eq.
(16)'s actor terms. `s` is the plain-values dict of dgail.algos.dgail.loss_settings, `nets` an
offpolicy.Nets: the modules (DGAIL.learn, eager) or dgail.fused's functions of their parameters
(one compiled graph); both executions call these functions."""

from __future__ import annotations

import torch

from dgail.discriminator import neg_log_d, reward_from_logit
from dgail.offpolicy import ActorTerm, Nets, bc_term


def disc_generator_pairs(nets: Nets, s: dict, gen: dict, demo: dict):
    """Eq. (12)'s generator pairs for D: (s, a_stored), (s, mu(s)) or (s_demo, mu(s_demo)), the
    actor's action detached (DGAILConfig.disc_gen_action)."""
    x, action = gen["x"], gen["action"]
    if s["disc_gen_action"] != "stored":
        if s["disc_gen_action"] == "demo-states":
            x = demo["x"]
        with torch.no_grad():
            action = nets.actor(x)
    return x, action


def dgail_reward(nets: Nets, s: dict, batch: dict, pi: torch.Tensor | None) -> torch.Tensor:
    """Eq. (15): r = D(s|g, mu(s|g)) (`pi`: mu(s), detached) or D(s|g, a) of the replayed pair
    (reward_action 'stored'), in the configured form, plus lambda * C(s'|g) with the success
    bonus (C of the batch's `success_key`: x_next, or the goal gap; called without gradient)."""
    action = batch["action"] if s["reward_action"] == "stored" else pi
    reward = reward_from_logit(nets.disc(batch["x"], action), s["reward_form"],
                               s["reward_clip"], s["log_eps"])
    if s["success_reward"]:
        bonus = torch.sigmoid(nets.success(batch[s["success_key"]]))
        reward = reward + s["success_reward"] * bonus
    return reward


def im_term(s: dict, demo_rows) -> ActorTerm:
    """The IM loss zeta2 * mean(-log D(s, mu(s))) over the `im_rows` of the actor rows (the
    exploration rows, then, with actor_on_demos, the last demo_rows() demonstration rows:
    slices, not masks, so that nothing waits for a GPU and the compiled graph keeps static
    shapes)."""

    def term(nets: Nets, batch: dict, pi: torch.Tensor):
        x = batch["x"]
        n_gen = len(x) - demo_rows() if s["actor_on_demos"] else len(x)
        keep = {"all": slice(None), "demos": slice(n_gen, None),
                "exploration": slice(0, n_gen)}[s["im_rows"]]
        loss = s["zeta2"] * neg_log_d(nets.disc(x[keep], pi[keep]), s["log_eps"]).mean()
        return loss, {"loss/im": loss.detach()}

    return term


def action_term(s: dict) -> ActorTerm:
    """The action loss zeta3 * mean ||mu(s) - mean mu||^2 (or around the stored actions' mean)."""

    def term(nets: Nets, batch: dict, pi: torch.Tensor):
        mean = pi.mean(0) if s["action_loss_mean"] == "policy" else batch["action"].mean(0)
        loss = s["zeta3"] * (pi - mean).pow(2).sum(-1).mean()
        return loss, {"loss/action": loss.detach()}

    return term


def actor_terms(s: dict, demo_rows) -> list[ActorTerm]:
    """Eq. (16)'s terms beside -zeta1 Q, those that are on: the IM loss (unless its rows are the
    demonstrations' and the actor loss has none), the action loss, the BC loss."""
    terms = []
    if s["zeta2"] and (s["actor_on_demos"] or s["im_rows"] != "demos"):
        terms.append(im_term(s, demo_rows))
    if s["zeta3"]:
        terms.append(action_term(s))
    if s["bc_weight"]:
        terms.append(bc_term(s["bc_weight"], s["bc_q_filter"], demo_rows))
    return terms
