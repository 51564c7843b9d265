"""The ``train_kitchen`` stage's work: the kitchen tasks (search, transport, drawers) from pixels,
warm-started from a visual tabletop policy (docs/kitchen.md).

The policy is the tabletop's (``models/tabletop_<modality>/``) loaded unchanged: the kitchen's
observations and actions are the tabletop's, only the scene and the task differ. The training
scenes rotate across the envs (``envs_per_scene`` in each, one simulator per scene, a
``MultiSceneEnv``); recurrent PPO continues from the warm start (resumable from the checkpoint
folder); the deterministic policy is evaluated on training and test scenes x training and test
objects (and, once before training, the warm start on the training scenes and objects).
With ``nproc`` > 1 (or under torchrun) training is data-parallel over the ranks
(``pdc.rl.distributed``: each rank ``envs_per_scene`` envs per scene, seeded ``seed + rank``);
rank 0 alone evaluates and writes the outputs.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from torch.utils.tensorboard import SummaryWriter

from pdc.data.motionlib import MotionLibrary
from pdc.envs.kitchen import KitchenConfig, KitchenEnv
from pdc.envs.kitchen_scene import build_kitchen_scene
from pdc.envs.latent import LatentActions
from pdc.envs.multi_scene import MultiSceneEnv
from pdc.envs.tabletop_visual import VisualTabletopEnv
from pdc.eval.headline import kitchen_headline, write_metrics
from pdc.eval.kitchen import SPLITS, evaluate_kitchen
from pdc.io import write_json
from pdc.models.visual import VisualActorCritic
from pdc.rl import distributed
from pdc.rl.config import PPOConfig, RunnerConfig
from pdc.scenes.load import read_index
from pdc.sim.factory import make_simulator
from pdc.train.oracle import OutputPaths, train_resumable
from pdc.train.policy_io import copy_history, save_policy
from pdc.train.provenance import git_revision
from pdc.train.resume import check_resumable, input_fingerprints
from pdc.train.tabletop import (evaluator, load_tabletop_policy, log_frames,
                                use_render_backend)

log = logging.getLogger(__name__)


def _kitchen_ppo() -> PPOConfig:
    return PPOConfig(action_sigma=0.36, lr=2e-5, gamma=0.99, clip=0.2, seq_len=16)


@dataclass(frozen=True)
class TrainKitchenConfig:
    """The ``train_kitchen`` params section. ``warm_start`` names the tabletop policy
    (``models/tabletop_<warm_start>/``, the modality); the network comes from that folder."""

    seed: int = 0
    warm_start: str = "stereo"
    envs_per_scene: int = 4         # training envs in each training scene (with nproc > 1
    # the ranks share the kitchens out, when there are at least nproc)
    num_threads: int = 0            # simulation threads per scene; 0 = every CPU
    nproc: int = 1                  # processes (torchrun); > 1: data-parallel PPO
    dist_backend: str = "auto"      # auto | gloo | nccl (docs/distributed.md)
    sim_backend: str = "cpu"  # cpu (MuJoCo C, threads) | warp (MuJoCo Warp: docs/gpu_backend.md)
    sim_device: str = ""      # warp: "cuda:0", "cpu"; empty: per rank's GPU, else Warp's CPU
    render_backend: str = "cpu"  # cpu (OpenGL render pool) | warp (MuJoCo Warp ray caster)
    torch_threads: int = 1
    substeps: int = 4
    eval_envs_per_scene: int = 2
    eval_rounds: int = 1            # evaluation segments per env
    eval_seed: int = 1
    log_frames: int = 4             # agent-view frames to TensorBoard (after training)
    env: KitchenConfig = field(default_factory=KitchenConfig)
    ppo: PPOConfig = field(default_factory=_kitchen_ppo)
    runner: RunnerConfig = field(default_factory=RunnerConfig)


@dataclass(frozen=True)
class KitchenPaths:
    kitchens: Path   # the synth_kitchens folder (index.json, one folder per scene)
    objects: Path
    pregrasps: Path
    motions: Path
    prior: Path      # the PULSE-X model folder
    tabletop: Path   # the visual tabletop model folder (the warm start)


def scene_folders(kitchens: Path, split: str) -> list[Path]:
    """The kitchen folders of ``split`` (``index.json`` order)."""
    if not (Path(kitchens) / "index.json").is_file():
        raise FileNotFoundError(f"{kitchens}/index.json: missing (run `dvc repro "
                                "synth_kitchens`)")
    return [Path(kitchens) / s["id"] for s in read_index(kitchens) if s["split"] == split]


def load_task_inputs(cfg: TrainKitchenConfig, inputs: KitchenPaths
                     ) -> tuple[MotionLibrary, LatentActions | None]:
    """The motion library (standing starts) and the PULSE-X decoder every kitchen env reads,
    loaded once for all the envs a stage builds."""
    for path, stage in ((inputs.motions, "retarget"), (inputs.prior / "pulse.pt", "distill_prior")):
        if not Path(path).is_file():
            raise FileNotFoundError(f"{path}: missing (run `dvc repro {stage}`)")
    latent = LatentActions.load(inputs.prior, basis=cfg.env.latent_basis) \
        if cfg.env.action_space == "latent" else None
    return MotionLibrary.load(inputs.motions), latent


def make_kitchen_env(cfg: TrainKitchenConfig, inputs: KitchenPaths, scene_split: str,
                     object_split: str, envs_per_scene: int, modality: str, size: int,
                     seed: int, max_scenes: int | None = None,
                     shard: tuple[int, int] = (0, 1),
                     loaded: tuple[MotionLibrary, LatentActions | None] | None = None
                     ) -> MultiSceneEnv:
    """Every kitchen of ``scene_split`` (the first ``max_scenes``; with ``shard`` = (rank,
    world) and at least ``world`` kitchens, every ``world``-th from the ``rank``-th) with
    ``envs_per_scene`` envs each, the objects of ``object_split``, the agent's view of
    ``modality`` at ``size`` px; scene k's generator is ``default_rng([seed, k])``.
    ``loaded``: ``load_task_inputs``'s result, read here when None."""
    library, latent = loaded if loaded is not None else load_task_inputs(cfg, inputs)
    folders = scene_folders(inputs.kitchens, scene_split)[:max_scenes]
    rank, world = shard
    if len(folders) >= world > 1:
        folders = folders[rank::world]
    if not folders:
        raise ValueError(f"{inputs.kitchens}/index.json: no {scene_split!r} kitchen")
    env_cfg = dataclasses.replace(cfg.env, num_envs=envs_per_scene, split=object_split)
    envs = []
    for k, folder in enumerate(folders):
        scene = build_kitchen_scene(folder, inputs.objects, inputs.pregrasps, object_split)
        sim = make_simulator(cfg.sim_backend, scene.model, envs_per_scene,
                             substeps=cfg.substeps, num_threads=cfg.num_threads or None,
                             sleep=cfg.env.sleep,
                             device=distributed.sim_device(cfg.sim_backend, cfg.sim_device)
                             or None)
        env = KitchenEnv(env_cfg, scene, library, sim, np.random.default_rng([seed, k]), latent,
                         first_row=k * envs_per_scene)
        use_render_backend(env, cfg)
        envs.append(VisualTabletopEnv(env, modality, size))
    return MultiSceneEnv(envs)


def warm_start(folder: Path, cfg: TrainKitchenConfig) -> tuple[VisualActorCritic, dict]:
    """The tabletop policy of ``folder`` (weights, normalisers) with the kitchen's action std."""
    policy, resolved = load_tabletop_policy(folder)
    modality = resolved["train_tabletop"]["model"]["modality"]
    if modality != cfg.warm_start:
        raise ValueError(f"{folder}: a {modality!r} tabletop policy, but train_kitchen."
                         f"warm_start is {cfg.warm_start!r}")
    policy.action_std.fill_(cfg.ppo.action_sigma)
    policy.train()
    return policy, resolved


def evaluate_splits(cfg: TrainKitchenConfig, inputs: KitchenPaths, policy, modality: str,
                    size: int, splits=SPLITS, loaded=None) -> tuple[dict, list]:
    """``{scenes: {objects: summary}}`` over ``splits`` (a split without kitchens or
    pre-grasps is reported as skipped), and every record (``loaded``: as ``make_kitchen_env``
    takes it, read once here when None)."""
    loaded = loaded if loaded is not None else load_task_inputs(cfg, inputs)
    out: dict = {}
    records: list = []
    for scenes, objects in splits:
        key = (f"{scenes}_scenes", f"{objects}_objects")
        try:
            env = make_kitchen_env(cfg, inputs, scenes, objects, cfg.eval_envs_per_scene,
                                   modality, size, cfg.eval_seed, loaded=loaded)
        except ValueError as exc:  # e.g. no test kitchen, no test pre-grasp
            out.setdefault(key[0], {})[key[1]] = {"skipped": str(exc)}
            continue
        try:
            result = evaluate_kitchen(env, evaluator(policy, env.num_envs), cfg.eval_rounds,
                                      cfg.eval_seed)
        finally:
            env.close()
        out.setdefault(key[0], {})[key[1]] = result["summary"]
        records += [{**r, "scenes": scenes, "objects": objects} for r in result["episodes"]]
    return out, records


@distributed.training_process
def train_kitchen(cfg: TrainKitchenConfig, inputs: KitchenPaths, out: OutputPaths
                  ) -> dict | None:
    """Warm start, train (or resume), evaluate, write the model folder, the details and the
    headline metrics; return the details (None on ranks other than 0, which only train)."""
    main = distributed.is_main()
    rank_cfg = distributed.rank_config(cfg)  # this rank's seed and simulation threads
    policy, tabletop = warm_start(inputs.tabletop, cfg)
    modality, size = policy.cfg.modality, policy.cfg.size
    loaded = load_task_inputs(cfg, inputs)
    env = make_kitchen_env(rank_cfg, inputs, "train", cfg.env.split, cfg.envs_per_scene,
                           modality, size, rank_cfg.seed,
                           shard=(distributed.rank(), distributed.world_size()), loaded=loaded)
    if env.obs_dim != tabletop["obs_dim"] or env.act_dim != tabletop["act_dim"]:
        raise ValueError(f"{inputs.tabletop}: the tabletop policy reads {tabletop['obs_dim']} "
                         f"/ acts {tabletop['act_dim']}, the kitchen gives {env.obs_dim} / "
                         f"{env.act_dim} (train_kitchen.env.action_space and latent_basis "
                         f"must be train_tabletop's)")
    out.checkpoints.mkdir(parents=True, exist_ok=True)
    fingerprints = input_fingerprints({"kitchens": inputs.kitchens, "objects": inputs.objects,
                                       "pregrasps": inputs.pregrasps, "motions": inputs.motions,
                                       "prior": Path(inputs.prior) / "pulse.pt",
                                       "tabletop": Path(inputs.tabletop) / "policy.pt"})
    check_resumable(out.checkpoints, cfg, "train_kitchen", fingerprints)  # before any writing
    before_path = out.checkpoints / "warm_start_metrics.json"
    if main and not before_path.exists():  # the tabletop policy here, before kitchen training
        policy.eval()
        before, _ = evaluate_splits(cfg, inputs, policy, modality, size, SPLITS[:1], loaded)
        write_json(before_path, before)
        policy.train()
    resolved = {"train_kitchen": dataclasses.asdict(cfg),
                "train_tabletop": tabletop["train_tabletop"], "obs_dim": env.obs_dim,
                "act_dim": env.act_dim, "critic_obs_dim": env.critic_obs_dim,
                "scenes": [e.env.scene_name for e in env.envs],
                "inputs": {k: str(v) for k, v in dataclasses.asdict(inputs).items()},
                "input_sha256": fingerprints, "revision": git_revision()}
    runner, train_seconds = train_resumable(env, policy, cfg, "train_kitchen", resolved,
                                            out.checkpoints)
    if not main:
        env.close()
        return None
    with SummaryWriter(str(out.checkpoints / "tensorboard")) as writer:
        env.reset()
        log_frames(writer, env, "agent_view/episode_start", runner.iteration, cfg.log_frames)
    unstable = env.num_unstable
    env.close()

    policy.eval()
    splits, records = evaluate_splits(cfg, inputs, policy, modality, size, loaded=loaded)
    metrics = {**splits, "warm_start": json.loads(before_path.read_text()),
               "modality": modality, "image_size": size, "iterations": runner.iteration,
               "samples": runner.samples, "train_seconds_this_run": round(train_seconds, 1),
               "unstable_resets": unstable}
    write_metrics(out.metrics, metrics, kitchen_headline(metrics), out.details)
    train = splits["train_scenes"]["train_objects"]
    save_policy(out.model_dir, policy, resolved,
                f"# kitchen policy ({modality}, {size} px), warm-started from "
                f"{inputs.tabletop}\n\n"
                "- `policy.pt`: `pdc.models.visual.VisualActorCritic` state dict; build it with "
                "`pdc.train.kitchen.load_kitchen_policy(folder)`.\n"
                "- `config.json`: the resolved `train_kitchen` section, the warm start's "
                "`train_tabletop` section (the network), sizes, scenes, git revision.\n"
                "- `eval_episodes.json`: every evaluation segment (deterministic policy, fixed "
                "seed), with its scene and object split.\n"
                f"- training scenes and objects: Succ_search {train['succ_search']:.3f}, "
                f"Succ_grasp {train['succ_grasp']:.3f}, Succ_traj {train['succ_traj']:.3f}, "
                f"Succ_drawer {train['succ_drawer']:.3f} after {runner.samples} samples.\n")
    write_json(out.model_dir / "eval_episodes.json", records)
    copy_history(out.checkpoints / "history.csv", out.plots)
    return metrics


def load_kitchen_policy(folder: str | Path) -> tuple[VisualActorCritic, dict]:
    """The trained kitchen policy and its resolved config, from a model folder (the network is
    the warm start's, so it loads like a tabletop policy)."""
    return load_tabletop_policy(folder)


__all__ = ["KitchenPaths", "TrainKitchenConfig", "load_kitchen_policy", "make_kitchen_env",
           "train_kitchen"]
