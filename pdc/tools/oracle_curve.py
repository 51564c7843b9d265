"""The tabletop policies' figures checkpoint by checkpoint, and on both object splits.

Used by the long runs of the state oracle (``python -m pdc.tools.cpu_run train_oracle``) and of
the visual policy (``... train_tabletop``): every kept checkpoint's policy runs the stage's own
evaluation (deterministic actions, ``eval_rounds`` episodes per env from ``eval_seed``; the
visual policy's hidden state carried) on the training objects; the final policy runs it on the
``train`` and the ``test`` objects.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from tqdm import tqdm

from pdc.config import from_dict
from pdc.eval.tabletop import evaluate_tabletop
from pdc.rl.checkpoint import list_checkpoints, load_checkpoint
from pdc.train.oracle import (TabletopPaths, TrainOracleConfig, deterministic, load_oracle,
                              make_policy, make_tabletop_env)
from pdc.train import tabletop as visual

CURVE_KEYS = ("success_rate", "pick_rate", "epos_mm", "pregrasp_distance_m",
              "pregrasp_distance_median_m", "min_pregrasp_distance_m")


def _env(cfg: TrainOracleConfig, inputs: TabletopPaths, split: str):
    env_cfg = dataclasses.replace(cfg.env, split=split)
    return make_tabletop_env(env_cfg, cfg.num_envs, cfg.substeps, cfg.num_threads, cfg.seed,
                             inputs, cfg.sim_backend, cfg.sim_device)


def _visual_env(cfg: visual.TrainTabletopConfig, inputs: TabletopPaths, split: str):
    return visual.make_visual_env(dataclasses.replace(cfg, env=dataclasses.replace(
        cfg.env, split=split)), inputs)


def _close(env) -> None:
    env.close()
    env.sim.close()


def evaluate_checkpoints(checkpoints: Path, inputs: TabletopPaths,
                         stage: str = "train_oracle") -> list[dict]:
    """[{iteration, samples, success_rate, pick_rate, epos_mm, the pre-grasp distances}] of
    every kept checkpoint in ``checkpoints``, on the training objects; ``stage``:
    ``train_oracle`` (the state oracle) or ``train_tabletop`` (the visual policy)."""
    found = list_checkpoints(checkpoints)
    if not found:
        raise SystemExit(f"{checkpoints}: no checkpoints")
    section = load_checkpoint(found[0][1])["config"][stage]
    if stage == "train_oracle":
        cfg = from_dict(TrainOracleConfig, section, "checkpoint config")
        env = _env(cfg, inputs, cfg.env.split)
        policy = make_policy(cfg, env.obs_dim, env.act_dim)
        act = lambda: deterministic(policy)  # noqa: E731
    elif stage == "train_tabletop":
        cfg = from_dict(visual.TrainTabletopConfig, section, "checkpoint config")
        env = _visual_env(cfg, inputs, cfg.env.split)
        policy = visual.make_policy(cfg, env.obs_dim, env.act_dim, env.critic_obs_dim)
        act = lambda: visual.evaluator(policy, env.num_envs)  # noqa: E731  (fresh hidden)
    else:
        raise ValueError(f"no tabletop curve for stage {stage!r}")
    rows = []
    try:
        for _, path in tqdm(found, desc="evaluate", unit="ckpt"):
            state = load_checkpoint(path)
            policy.load_state_dict(state["ppo"]["model"])
            policy.eval()
            s = evaluate_tabletop(env, act(), cfg.eval_rounds, cfg.eval_seed)["summary"]
            rows.append({"iteration": state["iteration"], "samples": state["samples"],
                         **{k: s[k] for k in CURVE_KEYS}})
    finally:
        _close(env)
    return rows


def evaluate_splits(cfg: TrainOracleConfig, inputs: TabletopPaths, model_dir: Path) -> dict:
    """{"train": summary, "test": summary} of the oracle in ``model_dir`` (each summary:
    ``pdc.eval.tabletop.summarize``, per object included)."""
    policy, _ = load_oracle(model_dir)
    out = {}
    for split in ("train", "test"):
        env = _env(cfg, inputs, split)
        try:
            out[split] = evaluate_tabletop(env, deterministic(policy), cfg.eval_rounds,
                                           cfg.eval_seed)["summary"]
        finally:
            _close(env)
    return out


def evaluate_visual_splits(cfg: visual.TrainTabletopConfig, inputs: TabletopPaths,
                           model_dir: Path) -> dict:
    """``evaluate_splits`` for the visual policy in ``model_dir``."""
    policy, _ = visual.load_tabletop_policy(model_dir)
    policy.eval()
    out = {}
    for split in ("train", "test"):
        env = _visual_env(cfg, inputs, split)
        try:
            out[split] = evaluate_tabletop(env, visual.evaluator(policy, env.num_envs),
                                           cfg.eval_rounds, cfg.eval_seed)["summary"]
        finally:
            _close(env)
    return out


def panel(ax, x: list, rows: list[dict], xlabel: str) -> None:
    """The median and mean pre-grasp distance at contact start (m, left axis) and the
    pick-up and success rates (%, right axis) of ``rows`` against ``x``."""
    ax.plot(x, [r["pregrasp_distance_median_m"] for r in rows], "o-", color="tab:blue",
            label="median pre-grasp distance")
    ax.plot(x, [r["pregrasp_distance_m"] for r in rows], "s--", color="tab:cyan",
            label="mean pre-grasp distance")
    ax.axhline(0.10, color="gray", lw=0.8, ls=":")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("distance at contact start (m)")
    ax.set_ylim(bottom=0)
    ax.legend(loc="upper left", fontsize=8)
    ax2 = ax.twinx()
    ax2.plot(x, [100 * r["pick_rate"] for r in rows], "^-", color="tab:orange",
             label="pick-up rate")
    ax2.plot(x, [100 * r["success_rate"] for r in rows], "v-", color="tab:green",
             label="success rate")
    ax2.set_ylabel("rate (%)")
    ax2.set_ylim(-2, 102)
    ax2.legend(loc="upper right", fontsize=8)
