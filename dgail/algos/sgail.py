"""SGAIL: GAIL with a stochastic PPO generator (Ho & Ermon, 2016), the paper's SGAIL baseline.

The generator is Stable-Baselines3's PPO (Gaussian MLP policy, 3x256 ReLU like every network
here). Its environments' reward is replaced, in a VecEnv wrapper, by the discriminator's reward
r = -log(1 - D(s|g, a)) of the pair just executed, so the environment's reward never reaches PPO.
After each rollout (before PPO learns from it) the discriminator is refitted by eq. (12) on the
rollout's pairs against demonstration pairs. Inputs s|g are normalised with statistics of the
demonstrations, fixed for the run, so the policy and D see the same inputs throughout.

A cycle is one PPO iteration: `n_steps` steps in each of `n_envs` environments (n_steps is a
multiple of the 50-step episode), so the default 10 envs x 500 steps is one epoch of 100 episodes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from dgail.data import Demos
from dgail.discriminator import Discriminator, DiscriminatorConfig
from dgail.envs import EPISODE_STEPS, single_torch_thread
from dgail.errors import DgailError
from dgail.nets import HIDDEN, Actor
from dgail.normalizer import InputPipeline
from dgail.offpolicy import DDPGConfig
from dgail.replay import demo_replay
from dgail.loop import LoopConfig, Trainer, mean_metrics


@dataclass(frozen=True)
class SGAILConfig:
    loop: LoopConfig = field(default_factory=lambda: LoopConfig(n_envs=10, cycles_per_epoch=1))
    disc: DiscriminatorConfig = field(
        default_factory=lambda: DiscriminatorConfig(reward_form="-log(1-d)"))
    n_steps: int = 500
    """PPO rollout length per environment (a multiple of 50)."""
    ppo_batch_size: int = 250
    """PPO minibatch (at most the rollout's n_steps x n_envs)."""
    ppo_epochs: int = 10
    learning_rate: float = 3e-4
    gae_lambda: float = 0.95
    ent_coef: float = 0.0
    disc_updates: int = 10
    """Discriminator steps after each rollout."""
    disc_batch: int = 500
    """Pairs from the rollout and from the demonstrations in each discriminator step."""
    num_demos: int | None = None
    demos: str | None = None

    def __post_init__(self):
        if self.n_steps < EPISODE_STEPS or self.n_steps % EPISODE_STEPS:
            raise DgailError(f"n_steps must be a multiple of {EPISODE_STEPS}, not {self.n_steps}")
        for name in ("ppo_batch_size", "ppo_epochs", "disc_batch"):
            if getattr(self, name) < 1:
                raise DgailError(f"{name} must be >= 1, not {getattr(self, name)}")
        if self.disc_updates < 0 or self.learning_rate <= 0:
            raise DgailError("disc_updates must be >= 0 and learning_rate > 0")

    @property
    def episodes_per_cycle(self) -> int:
        return self.loop.n_envs * self.n_steps // EPISODE_STEPS


def _flat_env(task: str, normalize: InputPipeline):
    import gymnasium as gym

    import dgail.envs as envs

    class FlatGoalObs(gym.ObservationWrapper):
        def __init__(self, env):
            super().__init__(env)
            dim = normalize.obs_norm.size + normalize.goal_norm.size
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)

        def observation(self, obs):
            return normalize(obs["observation"][None], obs["desired_goal"][None])[0]

    return FlatGoalObs(envs.make_env(task))


def _discriminator_reward_wrapper(venv, disc: Discriminator):
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class DiscriminatorReward(VecEnvWrapper):
        """Replaces the env's reward by D's reward of (s, a) for the step just taken."""

        def reset(self):
            self._obs = self.venv.reset()
            return self._obs

        def step_async(self, actions):
            self._actions = np.asarray(actions, np.float32)
            self.venv.step_async(actions)

        def step_wait(self):
            obs, _env_reward, dones, infos = self.venv.step_wait()  # never used
            with torch.no_grad():
                reward = disc.reward(torch.as_tensor(self._obs, dtype=torch.float32),
                                     torch.as_tensor(self._actions)).numpy()
            self._obs = obs
            return obs, reward.astype(np.float32), dones, infos

    return DiscriminatorReward(venv)


class PPOAgent:
    """SB3 PPO behind the interface the shared loop expects of an agent (act, normalisers,
    modules, optimizers, and an `actor` for policy checkpoints)."""

    actor_output = "clip"

    def __init__(self, spec, config: SGAILConfig, demo_buffer, seed: int):
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv

        self.spec = spec
        # hidden sizes, clip_obs and the normalisers' clip (the loop's DDPG settings) for checkpoints
        ddpg = config.loop.ddpg
        self.config = DDPGConfig(hidden=HIDDEN, norm_clip=ddpg.norm_clip,
                                 input_frame=ddpg.input_frame)
        data = demo_buffer.data
        self.inputs = InputPipeline.create(spec.obs_dim, spec.goal_dim, self.config.norm_eps,
                                           self.config.norm_clip, self.config.clip_obs,
                                           self.config.input_frame)
        self.inputs.update(data["observation"], data["desired_goal"])
        if config.loop.device != "cpu":
            raise DgailError("sgail runs on the CPU only (Stable-Baselines3's PPO at these "
                             "network sizes); use --device cpu")
        self.disc = Discriminator(spec, config.disc, seed=seed)
        venv = DummyVecEnv([lambda: _flat_env(spec.task, self.inputs)] * config.loop.n_envs)
        venv.seed(seed)
        self.venv = _discriminator_reward_wrapper(venv, self.disc)
        self.model = PPO(
            "MlpPolicy", self.venv, learning_rate=config.learning_rate, n_steps=config.n_steps,
            batch_size=min(config.ppo_batch_size, config.n_steps * config.loop.n_envs), n_epochs=config.ppo_epochs,
            gamma=config.loop.ddpg.gamma, gae_lambda=config.gae_lambda,
            ent_coef=config.ent_coef, seed=seed, device="cpu", verbose=0,
            policy_kwargs={"net_arch": {"pi": list(HIDDEN), "vf": list(HIDDEN)},
                           "activation_fn": torch.nn.ReLU})

    def preprocess(self, obs, goal) -> torch.Tensor:
        return torch.as_tensor(self.inputs(obs, goal))

    @property
    def actor(self) -> Actor:
        """The deterministic PPO action (Gaussian mean, clipped) as a plain MLP actor."""
        policy = self.model.policy
        actor = Actor(self.spec.input_dim, self.spec.action_dim, self.spec.max_action, HIDDEN,
                      output="clip")
        layers = [m for m in policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
        layers.append(policy.action_net)
        ours = [m for m in actor.net if isinstance(m, torch.nn.Linear)]
        with torch.no_grad():
            for dst, src in zip(ours, layers, strict=True):
                dst.weight.copy_(src.weight)
                dst.bias.copy_(src.bias)
        return actor

    @torch.no_grad()
    def act(self, obs, goal, **_noise) -> np.ndarray:
        action, _ = self.model.predict(self.inputs(obs, goal), deterministic=True)
        return np.asarray(action, np.float32)

    def policy(self, **noise):
        return self

    __call__ = act

    def numpy_policy(self, n: int = 0, steps: int = 0):
        """The deterministic action as a numpy MLP, so evaluation runs inside the env workers."""
        from dgail.numpy_policy import NumpyActor

        return NumpyActor(self.actor, self.inputs)

    def normalizers(self):
        return self.inputs.normalizers()

    def modules(self):
        return {"ppo_policy": self.model.policy}

    def optimizers(self):
        return {"ppo": self.model.policy.optimizer}

    def apply_config(self) -> None:
        """Nothing: PPO's settings and the demonstrations' fixed normalisers are the run's own."""


class SGAIL(Trainer):
    method = "sgail"
    uses_replay = False

    def __init__(self, config: SGAILConfig, run, demos: Demos):
        self.demo_buffer, self.demo_success_rate = demo_replay(demos, config.loop.task,
                                                               config.num_demos)
        super().__init__(config, run)
        self.disc = self.agent.disc
        self._disc_metrics: dict[str, float] = {}

    def make_agent(self) -> PPOAgent:
        return PPOAgent(self.spec, self.config, self.demo_buffer, self.loop.seed)

    def _refit_discriminator(self) -> None:
        """Eq. (12) on the rollout just collected against demonstration pairs."""
        cfg, buf = self.config, self.agent.model.rollout_buffer
        gen_x = buf.observations.reshape(-1, self.spec.input_dim)
        gen_a = np.clip(buf.actions.reshape(-1, self.spec.action_dim), -1, 1)
        rows = []
        for _ in range(cfg.disc_updates):
            pick = self.rng.integers(0, len(gen_x), cfg.disc_batch)
            demo = self.demo_buffer.sample(cfg.disc_batch, self.rng)
            rows.append(self.disc.update(
                self.agent.preprocess(demo["obs"], demo["goal"]), torch.as_tensor(demo["action"]),
                torch.as_tensor(gen_x[pick], dtype=torch.float32),
                torch.as_tensor(gen_a[pick], dtype=torch.float32),
                rng=self.rng))
        self._disc_metrics = mean_metrics(rows)

    def cycle(self) -> dict[str, float]:
        from stable_baselines3.common.callbacks import BaseCallback

        trainer = self

        class RefitD(BaseCallback):
            def _on_step(self) -> bool:
                return True

            def _on_rollout_end(self) -> None:
                trainer._refit_discriminator()

        model = self.agent.model
        steps = self.config.n_steps * self.loop.n_envs
        with single_torch_thread(True):  # PPO's nets are small; 2 threads fight for 2 cores
            model.learn(total_timesteps=steps, callback=RefitD(), reset_num_timesteps=False,
                        log_interval=None, progress_bar=False)
        self.episodes += self.config.episodes_per_cycle
        logged = {f"train/ppo/{k.split('/', 1)[1]}": float(v)
                  for k, v in model.logger.name_to_value.items() if k.startswith("train/")}
        return {**logged, **{f"train/{k}": v for k, v in self._disc_metrics.items()}}

    def extra_state(self):
        # the deterministic actor too, so the last checkpoint is a policy `dgail eval` can load
        # (derived afresh from the PPO policy each time: restoring it changes nothing)
        return ({"discriminator": self.disc.net, "actor": self.agent.actor},
                {"discriminator": self.disc.opt}, {})

    def restore_extra(self, doc):
        self.agent.model.num_timesteps = self.episodes * EPISODE_STEPS
