"""The ``plan_demos`` stage's work: whole tabletop episodes planned in the simulator on the
training objects, the demonstrations the state oracle learns from (docs/plan.md).

The task is the oracle's (``train_oracle.env``: its objects, observation and action space), so
the recorded observations and actions are the oracle's own. Each demonstration starts from a
start of its own seed; ``per_object`` starts per training object are taken in seed order.
Finished demonstrations are kept one file each in the work folder (a DVC ``persist`` output),
in a subfolder named by the fingerprint of the params and the inputs, so an interrupted run
resumes and a run under other params never mixes with (or deletes) another's. The dataset
(``demos.npz``) is written from those files at the end (the stage writes ``stats.json``, the
summary and config, beside it).

``demos.npz`` (T steps in all over E episodes):
  obs [T, obs_dim] float32, actions [T, act_dim] float32, rewards [T] float32,
  episode [T] int64 (the episode of each step), step [T] int64 (its control step),
  start_seed [E] int64, object [E] str, hands [E] str, picked, success [E] bool,
  pregrasp_distance_m [E] float64, env_steps [E] int64, seconds [E] float64.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pdc.config import from_dict
from pdc.envs.tabletop import TabletopConfig
from pdc.plan.config import PlannerConfig
from pdc.plan.episode import Demo, plan_episode, start_episode
from pdc.plan.mpc import Planner

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlanDemosConfig:
    """The ``plan_demos`` params section."""

    seed: int = 0
    per_object: int = 1        # demonstrations per training object
    num_threads: int = 0       # simulation threads; 0 = every CPU of this process
    substeps: int = 4          # physics steps per control step (as train_oracle's)
    planner: PlannerConfig = field(default_factory=PlannerConfig)


def load_configs(params: dict) -> tuple[PlanDemosConfig, TabletopConfig]:
    """The ``plan_demos`` section and the task it plans (``train_oracle.env``) of a params
    mapping (``pdc.config.load_params``); unknown keys raise naming the section."""
    return (from_dict(PlanDemosConfig, params.get("plan_demos"), "plan_demos"),
            from_dict(TabletopConfig, (params.get("train_oracle") or {}).get("env"),
                      "train_oracle.env"))


def make_planner(env_cfg: TabletopConfig, cfg: PlanDemosConfig, inputs, make_env):
    """(the one-env episode env, the ``Planner`` over its own planning env) for the task
    ``env_cfg``; ``make_env(env_cfg, num_envs, substeps, threads, seed, inputs)`` builds a
    ``TabletopEnv`` (``pdc.train.oracle.make_tabletop_env``). The planning env scores plans
    by the planner's reward terms."""
    p = cfg.planner
    episode_env = make_env(env_cfg, 1, cfg.substeps, 1, cfg.seed, inputs)
    plan_cfg = dataclasses.replace(env_cfg, rewards=p.rewards)
    planning_env = make_env(plan_cfg, p.samples, cfg.substeps, cfg.num_threads, cfg.seed, inputs)
    return episode_env, Planner(planning_env, p, np.random.default_rng(cfg.seed))


def choose_starts(env, per_object: int, seed: int, max_tries: int = 100000) -> list[int]:
    """``per_object`` start seeds per object of ``env``'s split: the first seeds from
    ``seed * max_tries`` whose start puts that object on the table (in seed order)."""
    objects = env.scene.grasps.objects
    counts = dict.fromkeys(range(len(objects)), 0)
    starts = []
    for s in range(seed * max_tries, (seed + 1) * max_tries):
        if all(c >= per_object for c in counts.values()):
            break
        start_episode(env, s)
        o = int(env.obj[0])
        if counts[o] < per_object:
            counts[o] += 1
            starts.append(s)
    else:
        raise RuntimeError(f"no {per_object} starts per object within {max_tries} seeds")
    return starts


def run_key(cfg: PlanDemosConfig, env_cfg: TabletopConfig, fingerprints: dict) -> str:
    """The work subfolder's name: a hash of the params that shape a demonstration and the
    inputs' fingerprints (``num_threads`` leaves results unchanged and is left out)."""
    what = {"plan": dataclasses.asdict(dataclasses.replace(cfg, num_threads=0)),
            "env": dataclasses.asdict(env_cfg), "inputs": fingerprints}
    return hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()[:16]


def save_demo(path: Path, demo: Demo) -> None:
    """One demonstration as ``.npz`` (written to a temporary name, then renamed)."""
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, obs=demo.obs, actions=demo.actions, rewards=demo.rewards,
                        start_seed=demo.start_seed, env_steps=demo.env_steps,
                        seconds=demo.seconds, record=json.dumps(demo.record))
    tmp.replace(path)


def load_demo(path: Path) -> Demo:
    try:
        with np.load(path) as d:
            return Demo(obs=d["obs"], actions=d["actions"], rewards=d["rewards"],
                        start_seed=int(d["start_seed"]), record=json.loads(str(d["record"])),
                        env_steps=int(d["env_steps"]), seconds=float(d["seconds"]))
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable demonstration ({exc}); delete it to plan "
                         "that episode again") from exc


def plan_demos(cfg: PlanDemosConfig, env_cfg: TabletopConfig, inputs, make_env,
               fingerprints: dict, work: Path, log_fn=log.info) -> list[Demo]:
    """Plan (or load the finished) demonstrations into ``work/<run_key>/``; every one, in
    start order."""
    folder = Path(work) / run_key(cfg, env_cfg, fingerprints)
    folder.mkdir(parents=True, exist_ok=True)
    episode_env, planner = make_planner(env_cfg, cfg, inputs, make_env)
    try:
        starts = choose_starts(episode_env, cfg.per_object, cfg.seed)
        demos = []
        for k, s in enumerate(starts):
            path = folder / f"demo_{k:04d}.npz"
            if path.is_file():
                demos.append(load_demo(path))
                continue
            planner.rng = np.random.default_rng([cfg.seed, s])
            demo = plan_episode(episode_env, planner, s)
            save_demo(path, demo)
            demos.append(demo)
            r = demo.record
            log_fn(f"demo {k + 1}/{len(starts)} ({r['object']}, {r['hands']}): picked "
                   f"{bool(r['picked'])}, success {bool(r['success'])}, pre-grasp "
                   f"{r['pregrasp_distance_m']:.3f} m, {demo.env_steps} env-steps, "
                   f"{demo.seconds:.1f} s")
    finally:
        for env in (episode_env, planner.env):
            env.close()
            env.sim.close()
    return demos


def summarize_demos(demos: list[Demo]) -> dict:
    """Counts, rates and costs, overall and per object."""
    def rates(ds):
        rec = [d.record for d in ds]
        return {"demos": len(ds),
                "lift_rate": float(np.mean([r["picked"] for r in rec])) if rec else None,
                "success_rate": float(np.mean([r["success"] for r in rec])) if rec else None,
                "pregrasp_distance_m": float(np.nanmean([r["pregrasp_distance_m"]
                                                         for r in rec])) if rec else None,
                "env_steps_per_demo": float(np.mean([d.env_steps for d in ds])) if ds else None,
                "seconds_per_demo": float(np.mean([d.seconds for d in ds])) if ds else None}
    names = sorted({d.record["object"] for d in demos})
    return {**rates(demos), "steps": int(sum(len(d.actions) for d in demos)),
            "per_object": {n: rates([d for d in demos if d.record["object"] == n])
                           for n in names}}


def write_dataset(out: Path, demos: list[Demo]) -> None:
    """``out/demos.npz`` (module docstring)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rec = [d.record for d in demos]
    np.savez_compressed(
        out / "demos.npz",
        obs=np.concatenate([d.obs for d in demos]),
        actions=np.concatenate([d.actions for d in demos]),
        rewards=np.concatenate([d.rewards for d in demos]),
        episode=np.concatenate([np.full(len(d.actions), i) for i, d in enumerate(demos)]),
        step=np.concatenate([np.arange(len(d.actions)) for d in demos]),
        start_seed=np.array([d.start_seed for d in demos], np.int64),
        object=np.array([r["object"] for r in rec]), hands=np.array([r["hands"] for r in rec]),
        picked=np.array([bool(r["picked"]) for r in rec]),
        success=np.array([bool(r["success"]) for r in rec]),
        pregrasp_distance_m=np.array([r["pregrasp_distance_m"] for r in rec], np.float64),
        env_steps=np.array([d.env_steps for d in demos], np.int64),
        seconds=np.array([d.seconds for d in demos], np.float64))


def load_dataset(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a ``demos.npz`` (module docstring); a clear error naming a bad file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing (run `dvc repro plan_demos`)")
    need = ("obs", "actions", "episode", "picked", "success")
    try:
        with np.load(path) as d:
            out = {k: d[k] for k in d.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable demonstrations file ({exc})") from exc
    missing = [k for k in need if k not in out]
    if missing:
        raise ValueError(f"{path}: no {', '.join(missing)} (not a plan_demos dataset)")
    return out

