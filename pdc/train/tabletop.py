"""The ``train_tabletop`` stage's work: the tabletop task from pixels, the paper's main policy.

A CNN(-Siamese)-GRU-MLP policy (``pdc.models.visual``) reads the agent's view (rgb, rgbd or
stereo, with the perception interface drawn in) and its proprioception, acts in the frozen
PULSE-X latent space (or joint targets: the ablation) and is trained by recurrent PPO
(``pdc.rl.recurrent``); its critic reads the privileged state (asymmetric). The same task,
reward and metrics as ``train_oracle`` (``pdc.envs.tabletop``); resumable from the checkpoint
folder; evaluated with the deterministic policy on fixed seeds before (once) and after
training; a few agent-view frames go to TensorBoard. With ``nproc`` > 1 (or under torchrun)
training is data-parallel recurrent PPO over the ranks (``pdc.rl.distributed``); rank 0 alone
evaluates and writes the outputs.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.utils.tensorboard import SummaryWriter

from pdc.envs.tabletop import TabletopConfig
from pdc.envs.tabletop_visual import VisualTabletopEnv
from pdc.eval.tabletop import RecurrentPolicy, evaluate_tabletop
from pdc.io import write_json
from pdc.models.visual import VisualActorCritic, VisualPolicyConfig
from pdc.rl import distributed
from pdc.rl.config import PPOConfig, RunnerConfig
from pdc.train.oracle import (OutputPaths, TabletopPaths, make_tabletop_env,
                              tabletop_fingerprints, train_resumable, write_outputs)
from pdc.train.policy_io import load_policy
from pdc.train.provenance import git_revision
from pdc.train.resume import check_resumable

def _visual_ppo() -> PPOConfig:
    return PPOConfig(action_sigma=0.36, lr=2e-5, gamma=0.99, clip=0.2, seq_len=16)


@dataclass(frozen=True)
class TrainTabletopConfig:
    """The ``train_tabletop`` params section (``model.modality`` picks rgb, rgbd or stereo)."""

    seed: int = 0
    num_envs: int = 16        # per process (nproc x num_envs in all)
    num_threads: int = 0      # simulation threads; 0 = every CPU of this process
    nproc: int = 1            # processes (torchrun --nproc-per-node); > 1: data-parallel PPO
    dist_backend: str = "auto"  # auto (gloo; cpu:gloo,cuda:nccl with CUDA) | gloo | nccl
    sim_backend: str = "cpu"  # cpu (MuJoCo C, threads) | warp (MuJoCo Warp: docs/gpu_backend.md)
    sim_device: str = ""      # warp: "cuda:0", "cpu"; empty: per rank's GPU, else Warp's CPU
    render_backend: str = "cpu"  # cpu (OpenGL render pool) | warp (MuJoCo Warp ray caster)
    torch_threads: int = 1
    substeps: int = 4
    eval_rounds: int = 2
    eval_seed: int = 1
    init_mean_pose: bool = True  # joint actions only: start the policy at a standing pose
    log_frames: int = 4       # agent-view frames written to TensorBoard (before, after)
    env: TabletopConfig = field(default_factory=TabletopConfig)
    model: VisualPolicyConfig = field(default_factory=VisualPolicyConfig)
    ppo: PPOConfig = field(default_factory=_visual_ppo)
    runner: RunnerConfig = field(default_factory=RunnerConfig)


def make_visual_env(cfg: TrainTabletopConfig, inputs: TabletopPaths) -> VisualTabletopEnv:
    env = make_tabletop_env(cfg.env, cfg.num_envs, cfg.substeps, cfg.num_threads, cfg.seed,
                            inputs, cfg.sim_backend, cfg.sim_device)
    use_render_backend(env, cfg)
    return VisualTabletopEnv(env, cfg.model.modality, cfg.model.size)


def use_render_backend(env, cfg) -> None:
    """Render ``env``'s agent views (a ``TabletopEnv`` or kitchen env) with
    ``cfg.render_backend`` on this rank's device (``distributed.sim_device``)."""
    env.render_backend = cfg.render_backend
    env.render_device = distributed.sim_device(cfg.render_backend, cfg.sim_device)


def make_policy(cfg: TrainTabletopConfig, obs_dim: int, act_dim: int,
                critic_obs_dim: int | None = None) -> VisualActorCritic:
    """The visual actor-critic: ``obs_dim`` is the proprioception's length (the image's shape
    comes from ``cfg.model``), ``critic_obs_dim`` the privileged critic input's."""
    generator = torch.Generator().manual_seed(cfg.seed)
    return VisualActorCritic.from_configs(obs_dim, act_dim, cfg.model, cfg.ppo,
                                          critic_obs_dim, generator)


def evaluator(policy: VisualActorCritic, num_envs: int):
    """The deterministic policy as ``evaluate_tabletop`` calls it (hidden state carried)."""
    if policy.is_recurrent:
        return RecurrentPolicy(policy, num_envs)
    return lambda obs: policy.action_mean(obs)


def log_frames(writer: SummaryWriter, env: VisualTabletopEnv, tag: str, step: int,
               count: int) -> None:
    """The first ``count`` envs' current agent views as one TensorBoard image grid (stereo:
    the two eyes side by side; rgbd: the colour channels)."""
    if count <= 0:
        return
    image = env.image()[:count].numpy()
    if image.ndim == 5:  # stereo [K, 2, S, S, 3] -> [K, S, 2S, 3]
        image = np.concatenate([image[:, 0], image[:, 1]], axis=2)
    writer.add_images(tag, image[..., :3], step, dataformats="NHWC")
    writer.flush()


@distributed.training_process
def train_tabletop(cfg: TrainTabletopConfig, inputs: TabletopPaths, out: OutputPaths
                   ) -> dict | None:
    """Train (or resume), evaluate, write the model folder, the details and the headline
    metrics; return the details (None on ranks other than 0, which only train)."""
    main = distributed.is_main()
    env = make_visual_env(distributed.rank_config(cfg), inputs)
    policy = make_policy(cfg, env.obs_dim, env.act_dim, env.critic_obs_dim)
    if cfg.env.action_space == "joints" and cfg.init_mean_pose:
        policy.set_action_bias(torch.from_numpy(env.env.mean_pose_action()).float())
    out.checkpoints.mkdir(parents=True, exist_ok=True)
    fingerprints = tabletop_fingerprints(inputs)
    check_resumable(out.checkpoints, cfg, "train_tabletop", fingerprints)  # before any writing
    untrained_path = out.checkpoints / "untrained_metrics.json"
    if main and not untrained_path.exists():  # measured once, before training, to compare
        result = evaluate_tabletop(env, evaluator(policy, env.num_envs), cfg.eval_rounds,
                                   cfg.eval_seed)
        write_json(untrained_path, result["summary"])
    resolved = {"train_tabletop": dataclasses.asdict(cfg), "obs_dim": env.obs_dim,
                "act_dim": env.act_dim, "critic_obs_dim": env.critic_obs_dim,
                "objects": env.scene.grasps.objects,
                "inputs": {k: str(v) for k, v in dataclasses.asdict(inputs).items()},
                "input_sha256": fingerprints, "revision": git_revision()}
    runner, train_seconds = train_resumable(env, policy, cfg, "train_tabletop", resolved,
                                            out.checkpoints)
    if not main:
        env.close()
        env.sim.close()
        return None

    policy.eval()
    result = evaluate_tabletop(env, evaluator(policy, env.num_envs), cfg.eval_rounds,
                               cfg.eval_seed)
    with SummaryWriter(str(out.checkpoints / "tensorboard")) as writer:
        env.reset()
        log_frames(writer, env, "agent_view/episode_start", runner.iteration, cfg.log_frames)
    metrics = {**result["summary"], "untrained": json.loads(untrained_path.read_text()),
               "modality": cfg.model.modality, "image_size": cfg.model.size,
               "iterations": runner.iteration, "samples": runner.samples,
               "train_seconds_this_run": round(train_seconds, 1),
               "unstable_resets": env.sim.num_unstable}
    write_outputs(out, policy, resolved, metrics, result["episodes"],
                  f"# visual tabletop policy ({cfg.model.modality}, {cfg.model.size} px)\n\n"
                  "- `policy.pt`: `pdc.models.visual.VisualActorCritic` state dict (proprio and "
                  "critic normalisers included); build it with "
                  "`pdc.train.tabletop.load_tabletop_policy(folder)`.\n"
                  "- `config.json`: the resolved `train_tabletop` section, sizes, objects, git "
                  "revision.\n")
    env.close()
    env.sim.close()
    return metrics


def load_tabletop_policy(folder: str | Path) -> tuple[VisualActorCritic, dict]:
    """The trained visual policy and its resolved config, from a model folder."""
    return load_policy(folder, "train_tabletop", TrainTabletopConfig, make_policy,
                       extra=("critic_obs_dim",))
