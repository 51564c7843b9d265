"""The ``train_imitator`` stage's work: PHC-X, one PPO policy imitating every clip.

Trains in the checkpoint folder (resumable: a killed run continues from its newest
checkpoint), then evaluates the deterministic policy on every clip and writes the model folder
(weights, resolved config, git revision) and the metrics.

With ``nproc`` > 1 (or under torchrun) every rank trains on its own ``num_envs`` envs (seeds
``seed + rank``) with data-parallel PPO (``pdc.rl.distributed``); rank 0 alone logs, writes the
shared checkpoint, evaluates and writes the outputs; every rank resumes.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from pdc.config import from_dict
from pdc.data.motionlib import MotionLibrary
from pdc.envs.imitation import ImitationConfig, ImitationEnv
from pdc.eval.headline import imitator_headline, write_metrics
from pdc.eval.imitation import evaluate_imitation
from pdc.humanoid.builder import HumanoidConfig, build_model
from pdc.io import write_json
from pdc.models.mlp import MLPActorCritic
from pdc.rl import distributed
from pdc.rl.config import MLPConfig, PPOConfig, RunnerConfig
from pdc.rl.runner import Runner
from pdc.sim.factory import make_simulator
from pdc.train.policy_io import copy_history, load_policy, save_policy
from pdc.train.provenance import git_revision
from pdc.train.resume import (CheckpointMismatch, check_resumable,  # noqa: F401 (re-exported)
                              input_fingerprints)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainImitatorConfig:
    """The ``train_imitator`` params section."""

    seed: int = 0
    num_envs: int = 16  # per process (nproc x num_envs in all)
    num_threads: int = 0  # simulation threads; 0 = every CPU of this process
    nproc: int = 1  # processes (torchrun --nproc-per-node); > 1: data-parallel PPO
    dist_backend: str = "auto"  # auto (gloo; cpu:gloo,cuda:nccl with CUDA) | gloo | nccl
    sim_backend: str = "cpu"  # cpu (MuJoCo C, threads) | warp (MuJoCo Warp: docs/gpu_backend.md)
    sim_device: str = ""      # warp: "cuda:0", "cpu"; empty: per rank's GPU, else Warp's CPU
    torch_threads: int = 1  # intra-op threads for the networks (0: torch's default); more
    # than one costs ~10x on a shared 2-core machine for these small MLPs
    substeps: int = 4  # physics steps (120 Hz) per policy step (30 Hz)
    init_mean_pose: bool = True  # start the policy at the library's mean pose, not the T-pose
    # (absolute actions only: a residual policy starts at zero, the reference pose)
    env: ImitationConfig = field(default_factory=ImitationConfig)
    model: MLPConfig = field(default_factory=MLPConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    runner: RunnerConfig = field(default_factory=RunnerConfig)


@dataclass(frozen=True)
class ImitatorPaths:
    motions: Path
    checkpoints: Path  # persistent: checkpoints, TensorBoard events, history.csv
    model_dir: Path
    metrics: Path  # the headline (DVC metrics: pdc.eval.headline)
    plots: Path  # training curve CSV (DVC plots)
    details: Path | None = None  # every figure; default: beside metrics, <name>_details.json


def make_env(cfg: TrainImitatorConfig, library: MotionLibrary) -> ImitationEnv:
    model = build_model(HumanoidConfig())
    sim = make_simulator(cfg.sim_backend, model, cfg.num_envs, substeps=cfg.substeps,
                         num_threads=cfg.num_threads or None,
                         device=distributed.sim_device(cfg.sim_backend, cfg.sim_device) or None)
    env_cfg = dataclasses.replace(cfg.env, num_envs=cfg.num_envs)
    return ImitationEnv(env_cfg, library, sim, np.random.default_rng(cfg.seed))


def model_env(folder: str | Path, library: MotionLibrary, num_envs: int,
              absolute: bool = False, **over) -> tuple[ImitationEnv, TrainImitatorConfig]:
    """The imitation env of PHC-X model folder ``folder``'s task config with ``num_envs`` envs
    (``over``: other fields of that config, e.g. ``seed``), and the config as the folder has
    it. ``absolute``: as a prior's student acts in it, PD-target actions (the decoder's) and
    no reset noise."""
    path = Path(folder) / "config.json"
    cfg = from_dict(TrainImitatorConfig, json.loads(path.read_text())["train_imitator"],
                    str(path))
    env_cfg = dataclasses.replace(cfg.env, residual_actions=False, reset_pose_noise=0.0) \
        if absolute else cfg.env
    return make_env(dataclasses.replace(cfg, num_envs=num_envs, env=env_cfg, **over),
                    library), cfg


def make_policy(cfg: TrainImitatorConfig, obs_dim: int, act_dim: int) -> MLPActorCritic:
    generator = torch.Generator().manual_seed(cfg.seed)
    return MLPActorCritic.from_configs(obs_dim, act_dim, cfg.model, cfg.ppo, generator=generator)


def deterministic(policy: MLPActorCritic):
    return lambda obs: policy.action_mean(obs)


@distributed.training_process
def train_imitator(cfg: TrainImitatorConfig, paths: ImitatorPaths) -> dict | None:
    """Train (or resume), evaluate, write the model folder, the details and the headline
    metrics; return the details (None on ranks other than 0, which only train)."""
    main = distributed.is_main()
    library = MotionLibrary.load(paths.motions)
    env = make_env(distributed.rank_config(cfg), library)
    policy = make_policy(cfg, env.obs_dim, env.act_dim)
    if cfg.init_mean_pose and not cfg.env.residual_actions:
        policy.set_action_bias(torch.from_numpy(env.mean_pose_action()).float())
    policy.to(env.device)  # env.device_resident: the learner beside the simulation (a GPU)
    paths.checkpoints.mkdir(parents=True, exist_ok=True)
    noise = exploration_summary(env.exploration_rad(policy.action_std.detach().cpu().numpy()))
    log.info("exploration noise on the PD targets: median %.3f rad (joints %.3f to %.3f)",
             noise["median"], noise["min"], noise["max"])

    fingerprints = input_fingerprints({"motions": paths.motions})
    check_resumable(paths.checkpoints, cfg, inputs=fingerprints)  # before anything is written
    untrained_path = paths.checkpoints / "untrained_metrics.json"
    if main and not untrained_path.exists():  # measured once, before training, to compare
        write_json(untrained_path, evaluate_imitation(env, deterministic(policy))["summary"])
    resolved = {"train_imitator": dataclasses.asdict(cfg), "obs_dim": env.obs_dim,
                "act_dim": env.act_dim, "motions": str(paths.motions),
                "input_sha256": fingerprints, "revision": git_revision()}
    try:
        runner = Runner(env, policy, cfg.ppo, cfg.runner, paths.checkpoints,
                        log_dir=paths.checkpoints / "tensorboard",
                        history_path=paths.checkpoints / "history.csv", config=resolved,
                        device=env.device)
    except (RuntimeError, KeyError, ValueError) as exc:
        raise CheckpointMismatch(f"{paths.checkpoints}: cannot resume from this checkpoint "
                                 f"folder ({exc}); it was written with another model or task "
                                 "config: delete the folder to start over") from exc
    if runner.resumed_from:
        log.info("resumed from %s (iteration %d, %d samples)", runner.resumed_from,
                 runner.iteration, runner.samples)
    start = time.perf_counter()
    env.reset()
    runner.learn()
    train_seconds = time.perf_counter() - start
    if not main:
        env.sim.close()
        return None

    policy.eval()
    result = evaluate_imitation(env, deterministic(policy))
    metrics = {**result["summary"], "untrained": json.loads(untrained_path.read_text()),
               "iterations": runner.iteration, "samples": runner.samples,
               "train_seconds_this_run": round(train_seconds, 1),
               "unstable_resets": env.sim.num_unstable, "exploration_sigma_rad": noise}
    write_metrics(paths.metrics, metrics, imitator_headline(metrics), paths.details)
    save_model(paths.model_dir, policy, resolved, metrics)
    write_json(paths.model_dir / "eval_per_clip.json", result["per_clip"])
    copy_history(paths.checkpoints / "history.csv", paths.plots)
    env.sim.close()
    return metrics


def exploration_summary(sigma_rad: np.ndarray) -> dict[str, float]:
    """Median, least and largest per-joint exploration noise [act_dim] in radians."""
    return {"median": round(float(np.median(sigma_rad)), 4),
            "min": round(float(sigma_rad.min()), 4), "max": round(float(sigma_rad.max()), 4)}


def save_model(folder: Path, policy: MLPActorCritic, resolved: dict, metrics: dict) -> None:
    save_policy(folder, policy, resolved,
                "# PHC-X motion imitator\n\n"
                "- `policy.pt`: `pdc.models.mlp.MLPActorCritic` state dict (observation normaliser "
                "included); build it with `pdc.train.imitator.load_imitator(folder)`.\n"
                "- `config.json`: the resolved `train_imitator` config, obs/act sizes, git "
                "revision.\n"
                "- `eval_per_clip.json`: success and errors of every clip (deterministic policy).\n"
                f"- success rate {metrics['success_rate']:.3f}, E_mpjpe {metrics['mpjpe_mm']:.1f} "
                f"mm after {metrics['samples']} samples.\n")


def load_imitator(folder: str | Path) -> tuple[MLPActorCritic, dict]:
    """The trained PHC-X policy and its resolved config, from a model folder."""
    return load_policy(folder, "train_imitator", TrainImitatorConfig, make_policy)
