"""Reinforcement learning: PPO (four verbs), rollout storage, the training runner.

See docs/rl.md for the env contract, the algorithm, config keys, checkpoints and logging.
"""

from pdc.rl.actor_critic import ActorCritic
from pdc.rl.config import MLPConfig, PPOConfig, RunnerConfig
from pdc.rl.normalizer import RunningNorm
from pdc.rl.ppo import PPO, bootstrap_timeouts, compute_gae, surrogate_loss, value_loss
from pdc.rl.runner import Runner, seeded_generator
from pdc.rl.storage import RolloutStorage
from pdc.rl.vecenv import VecEnv

__all__ = ["ActorCritic", "MLPConfig", "PPO", "PPOConfig", "RolloutStorage", "Runner",
           "RunnerConfig", "RunningNorm", "VecEnv", "bootstrap_timeouts", "compute_gae",
           "seeded_generator", "surrogate_loss", "value_loss"]
