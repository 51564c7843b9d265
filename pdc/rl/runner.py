"""The training loop: collect T steps, update, log, checkpoint; resumes from its folder.

    runner = Runner(env, model, ppo_cfg, runner_cfg, checkpoint_dir, log_dir, history_path)
    summary = runner.learn()      # continues from the newest checkpoint in checkpoint_dir

The learner is ``PPO``, or ``RecurrentPPO`` where ``model.is_recurrent`` (its hidden state
travels in the checkpoint). Observations may be tensors or dicts of tensors (image policies).

Logs per logged iteration (TensorBoard tag / CSV column):
  reward/mean, reward/<term>   per-step mean of the total reward and of each info["reward_terms"]
  episode/return, /length      means over the episodes that ended this iteration
  episode/terminated_frac      share of those ended by termination (rest: truncation)
  loss/<name>                  PPO.update() means: surrogate, value, approx_kl, clip_fraction,
                               grad_norm (the policy's under grad_clip separate),
                               value_grad_norm (the critic's; global: = grad_norm),
                               grad_clipped (share of steps whose grad_norm was clipped), lr
  health/<sign>                1 while the lr sits at an adaptive bound / the clip fraction is
                               above 0.5 (``pdc.rl.health``); a warning after warn_after in a row
  metrics/<name>               per-step mean of info["metrics"]
  episode/<name>               mean over the episodes that ended this iteration of
                               info["episode_metrics"][name] ([N] values of the rows that ended
                               at this step; NaN entries are left out)
  perf/steps_per_s, perf/collect_s, perf/update_s
  policy/action_sigma          the exploration std, where ``action_sigma_final`` anneals it

Under torch.distributed (``pdc.rl.distributed``) every rank runs this loop on its own envs:
``samples`` counts every rank's steps; the logged statistics pool every rank's sums and counts
(so episode means are over every rank's episodes), the losses are means over ranks; rank 0
alone writes TensorBoard, the history and the checkpoint, every rank its own part beside it
(``pdc.rl.checkpoint``) and resumes from both. The learner's generator is seeded
``runner.seed + rank``; the weights are rank 0's (broadcast at the start).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import time
from pathlib import Path
from typing import Any

import torch
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from pdc.rl import checkpoint as ckpt
from pdc.rl import distributed
from pdc.rl.actor_critic import ActorCritic
from pdc.rl.config import PPOConfig, RunnerConfig
from pdc.rl.health import HealthMonitor
from pdc.rl.history import History
from pdc.rl.ppo import PPO
from pdc.rl.progress import progress_interval
from pdc.rl.recurrent import RecurrentPPO
from pdc.rl.storage import Obs
from pdc.rl.vecenv import VecEnv, critic_obs_of

log = logging.getLogger(__name__)

# What rank 0's checkpoint alone holds: the learner every rank shares.
SHARED = (("ppo", "model"), ("ppo", "optimizer"), ("config",))


class Runner:
    def __init__(self, env: VecEnv, model: ActorCritic, ppo_cfg: PPOConfig, cfg: RunnerConfig,
                 checkpoint_dir: str | Path, log_dir: str | Path | None = None,
                 history_path: str | Path | None = None, config: dict[str, Any] | None = None,
                 device: str | torch.device = "cpu"):
        """``config``: extra resolved configs (model, env, git revision) kept in checkpoints."""
        self.env, self.cfg = env, cfg
        self.checkpoint_dir = Path(checkpoint_dir)
        main = distributed.is_main()  # rank 0 alone logs
        self.log_dir = Path(log_dir) if log_dir is not None and main else None
        self.history_path = Path(history_path) if history_path is not None and main else None
        self.generator = torch.Generator().manual_seed(distributed.rank_seed(cfg.seed))
        learner = RecurrentPPO if getattr(model, "is_recurrent", False) else PPO
        self.ppo = learner(model, ppo_cfg, env.num_envs, self.generator, device)
        self.config = {"ppo": dataclasses.asdict(ppo_cfg), "runner": dataclasses.asdict(cfg),
                       **(config or {})}
        self.health = HealthMonitor(ppo_cfg, cfg.warn_after)
        self.iteration = 0
        self.samples = 0
        self.obs: Obs | None = None
        self.critic_obs: torch.Tensor | None = None
        self.ep_return = torch.zeros(env.num_envs)
        self.ep_length = torch.zeros(env.num_envs, dtype=torch.long)
        self.resumed_from = self.resume()
        distributed.assert_same(self.iteration, "the iteration resumed from")
        distributed.broadcast_module(model)

    # -- checkpoints ---------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        env = self.env
        return {
            "iteration": self.iteration, "samples": self.samples, "config": self.config,
            "ppo": self.ppo.state_dict(),
            "rng": {"torch": torch.get_rng_state(), "numpy": ckpt.numpy_global_state(),
                    "env": ckpt.generator_state(env.rng) if hasattr(env, "rng") else None},
            "env": env.state_dict() if hasattr(env, "state_dict") else None,
            "obs": self.obs, "critic_obs": self.critic_obs,
            "episode": {"return": self.ep_return, "length": self.ep_length},
        }

    def save(self) -> Path:
        return ckpt.save_checkpoint(self.checkpoint_dir, self.iteration, self.state(),
                                    self.cfg.keep_checkpoints, SHARED)

    def resume(self, path: str | Path | None = None) -> Path | None:
        """Load ``path``, by default the newest checkpoint of ``checkpoint_dir`` if there is
        one; its path."""
        path = ckpt.latest_checkpoint(self.checkpoint_dir) if path is None else Path(path)
        if path is None:
            return None
        s = ckpt.load_resume_state(path, self.ppo.device, SHARED)
        self.iteration, self.samples = int(s["iteration"]), int(s["samples"])
        self.ppo.load_state_dict(s["ppo"])
        torch.set_rng_state(s["rng"]["torch"])
        ckpt.set_numpy_global_state(s["rng"]["numpy"])
        if s["env"] is not None and hasattr(self.env, "load_state_dict"):
            self.env.load_state_dict(s["env"])
            self.obs, self.critic_obs = s["obs"], s["critic_obs"]
            self.ep_return = s["episode"]["return"]
            self.ep_length = s["episode"]["length"]
        if s["rng"]["env"] is not None and hasattr(self.env, "rng"):
            ckpt.set_generator_state(self.env.rng, s["rng"]["env"])
        return path

    # -- the loop ------------------------------------------------------------------------------
    def learn(self) -> dict[str, Any]:
        """Train until ``cfg.iterations``; the last logged row (or iteration/samples only)."""
        cfg = self.cfg
        set_progress = getattr(self.env, "set_progress", lambda p: None)  # its curriculum
        if self.obs is None:
            set_progress(self.iteration / cfg.iterations)
            self.obs = self.env.reset()
            self.critic_obs = critic_obs_of(self.env)
            if isinstance(self.ppo, RecurrentPPO):  # fresh episodes start from zeros
                self.ppo.reset_hidden()
        writer = None
        if self.log_dir is not None:
            writer = SummaryWriter(str(self.log_dir),
                                   purge_step=self.iteration + 1 if self.iteration else None)
        history = (History(self.history_path, self.iteration)
                   if self.history_path is not None else None)
        row: dict[str, Any] = {"iteration": self.iteration, "samples": self.samples}
        bar = tqdm(total=cfg.iterations, initial=self.iteration, desc="ppo", unit="it",
                   mininterval=progress_interval(),
                   disable=not cfg.progress or not distributed.is_main())
        try:
            while self.iteration < cfg.iterations:
                t0 = time.perf_counter()
                progress = self.iteration / cfg.iterations
                sigma = self.ppo.set_sigma_progress(progress)
                set_progress(progress)
                stats = self.collect()
                t1 = time.perf_counter()
                with intra_op_threads(cfg.update_threads):
                    losses = self.ppo.update()
                t2 = time.perf_counter()
                steps = self.ppo.cfg.horizon * self.env.num_envs * distributed.world_size()
                self.iteration += 1
                self.samples += steps
                warnings, flags = self.health.check(losses)
                for message in warnings:
                    self.warn(writer, message)
                row = {"iteration": self.iteration, "samples": self.samples, **stats,
                       **{f"loss/{k}": v for k, v in losses.items()}, **flags,
                       "perf/steps_per_s": steps / max(t2 - t0, 1e-9),
                       "perf/collect_s": t1 - t0, "perf/update_s": t2 - t1}
                if self.ppo.cfg.action_sigma_final > 0:  # the annealed std (the column only
                    row["policy/action_sigma"] = sigma   # where it moves)
                last = self.iteration == cfg.iterations
                if self.iteration % cfg.log_every == 0 or last:
                    self.log(writer, history, row)
                bar.set_postfix(ret=f"{row['episode/return']:.3g}",
                                len=f"{row['episode/length']:.3g}")
                bar.update(1)
                if self.iteration % cfg.save_every == 0 or last:
                    self.save()
        finally:
            bar.close()
            if writer is not None:
                writer.close()
        return row

    def collect(self) -> dict[str, float]:
        """Run ``horizon`` steps, feeding PPO; the iteration's reward and episode statistics."""
        env, ppo = self.env, self.ppo
        horizon = ppo.cfg.horizon
        reward_sum = torch.zeros(())
        term_sums: dict[str, torch.Tensor] = {}
        metric_sums: dict[str, float] = {}
        ep_sums: dict[str, list[float]] = {}  # name -> [sum, count]
        ep_ret_sum, ep_len_sum = torch.zeros(()), torch.zeros(())
        n_episodes, n_terminated = torch.zeros(()), torch.zeros(())
        obs, critic_obs = self.obs, self.critic_obs
        for _ in range(horizon):
            actions = ppo.act(obs, critic_obs)
            obs, reward, terminated, truncated, info = env.step(actions)
            critic_obs = critic_obs_of(env)
            ppo.process_step(reward, terminated, truncated, info.get("final_obs"),
                             info.get("final_critic_obs"))
            reward = reward.detach().float().cpu()
            reward_sum += reward.mean()
            for name, term in info.get("reward_terms", {}).items():
                term_sums[name] = term_sums.get(name, 0.0) + term.detach().float().mean().cpu()
            for name, value in info.get("metrics", {}).items():
                metric_sums[name] = metric_sums.get(name, 0.0) + float(value)
            for name, values in info.get("episode_metrics", {}).items():
                v = torch.as_tensor(values).float()
                ok = ~torch.isnan(v)
                acc = ep_sums.setdefault(name, [0.0, 0])
                acc[0] += float(v[ok].sum())
                acc[1] += int(ok.sum())
            done = (terminated | truncated).cpu()
            self.ep_return += reward
            self.ep_length += 1
            n_episodes += done.sum()
            n_terminated += terminated.cpu().sum()
            ep_ret_sum += self.ep_return[done].sum()
            ep_len_sum += self.ep_length[done].sum()
            self.ep_return[done] = 0.0
            self.ep_length[done] = 0
        ppo.compute_returns(obs, critic_obs)
        self.obs, self.critic_obs = obs, critic_obs
        n = float(n_episodes)
        acc = {"reward/mean": (float(reward_sum), horizon),  # name -> (sum, count)
               "episode/return": (float(ep_ret_sum), n), "episode/length": (float(ep_len_sum), n),
               "episode/terminated_frac": (float(n_terminated), n), "episode/count": (n, 1)}
        acc.update({f"reward/{k}": (float(v), horizon) for k, v in term_sums.items()})
        acc.update({f"metrics/{k}": (v, horizon) for k, v in metric_sums.items()})
        acc.update({f"episode/{k}": (s, c) for k, (s, c) in ep_sums.items()})
        acc = distributed.sum_over_ranks(acc)  # every rank's episodes and steps
        return {k: (s if k == "episode/count" else s / c if c else math.nan)
                for k, (s, c) in acc.items()}

    def warn(self, writer: SummaryWriter | None, message: str) -> None:
        """A training-health warning: the log (rank 0) and TensorBoard's text tab."""
        if not distributed.is_main():
            return
        log.warning("iteration %d: %s", self.iteration, message)
        if writer is not None:
            writer.add_text("health", message, self.iteration)

    def log(self, writer: SummaryWriter | None, history: History | None, row: dict) -> None:
        if writer is not None:
            for key, value in row.items():
                if key not in ("iteration",) and not (isinstance(value, float)
                                                       and math.isnan(value)):
                    writer.add_scalar(key, value, self.iteration)
            writer.flush()
        if history is not None:
            history.append(row)


@contextlib.contextmanager
def intra_op_threads(n: int):
    """Run the block with ``n`` torch intra-op threads (n <= 0: unchanged), then restore."""
    before = torch.get_num_threads()
    if n > 0:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def seeded_generator(seed: int) -> torch.Generator:
    """A CPU torch generator for model init and env randomness (randomness is passed in)."""
    return torch.Generator().manual_seed(int(seed))


__all__ = ["Runner", "seeded_generator"]
