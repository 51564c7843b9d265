"""Where the state oracle's hands stop: the used wrists' offset from their pre-grasp at contact
start, in the heading frame, for a trained checkpoint and the untrained policy (docs/prior.md,
"Issue 18, ninth session").

    python -m pdc.tools.oracle_reach checkpoints/tabletop_state_cpu/ckpt_001500.pt \\
        [--prior models/pulse_x_cpu] [--envs 32] [--seed 7]

Each policy runs one episode per env (deterministic actions; the untrained one acts zero,
the prior's mean) to contact start. Printed per policy, and as one JSON line last: the median
hand-to-pre-grasp distance (m), the wrist's offset forward (mean, m short of the pre-grasp),
sideways (median absolute) and up (mean, m above it), the share of hands more than 0.10 m
high, and how far the root moved forward; then the distance taken apart (medians): the
wrist's own distance to its pre-grasp position (m), its rotation error (rad), and the hand's
distance were its wrist moved onto the pre-grasp's with the hand's orientation and finger pose
kept (m: what the wrist's orientation and the fingers leave; docs/prior.md, "Issue 18,
twentieth session").
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from pdc.config import from_dict
from pdc.data import rotations as rot
from pdc.envs.observations import heading_inverse, to_heading
from pdc.rl.checkpoint import load_checkpoint
from pdc.train.oracle import (TabletopPaths, TrainOracleConfig, deterministic, make_policy,
                              make_tabletop_env)


def reach_offsets(env, act, seed: int) -> dict[str, float]:
    """One episode per env of ``env`` under ``act`` (obs -> actions) up to contact start:
    the figures of the module docstring."""
    env.auto_reset = False
    env.rng = np.random.default_rng(seed)
    obs = env.reset()
    root0 = env.sim.state().body_pos[:, 0].copy()
    for _ in range(env.contact_start):
        with torch.no_grad():
            obs, *_ = env.step(act(obs))
    st = env.sim.state()
    hand_pos, _, pre_pos, _ = env._hand_and_pregrasp(st)
    used = env.hand_used()
    q_inv = heading_inverse(st.body_quat[:, 0])
    wrist = to_heading(q_inv, pre_pos[:, :, 0] - hand_pos[:, :, 0])[used]  # x fwd, y left, z up
    dist = np.linalg.norm(hand_pos - pre_pos, axis=-1).mean(-1)[used]
    moved = to_heading(q_inv, (st.body_pos[:, 0] - root0)[:, None])[:, 0, 0]
    _, hand_quat, _, pre_quat = env._hand_and_pregrasp(st)
    turn = rot.quat_to_axis_angle(rot.quat_mul(pre_quat[:, :, 0],
                                               rot.quat_conj(hand_quat[:, :, 0])))
    placed = hand_pos - hand_pos[:, :, :1] + pre_pos[:, :, :1]  # the wrist moved onto its target
    return {"hand_distance_median_m": float(np.median(dist)),
            "forward_short_m": float(wrist[:, 0].mean()),
            "sideways_abs_median_m": float(np.median(np.abs(wrist[:, 1]))),
            "up_high_m": float(-wrist[:, 2].mean()),
            "share_high_over_0.1m": float((wrist[:, 2] < -0.1).mean()),
            "root_forward_m": float(moved.mean()),
            "wrist_distance_median_m": float(np.median(np.linalg.norm(wrist, axis=-1))),
            "wrist_angle_median_rad": float(np.median(np.linalg.norm(turn, axis=-1)[used])),
            "placed_wrist_distance_median_m": float(np.median(
                np.linalg.norm(placed - pre_pos, axis=-1).mean(-1)[used]))}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", type=Path)
    p.add_argument("--prior", type=Path, default=Path("models/pulse_x_cpu"))
    p.add_argument("--scene", type=Path, default=Path("data/processed/kitchens/tabletop"))
    p.add_argument("--objects", type=Path, default=Path("data/processed/objects"))
    p.add_argument("--pregrasps", type=Path,
                   default=Path("data/processed/pregrasps/pregrasps.npz"))
    p.add_argument("--motions", type=Path, default=Path("data/processed/motions/motions.npz"))
    p.add_argument("--envs", type=int, default=32)
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    state = load_checkpoint(args.checkpoint)
    cfg = from_dict(TrainOracleConfig, state["config"]["train_oracle"], str(args.checkpoint))
    inputs = TabletopPaths(scene=args.scene, objects=args.objects, pregrasps=args.pregrasps,
                           motions=args.motions, prior=args.prior)
    env = make_tabletop_env(cfg.env, args.envs, cfg.substeps, 1, args.seed, inputs)
    policy = make_policy(cfg, env.obs_dim, env.act_dim)
    policy.load_state_dict(state["ppo"]["model"])
    policy.eval()
    out = {"checkpoint": str(args.checkpoint), "iteration": state["iteration"],
           "untrained": reach_offsets(env, lambda o: torch.zeros(len(o), env.act_dim),
                                      args.seed),
           "trained": reach_offsets(env, deterministic(policy), args.seed)}
    env.close()
    env.sim.close()
    for name in ("untrained", "trained"):
        print(name, ", ".join(f"{k} {v:.3f}" for k, v in out[name].items()))
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
