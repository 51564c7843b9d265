"""Imitation metrics (PHC's): every clip from its first frame with the deterministic policy.

- success: the mean body-position error never exceeds 0.5 m during the clip (an env that
  crosses it has failed and stops there);
- E_g-mpjpe: mean global body-position error, mm; E_mpjpe: the same relative to the root, mm;
- E_vel: mean error of per-frame body displacement, mm/frame; E_acc: of per-frame second
  differences, mm/frame^2.
Errors are averaged over each clip's simulated frames, then over clips.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch
from array_api_compat import array_namespace

from pdc.envs.arrays import host

FAIL_DISTANCE = 0.5  # m, mean over bodies


def clip_errors(sim_pos: np.ndarray, ref_pos: np.ndarray) -> dict[str, float]:
    """Errors of one clip from body positions sim_pos, ref_pos [T, B, 3] (world, metres)."""
    out = {"g_mpjpe_mm": 1000 * float(np.linalg.norm(sim_pos - ref_pos, axis=-1).mean()),
           "mpjpe_mm": 1000 * float(np.linalg.norm((sim_pos - sim_pos[:, :1])
                                                   - (ref_pos - ref_pos[:, :1]), axis=-1).mean())}
    if len(sim_pos) >= 2:
        out["vel_mm_per_frame"] = 1000 * float(np.linalg.norm(
            np.diff(sim_pos, axis=0) - np.diff(ref_pos, axis=0), axis=-1).mean())
    if len(sim_pos) >= 3:
        out["acc_mm_per_frame2"] = 1000 * float(np.linalg.norm(
            np.diff(sim_pos, 2, axis=0) - np.diff(ref_pos, 2, axis=0), axis=-1).mean())
    return out


def evaluate_imitation(env, policy: Callable[[torch.Tensor], torch.Tensor]) -> dict:
    """Run every clip of ``env.lib`` once from frame 0 with ``policy`` (obs -> actions, no
    noise); the env's own early termination is ignored (PHC's evaluation). Returns summary
    metrics and a per-clip list.

    The body positions are read in the env's array kind (``env.body_positions()``: device
    tensors for a ``device_resident`` env) and kept there for the whole group of clips; each
    step brings only the per-env error to the host (the fail check), and each group's
    trajectories come over once at its end."""
    lib, num = env.lib, env.num_envs
    auto_reset = env.auto_reset
    env.auto_reset = False
    per_clip = []
    try:
        for first in range(0, lib.num_clips, num):
            group = np.arange(first, min(first + num, lib.num_clips))
            clips = np.concatenate([group, np.full(num - len(group), group[0])])
            env.reset_to(np.arange(num), clips, np.zeros(num, dtype=np.int64))
            obs = env.observe()
            pos, ref = env.body_positions()
            sim_traj, ref_traj = [pos], [ref]  # state() and torch_state() are fresh copies
            frames = np.ones(len(group), dtype=np.int64)  # the frames each clip recorded
            active = np.ones(len(group), dtype=bool)
            failed = np.zeros(len(group), dtype=bool)
            while active.any():
                with torch.no_grad():
                    actions = policy(obs)
                obs, _, _, truncated, _ = env.step(actions)
                pos, ref = env.body_positions()
                xp = array_namespace(pos, ref)
                err = host(xp.mean(xp.linalg.vector_norm(pos - ref, axis=-1), axis=-1))
                sim_traj.append(pos)
                ref_traj.append(ref)
                frames[active] += 1
                end = env.at_clip_end()
                for i in np.flatnonzero(active):
                    if err[i] > FAIL_DISTANCE:
                        failed[i], active[i] = True, False
                    elif end[i]:
                        active[i] = False
            sim_all = host(array_namespace(pos).stack(sim_traj)).astype(np.float64)
            ref_all = host(array_namespace(ref).stack(ref_traj)).astype(np.float64)
            for i, clip in enumerate(group):
                row = {"clip": str(lib.clip_names[clip]), "success": not failed[i],
                       "frames": int(frames[i])}
                row.update(clip_errors(sim_all[:frames[i], i], ref_all[:frames[i], i]))
                per_clip.append(row)
    finally:
        env.auto_reset = auto_reset
    keys = ("g_mpjpe_mm", "mpjpe_mm", "vel_mm_per_frame", "acc_mm_per_frame2")
    summary = {"clips": len(per_clip),
               "success_rate": float(np.mean([r["success"] for r in per_clip]))}
    for k in keys:
        vals = [r[k] for r in per_clip if k in r]
        summary[k] = float(np.mean(vals)) if vals else float("nan")
    return {"summary": summary, "per_clip": per_clip}
