"""`dgail train --preset NAME`: per method, config field -> value, applied on the method's
defaults before the options given beside it (dgail.methods.build_config). docs/methods.md lists
each value with its source."""

from __future__ import annotations

from typing import Any

from dgail.errors import DgailError
from dgail.options import METHOD_NAMES

PAPER_WORKERS = 1.5
"""k of `--preset paper`: the paper's "epoch of 100 episodes" read as the OpenAI-baselines HER
logger's per-worker count with k workers, i.e. k x 100 episodes per epoch and every update on
k x 256 samples per buffer (k workers' gradients averaged). k is fixed by reproducing the
paper's DDPG+HER curve (docs/methods.md, "--preset paper"); every method uses the same k."""

PAPER_DEMOS = 1000
"""Demonstrations under `--preset paper` (the paper does not say how many it used)."""


def paper_settings(method: str, k: float = PAPER_WORKERS) -> dict[str, Any]:
    """Config field -> value of `--preset paper` for `method`: the paper's section 4.2,
    Algorithm 1 and eqs. (12)-(16) where they state a value, the OpenAI-baselines HER schedule
    (baselines/her/experiment/config.py) where they do not; docs/methods.md lists each with
    its source. k may be a multiple of 0.5 (2k episodes per cycle)."""
    if k <= 0 or (2 * k) % 1:
        raise DgailError(f"the paper preset's k must be a positive multiple of 0.5, not {k}")
    loop = {  # baselines: n_cycles 50, buffer 1e6 transitions, norm_clip 5; paper: Adam, gamma
        "loop.cycles_per_epoch": 50, "loop.buffer_episodes": 20_000,
        "loop.ddpg.gamma": 0.98, "loop.ddpg.lr_actor": 1e-3, "loop.ddpg.lr_critic": 1e-3,
        "loop.ddpg.adam_betas": (0.9, 0.99), "loop.ddpg.polyak": 0.95,
        "loop.ddpg.norm_clip": 5.0, "loop.ddpg.clip_obs": 200.0,
        "loop.ddpg.input_frame": "absolute",
    }
    # baselines: rollout_batch_size 2 episodes per worker per cycle, n_batches 40 of 256
    offpolicy = {**loop, "loop.n_envs": int(2 * k), "updates_per_cycle": 40,
                 "batch_size": int(256 * k)}
    her = {**offpolicy, "rollouts_per_cycle": 1, "her_k": 4, "noise_eps": 0.2,
           "random_eps": 0.3, "action_l2": 1.0}
    gail = {  # eq. (16) on the exploration pairs, no BC term, no pretraining; D lr 2e-3
        **offpolicy, "zeta1": 1.0, "zeta2": 20.0, "zeta3": 1.0, "actor_on_demos": False,
        "im_rows": "all", "action_loss_mean": "policy", "bc_weight": 0.0,
        "pretrain_steps": 0, "target_updates": "cycle", "demo_ratio": 1.0,
        "reward_action": "policy", "disc.reward_form": "d", "disc.lr": 2e-3,
        "disc.adam_betas": (0.9, 0.99), "disc.log_eps": 0.0, "disc_gen_action": "stored",
        "minibatch_per": "iteration",
        "disc_updates": 1, "noise_eps": 0.2, "random_eps": 0.0, "demo_relabel": 0.0,
        "gen_relabel": 0.0, "num_demos": PAPER_DEMOS,
    }
    return {
        "dgail": gail,
        "ddpg-gail": gail,
        "ddpg-her": her,
        "ddpgfd": {**her, "demo_ratio": 1.0, "bc_weight": 0.0, "num_demos": PAPER_DEMOS},
        # PPO's own schedule; one rollout of 10k envs x 500 steps = k x 100 episodes per epoch
        "sgail": {**loop, "loop.n_envs": int(10 * k), "n_steps": 500, "loop.cycles_per_epoch": 1,
                  "disc.lr": 2e-3, "num_demos": PAPER_DEMOS},
        # not in the paper: as many actor steps per epoch as the off-policy methods make
        "bc": {**offpolicy, "num_demos": PAPER_DEMOS},
    }[method]


PAPER_PLUS = {"loop.ddpg.input_frame": "relative", "num_demos": 10_000,
              "disc.reward_form": "logit", "noise_eps": 0.1}
"""What `--preset paper-plus` changes in `--preset paper` for dgail: the smallest measured set of
departures that reaches the paper's DGAIL figures on both tasks (docs/methods.md, "--preset
paper-plus"): goal-relative inputs, 10 000 demonstrations, D's log-odds as the reward and
exploration noise 0.1 (the paper gives DGAIL no value; the preset's 0.2 is the HER
baselines')."""


def paper_plus_settings(method: str, k: float = PAPER_WORKERS) -> dict[str, Any]:
    """Config field -> value of `--preset paper-plus`: `--preset paper` with PAPER_PLUS for dgail;
    the other methods keep the paper preset (their departures were not measured)."""
    settings = paper_settings(method, k)
    return {**settings, **PAPER_PLUS} if method == "dgail" else settings


PRESETS = {"paper": paper_settings, "paper-plus": paper_plus_settings}
"""`dgail train --preset NAME`: method -> config field values, applied before the options."""


def preset_settings(preset: str, method: str) -> dict[str, Any]:
    """Config field -> value of `preset` for `method` (an unknown preset or method is a user
    error)."""
    if preset not in PRESETS:
        raise DgailError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    if method not in METHOD_NAMES:
        raise DgailError(f"unknown method {method!r}; choose one of {', '.join(METHOD_NAMES)}")
    return PRESETS[preset](method)
