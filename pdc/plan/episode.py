"""Whole tabletop episodes acted by the planner: demonstrations.

``plan_episode`` runs one episode of a one-env ``TabletopEnv`` (the episode env) from a start,
replanning in the planning env (``pdc.plan.mpc.Planner``), and records what a policy learning
from it needs: the oracle's observations and the actions taken at every control step, the
rewards of the episode env's own terms, and the episode's result (``EpisodeTracker``'s record:
picked, success, pre-grasp distance, ...).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from pdc.plan.mpc import Planner


@dataclass
class Demo:
    """One planned episode of T control steps."""

    obs: np.ndarray        # [T, obs_dim] float32, the oracle's observation before each step
    actions: np.ndarray    # [T, act_dim] float32, the action taken
    rewards: np.ndarray    # [T] float32, the episode env's reward
    start_seed: int        # the start: the episode env reset from this seed
    record: dict           # the episode's result (``EpisodeTracker.finish``'s keys)
    env_steps: int         # planning rollouts' control steps spent on it
    seconds: float         # wall-clock of the episode, planning included


def start_episode(env, seed: int) -> torch.Tensor:
    """Reset ``env`` (one env, no automatic reset) from ``seed``; its first observation."""
    env.auto_reset = False
    env.rng = np.random.default_rng(seed)
    env.tracker.records = []
    return env.reset()


def plan_episode(env, planner: Planner, seed: int) -> Demo:
    """One episode of ``env`` (env 0) from the start of ``seed``, acted by ``planner``."""
    t0, steps0 = time.perf_counter(), planner.env_steps
    obs = start_episode(env, seed)
    planner.reset()
    observations, actions, rewards = [], [], []
    while True:
        action = planner.act(env)
        observations.append(obs[0].numpy().copy())
        actions.append(action.astype(np.float32))
        obs, reward, terminated, truncated, _ = env.step(
            torch.as_tensor(action[None], dtype=torch.float32))
        rewards.append(float(reward[0]))
        if bool(terminated[0]) or bool(truncated[0]):
            break
    record = dict(env.tracker.records[-1])
    env.tracker.records = None
    return Demo(obs=np.stack(observations).astype(np.float32), actions=np.stack(actions),
                rewards=np.asarray(rewards, np.float32), start_seed=int(seed), record=record,
                env_steps=planner.env_steps - steps0, seconds=time.perf_counter() - t0)
