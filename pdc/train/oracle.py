"""The ``train_oracle`` stage's work: the tabletop task from privileged state (the paper's
Omnigrasp-style baseline), an MLP policy acting in the frozen PULSE-X latent space.

Trains in the checkpoint folder (resumable), evaluates the deterministic policy on fixed seeds
before (once) and after training, writes the model folder (weights, resolved config, git
revision) and the metrics. ``make_tabletop_env`` is shared with the visual tabletop stage.
With ``nproc`` > 1 (or under torchrun) training is data-parallel PPO over the ranks
(``pdc.rl.distributed``; each rank ``num_envs`` envs seeded ``seed + rank``); rank 0 alone
evaluates and writes the outputs.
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

from pdc.data.motionlib import MotionLibrary
from pdc.envs.latent import LatentActions
from pdc.envs.tabletop import TabletopConfig, TabletopEnv
from pdc.envs.tabletop_scene import build_tabletop_scene
from pdc.eval.headline import tabletop_headline, write_metrics
from pdc.eval.tabletop import evaluate_tabletop
from pdc.io import write_json
from pdc.models.mlp import MLPActorCritic
from pdc.rl import distributed
from pdc.rl.config import MLPConfig, PPOConfig, RunnerConfig
from pdc.rl.runner import Runner
from pdc.sim.factory import make_simulator
from pdc.train.demo_learning import DemoConfig, learn_from_demos
from pdc.train.policy_io import copy_history, load_policy, save_policy
from pdc.train.provenance import git_revision
from pdc.train.resume import (CheckpointMismatch, check_resumable, fingerprint,
                              input_fingerprints)

log = logging.getLogger(__name__)


def _oracle_ppo() -> PPOConfig:
    return PPOConfig(action_sigma=0.36, lr=2e-5, gamma=0.99, clip=0.2)


@dataclass(frozen=True)
class TrainOracleConfig:
    """The ``train_oracle`` params section."""

    seed: int = 0
    num_envs: int = 16        # per process (nproc x num_envs in all)
    num_threads: int = 0      # simulation threads; 0 = every CPU of this process
    nproc: int = 1            # processes (torchrun --nproc-per-node); > 1: data-parallel PPO
    dist_backend: str = "auto"  # auto (gloo; cpu:gloo,cuda:nccl with CUDA) | gloo | nccl
    sim_backend: str = "cpu"  # cpu (MuJoCo C, threads) | warp (MuJoCo Warp: docs/gpu_backend.md)
    sim_device: str = ""      # warp: "cuda:0", "cpu"; empty: per rank's GPU, else Warp's CPU
    torch_threads: int = 1    # intra-op threads for the networks (0: torch's default)
    substeps: int = 4         # physics steps (120 Hz) per policy step (30 Hz)
    eval_rounds: int = 2      # evaluation episodes per env (before and after training)
    eval_seed: int = 1
    init_mean_pose: bool = True  # joint actions only: start the policy at a standing pose
    env: TabletopConfig = field(default_factory=TabletopConfig)
    model: MLPConfig = field(default_factory=MLPConfig)
    ppo: PPOConfig = field(default_factory=_oracle_ppo)
    runner: RunnerConfig = field(default_factory=RunnerConfig)
    demos: DemoConfig = field(default_factory=DemoConfig)  # learning from plan_demos' episodes


@dataclass(frozen=True)
class TabletopPaths:
    """Inputs of a tabletop training stage (the scene, objects, pre-grasps, library, prior)."""

    scene: Path
    objects: Path
    pregrasps: Path
    motions: Path
    prior: Path

    @classmethod
    def mini(cls) -> "TabletopPaths":
        """The pipeline's own paths (as dvc.yaml passes them), for tools run by hand."""
        return cls(scene=Path("data/processed/kitchens/tabletop"),
                   objects=Path("data/processed/objects"),
                   pregrasps=Path("data/processed/pregrasps/pregrasps.npz"),
                   motions=Path("data/processed/motions/motions.npz"),
                   prior=Path("models/pulse_x"))

    @classmethod
    def from_args(cls, args) -> "TabletopPaths":
        """From the flags of ``add_input_flags``."""
        return cls(scene=Path(args.scene), objects=Path(args.objects),
                   pregrasps=Path(args.pregrasps), motions=Path(args.motions),
                   prior=Path(args.prior))

    @classmethod
    def from_config(cls, config: dict, named: dict | None = None) -> "TabletopPaths":
        """From a checkpoint's or a model folder's config (its ``inputs``), the paths in
        ``named`` replacing those; ValueError naming the inputs neither gives."""
        given = {**{k: Path(v) for k, v in config.get("inputs", {}).items()},
                 **{k: Path(v) for k, v in (named or {}).items()}}
        missing = [f.name for f in dataclasses.fields(cls) if f.name not in given]
        if missing:
            raise ValueError(f"no {', '.join(missing)} in its config")
        return cls(**{f.name: given[f.name] for f in dataclasses.fields(cls)})


def add_input_flags(parser) -> None:
    """The inputs every tabletop training stage reads, as argparse flags (defaults: the
    dvc.yaml paths, ``TabletopPaths.mini``)."""
    d = TabletopPaths.mini()
    parser.add_argument("--scene", default=str(d.scene))
    parser.add_argument("--objects", default=str(d.objects))
    parser.add_argument("--pregrasps", default=str(d.pregrasps))
    parser.add_argument("--motions", default=str(d.motions))
    parser.add_argument("--prior", default=str(d.prior), help="the PULSE-X model folder")


@dataclass(frozen=True)
class OutputPaths:
    checkpoints: Path  # persistent: checkpoints, TensorBoard events, history.csv
    model_dir: Path
    metrics: Path  # the headline (DVC metrics: pdc.eval.headline)
    plots: Path  # training curve CSV (DVC plots)
    details: Path | None = None  # every figure; default: beside metrics, <name>_details.json


def make_tabletop_env(env_cfg: TabletopConfig, num_envs: int, substeps: int, num_threads: int,
                      seed: int, inputs: TabletopPaths, sim_backend: str = "cpu",
                      sim_device: str = "") -> TabletopEnv:
    """The tabletop env of ``env_cfg`` (its split's objects) over the ``sim_backend``
    simulator (``pdc.sim.factory``)."""
    for path, stage in ((inputs.motions, "retarget"), (inputs.prior / "pulse.pt", "distill_prior")):
        if not Path(path).is_file():
            raise FileNotFoundError(f"{path}: missing (run `dvc repro {stage}`)")
    scene = build_tabletop_scene(inputs.scene, inputs.objects, inputs.pregrasps, env_cfg.split)
    library = MotionLibrary.load(inputs.motions)
    latent = LatentActions.load(inputs.prior, basis=env_cfg.latent_basis) \
        if env_cfg.action_space == "latent" else None
    sim = make_simulator(sim_backend, scene.model, num_envs, substeps=substeps,
                         num_threads=num_threads or None, sleep=env_cfg.sleep,
                         device=distributed.sim_device(sim_backend, sim_device) or None)
    cfg = dataclasses.replace(env_cfg, num_envs=num_envs)
    return TabletopEnv(cfg, scene, library, sim, np.random.default_rng(seed), latent)


def train_resumable(env, policy, cfg, section: str, resolved: dict,
                    checkpoints: Path, prepare=None) -> tuple[Runner, float]:
    """PPO on ``env`` with ``cfg.ppo`` / ``cfg.runner`` in ``checkpoints`` (checkpoints,
    TensorBoard, history.csv), continuing the newest checkpoint there (the caller has checked
    its params with ``check_resumable`` before writing anything there); ``prepare(runner)``
    runs before the first iteration. The runner and this run's training seconds."""
    try:
        runner = Runner(env, policy, cfg.ppo, cfg.runner, checkpoints,
                        log_dir=checkpoints / "tensorboard",
                        history_path=checkpoints / "history.csv", config=resolved,
                        device=getattr(env, "device", "cpu"))
    except (RuntimeError, KeyError, ValueError) as exc:
        raise CheckpointMismatch(f"{checkpoints}: cannot resume from this checkpoint "
                                 f"folder ({exc}); delete the folder to start over") from exc
    if runner.resumed_from:
        log.info("resumed from %s (iteration %d, %d samples)", runner.resumed_from,
                 runner.iteration, runner.samples)
    if prepare is not None:
        prepare(runner)
    start = time.perf_counter()
    runner.learn()
    return runner, time.perf_counter() - start


def make_policy(cfg: TrainOracleConfig, obs_dim: int, act_dim: int) -> MLPActorCritic:
    generator = torch.Generator().manual_seed(cfg.seed)
    return MLPActorCritic.from_configs(obs_dim, act_dim, cfg.model, cfg.ppo, generator=generator)


def deterministic(policy):
    return lambda obs: policy.action_mean(obs)


def tabletop_fingerprints(inputs: TabletopPaths) -> dict[str, str]:
    """What a tabletop stage's checkpoints were trained on (``check_resumable``): the scene,
    objects, pre-grasps, library and the prior's weights."""
    return input_fingerprints({"scene": inputs.scene, "objects": inputs.objects,
                               "pregrasps": inputs.pregrasps, "motions": inputs.motions,
                               "prior": Path(inputs.prior) / "pulse.pt"})


@distributed.training_process
def train_oracle(cfg: TrainOracleConfig, inputs: TabletopPaths, out: OutputPaths,
                 demos: Path | None = None) -> dict | None:
    """Train (or resume), evaluate, write the model folder, the details and the headline
    metrics; return the details (None on ranks other than 0, which only train). ``demos``:
    ``plan_demos``' dataset, read where ``cfg.demos`` learns from it
    (``pdc.train.demo_learning``)."""
    main = distributed.is_main()
    rank_cfg = distributed.rank_config(cfg)  # this rank's seed and simulation threads
    env = make_tabletop_env(cfg.env, cfg.num_envs, cfg.substeps, rank_cfg.num_threads,
                            rank_cfg.seed, inputs, cfg.sim_backend, cfg.sim_device)
    policy = make_policy(cfg, env.obs_dim, env.act_dim)
    if cfg.env.action_space == "joints" and cfg.init_mean_pose:
        policy.set_action_bias(torch.from_numpy(env.mean_pose_action()).float())
    policy.to(env.device)  # env.device_resident: the learner beside the simulation (a GPU)
    out.checkpoints.mkdir(parents=True, exist_ok=True)
    fingerprints = tabletop_fingerprints(inputs)
    if cfg.demos.used:
        if demos is None or not Path(demos).is_file():
            raise FileNotFoundError(f"{demos}: train_oracle.demos learns from demonstrations; "
                                    "missing (run `dvc repro plan_demos`)")
        fingerprints["demos"] = fingerprint(Path(demos))
    check_resumable(out.checkpoints, cfg, "train_oracle", fingerprints)  # before any writing
    untrained_path = out.checkpoints / "untrained_metrics.json"
    if main and not untrained_path.exists():  # measured once, before training, to compare
        result = evaluate_tabletop(env, deterministic(policy), cfg.eval_rounds, cfg.eval_seed)
        write_json(untrained_path, result["summary"])
    resolved = {"train_oracle": dataclasses.asdict(cfg), "obs_dim": env.obs_dim,
                "act_dim": env.act_dim, "objects": env.scene.grasps.objects,
                "inputs": {k: str(v) for k, v in dataclasses.asdict(inputs).items()},
                "input_sha256": fingerprints, "revision": git_revision()}
    bc, prepare = learn_from_demos(policy, demos, cfg.demos, env, cfg.seed, out.checkpoints) \
        if cfg.demos.used else ({}, None)
    runner, train_seconds = train_resumable(env, policy, cfg, "train_oracle", resolved,
                                            out.checkpoints, prepare)
    if not main:
        env.close()
        env.sim.close()
        return None

    policy.eval()
    result = evaluate_tabletop(env, deterministic(policy), cfg.eval_rounds, cfg.eval_seed)
    metrics = {**result["summary"], "untrained": json.loads(untrained_path.read_text()),
               "iterations": runner.iteration, "samples": runner.samples,
               "train_seconds_this_run": round(train_seconds, 1),
               "unstable_resets": env.sim.num_unstable, **bc}
    write_outputs(out, policy, resolved, metrics, result["episodes"],
                  "# tabletop state oracle\n\n"
                  "- `policy.pt`: the policy's state dict (observation normaliser included); "
                  "build it with `pdc.train.oracle.load_oracle(folder)`.\n"
                  "- `config.json`: the resolved params section, obs/act sizes, objects, git "
                  "revision.\n")
    env.close()
    env.sim.close()
    return metrics


def write_outputs(out: OutputPaths, policy, resolved: dict, metrics: dict, episodes: list,
                  readme_head: str) -> None:
    """A tabletop stage's outputs: the details (``metrics``) and the headline metrics
    (``pdc.eval.headline.tabletop_headline``), the model folder (``readme_head`` then the
    evaluation lines of its README), the evaluation episodes and the training curve."""
    write_metrics(out.metrics, metrics, tabletop_headline(metrics), out.details)
    save_policy(out.model_dir, policy, resolved, readme_head +
                "- `eval_episodes.json`: every evaluation episode (deterministic policy, fixed "
                "seed).\n"
                f"- success rate {metrics['success_rate']:.3f}, pre-grasp distance at contact "
                f"start {metrics['pregrasp_distance_m']:.3f} m after {metrics['samples']} "
                "samples.\n")
    write_json(out.model_dir / "eval_episodes.json", episodes)
    copy_history(out.checkpoints / "history.csv", out.plots)


def load_oracle(folder: str | Path) -> tuple[MLPActorCritic, dict]:
    """The trained state oracle and its resolved config, from a model folder."""
    return load_policy(folder, "train_oracle", TrainOracleConfig, make_policy)
