"""The registered evaluation tasks (``pdc.eval.registry``): imitation (PHC-X: every clip),
prior (PULSE-X: the standing check, and its imitation of every clip), tabletop (the state
oracle and every visual modality: Succ, E_pos, by hand and per object, on the training and test
objects). Each reuses the training stage's own env builder and model loader. kitchen (search,
transport, drawers: Succ_search, Succ_grasp, Succ_traj, E_pos, Succ_drawer on training / test
kitchens x training / test objects, per object and per scene; the warm start's name).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import torch

from pdc.config import from_dict
from pdc.data.motionlib import MotionLibrary
from pdc.eval.registry import EvalContext, EvalTask, model_folders, register


# -- imitation ----------------------------------------------------------------------------------
def _imitation_env(teacher: Path, ctx: EvalContext, num_envs: int, absolute: bool = False):
    """The imitation env of a PHC-X model folder's task config (``absolute``: PD-target
    actions, as the prior's decoder gives them), and the motion library."""
    from pdc.train.imitator import model_env
    library = MotionLibrary.load(ctx.inputs.motions)
    env, _ = model_env(teacher, library, num_envs, absolute, seed=ctx.cfg.seed,
                       num_threads=ctx.cfg.num_threads)
    return env, library


def evaluate_imitator(folder: Path, ctx: EvalContext) -> dict:
    """PHC's metrics of the deterministic policy on every clip, and per clip."""
    from pdc.eval.imitation import evaluate_imitation
    from pdc.train.imitator import deterministic, load_imitator
    policy, _ = load_imitator(folder)
    n = max(1, min(ctx.cfg.imitation_envs, MotionLibrary.load(ctx.inputs.motions).num_clips))
    env, _ = _imitation_env(folder, ctx, n)
    try:
        result = evaluate_imitation(env, deterministic(policy))
    finally:
        env.sim.close()
    return {"summary": result["summary"], "per_clip": _per_clip(result["per_clip"])}


def _per_clip(records: list[dict]) -> dict:
    """clip -> its success, frames and errors (``evaluate_imitation``'s per-clip records)."""
    return {r["clip"]: {k: r[k] for k in ("success", "frames", "mpjpe_mm", "g_mpjpe_mm")
                        if k in r} for r in records}


register(EvalTask("imitation", lambda models: model_folders(models, "phc_x"), evaluate_imitator,
                  train_stage="train_imitator"))


# -- prior --------------------------------------------------------------------------------------
def evaluate_prior(folder: Path, ctx: EvalContext) -> dict:
    """The standing check (``pdc.eval.standing``): steps until falling under random latents
    from the prior against random PD targets, in the teacher's imitation env; and PULSE-X's
    imitation (PHC's metrics of ``D(s_p, mu_q(s_p, s_g))`` on every clip, as
    ``distill_prior`` measures it: the teacher's env and termination, absolute actions)."""
    from pdc.envs.latent import LatentActions, split_imitation_obs
    from pdc.eval.imitation import evaluate_imitation
    from pdc.eval.standing import standing_comparison
    from pdc.models.pulse import load_pulse
    from pdc.train.prior import DistillPriorConfig
    resolved = json.loads((folder / "config.json").read_text())
    cfg = from_dict(DistillPriorConfig, resolved["distill_prior"], f"{folder}/config.json")
    teacher = Path(resolved.get("teacher", ""))
    if not (teacher / "config.json").is_file():
        teacher = ctx.models / "phc_x"
    env, library = _imitation_env(teacher, ctx, ctx.cfg.standing_envs, absolute=True)
    try:
        standing = standing_comparison(env, LatentActions.load(folder), library, cfg.standing,
                                       torch.Generator().manual_seed(ctx.cfg.seed))
    finally:
        env.sim.close()
    model, _ = load_pulse(folder)
    env, _ = _imitation_env(teacher, ctx, max(1, min(ctx.cfg.imitation_envs, library.num_clips)),
                            absolute=True)
    try:
        result = evaluate_imitation(env, lambda obs: model(*split_imitation_obs(obs)))
    finally:
        env.sim.close()
    return {"standing": standing, "summary": result["summary"],
            "per_clip": _per_clip(result["per_clip"])}


register(EvalTask("prior", lambda models: model_folders(models, "pulse_x", "pulse.pt"),
                  evaluate_prior, train_stage="distill_prior"))


# -- tabletop -----------------------------------------------------------------------------------
def load_tabletop_model(folder: Path):
    """(policy, training config, visual?) of a tabletop model folder: the state oracle
    (``train_oracle``) or a visual policy (``train_tabletop``)."""
    from pdc.train.oracle import TrainOracleConfig, load_oracle
    from pdc.train.tabletop import TrainTabletopConfig, load_tabletop_policy
    config = Path(folder) / "config.json"
    if not config.is_file():
        raise FileNotFoundError(f"{folder}: no config.json (not a model folder; run `dvc repro "
                                "train_oracle` or `dvc repro train_tabletop`)")
    resolved = json.loads(config.read_text())
    if "train_tabletop" in resolved:
        policy, resolved = load_tabletop_policy(folder)
        return policy, from_dict(TrainTabletopConfig, resolved["train_tabletop"]), True
    if "train_oracle" in resolved:
        policy, resolved = load_oracle(folder)
        return policy, from_dict(TrainOracleConfig, resolved["train_oracle"]), False
    raise ValueError(f"{config}: neither a train_oracle nor a train_tabletop model")


def tabletop_env(cfg, visual: bool, split: str, num_envs: int, ctx: EvalContext):
    """The model's tabletop env (its task config) on ``split``'s objects, ``num_envs`` envs;
    the visual env for a visual policy."""
    from pdc.envs.tabletop_visual import VisualTabletopEnv
    from pdc.train.oracle import make_tabletop_env
    env = make_tabletop_env(dataclasses.replace(cfg.env, split=split), num_envs, cfg.substeps,
                            ctx.cfg.num_threads, ctx.cfg.seed, ctx.inputs)
    return VisualTabletopEnv(env, cfg.model.modality, cfg.model.size) if visual else env


def _actor(policy, visual: bool, num_envs: int):
    from pdc.train.oracle import deterministic
    from pdc.train.tabletop import evaluator
    return evaluator(policy, num_envs) if visual else deterministic(policy)


def _close(env) -> None:
    env.close()
    env.sim.close()


def evaluate_tabletop_model(folder: Path, ctx: EvalContext) -> dict:
    """Succ, E_pos, by hand and per object on each split (``ctx.cfg.splits``), one episode per
    env from the fixed seed; a split without pre-grasps is ``not run`` with the reason."""
    from pdc.eval.tabletop import evaluate_tabletop
    policy, cfg, visual = load_tabletop_model(folder)
    n = ctx.cfg.visual_episodes if visual else ctx.cfg.episodes
    out = {"kind": "visual" if visual else "state",
           "modality": cfg.model.modality if visual else "state",
           "image_size": cfg.model.size if visual else None,
           "action_space": cfg.env.action_space, "splits": {}}
    for split in ctx.cfg.splits:
        try:
            env = tabletop_env(cfg, visual, split, n, ctx)
        except ValueError as exc:  # e.g. no pre-grasp of this split
            out["splits"][split] = {"status": "not run", "reason": str(exc)}
            continue
        try:
            result = evaluate_tabletop(env, _actor(policy, visual, n), rounds=1,
                                       seed=ctx.cfg.seed)
        finally:
            _close(env)
        out["splits"][split] = {"status": "ok", **result["summary"]}
    return out


def tabletop_recording(folder: Path, ctx: EvalContext, split: str = "train"):
    """One env of the model's tabletop task on ``split``, its deterministic policy and view."""
    from pdc.eval.record import Recording
    from pdc.eval.tabletop_recording import TabletopView
    policy, cfg, visual = load_tabletop_model(folder)
    env = tabletop_env(cfg, visual, split, 1, ctx)
    base = env.env if visual else env
    view = (TabletopView(base, cfg.model.modality, cfg.model.size) if visual
            else TabletopView(base, "stereo", 80))
    return Recording(env=env, policy=_actor(policy, visual, 1), view=view,
                     fps=1.0 / base.sim.dt, close=lambda: _close(env), name=Path(folder).name)


register(EvalTask("tabletop", lambda models: model_folders(models, "tabletop_*"),
                  evaluate_tabletop_model, tabletop_recording,
                  train_stage="train_oracle / train_tabletop"))


# -- kitchen ------------------------------------------------------------------------------------
def _kitchen(folder: Path, ctx: EvalContext):
    """(policy, kitchen config for evaluation, paths) of a kitchen model folder."""
    from pdc.train.kitchen import KitchenPaths, TrainKitchenConfig, load_kitchen_policy
    policy, resolved = load_kitchen_policy(folder)
    cfg = from_dict(TrainKitchenConfig, resolved["train_kitchen"], f"{folder}/config.json")
    cfg = dataclasses.replace(cfg, eval_envs_per_scene=ctx.cfg.kitchen_envs_per_scene,
                              eval_rounds=1, eval_seed=ctx.cfg.seed,
                              num_threads=ctx.cfg.num_threads)
    paths = KitchenPaths(kitchens=ctx.kitchens, objects=ctx.inputs.objects,
                         pregrasps=ctx.inputs.pregrasps, motions=ctx.inputs.motions,
                         prior=ctx.inputs.prior, tabletop=Path(folder))
    return policy, cfg, paths


def evaluate_kitchen_model(folder: Path, ctx: EvalContext) -> dict:
    """The paper's Table 2 metrics on each (kitchens, objects) split pair of ``ctx.cfg.splits``
    (a pair without kitchens or pre-grasps is skipped with the reason)."""
    from pdc.train.kitchen import evaluate_splits
    policy, cfg, paths = _kitchen(folder, ctx)
    pairs = [(a, b) for a in ctx.cfg.splits for b in ctx.cfg.splits]
    splits, _ = evaluate_splits(cfg, paths, policy, policy.cfg.modality, policy.cfg.size, pairs)
    return {"splits": splits, "warm_start": cfg.warm_start}  # tabletop_<warm_start>: its start


def kitchen_recording(folder: Path, ctx: EvalContext, split: str = "train"):
    """One env in the first kitchen of ``split`` (its objects too), the deterministic policy and
    its view."""
    from pdc.eval.record import Recording
    from pdc.eval.tabletop_recording import TabletopView
    from pdc.train.kitchen import make_kitchen_env
    from pdc.train.tabletop import evaluator
    policy, cfg, paths = _kitchen(folder, ctx)
    env = make_kitchen_env(cfg, paths, split, split, 1, policy.cfg.modality, policy.cfg.size,
                           ctx.cfg.seed, max_scenes=1).envs[0]
    view = TabletopView(env.env, policy.cfg.modality, policy.cfg.size)
    return Recording(env=env, policy=evaluator(policy, 1), view=view, fps=1.0 / env.sim.dt,
                     close=lambda: _close(env), name=Path(folder).name)


register(EvalTask("kitchen", lambda models: model_folders(models, "kitchen"),
                  evaluate_kitchen_model, kitchen_recording, train_stage="train_kitchen"))
