"""Where the state oracle's hands stop: the used wrists' offset from their pre-grasp at contact
start, in the heading frame, for a trained checkpoint and the untrained policy
(docs/experiments/oracle-64-envs.md).

    python -m pdc.tools.oracle_reach checkpoints/tabletop_state_cpu/ckpt_001500.pt \\
        [--prior models/pulse_x_cpu] [--envs 32] [--seed 7] [--contact]

Each policy runs one episode per env (deterministic actions; the untrained one acts zero,
the prior's mean) to contact start. Printed per policy, and as one JSON line last: the median
hand-to-pre-grasp distance (m), the wrist's offset forward (mean, m short of the pre-grasp),
sideways (median absolute) and up (mean, m above it), the share of hands more than 0.10 m
high, and how far the root moved forward; then the distance taken apart (medians): the
wrist's own distance to its pre-grasp position (m), its rotation error (rad), and the hand's
distance were its wrist moved onto the pre-grasp's with the hand's orientation and finger pose
kept (m: what the wrist's orientation and the fingers leave;
docs/experiments/wrist-and-grasp-terms.md). ``--contact`` adds whole episodes: how often the
used hands held the object before contact start and during the carry, and how often it rose.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from pdc.config import from_dict
from pdc.envs import tabletop_terms as tt
from pdc.envs.imitation_terms import body_angle_error
from pdc.envs.observations import heading_inverse, to_heading
from pdc.rl.checkpoint import load_checkpoint
from pdc.train.oracle import (TabletopPaths, TrainOracleConfig, deterministic, make_policy,
                              make_tabletop_env)


def _start(env, seed: int):
    """Reset every env of ``env`` from ``seed``, without the automatic reset of finished
    episodes: its first observation."""
    env.auto_reset = False
    env.rng = np.random.default_rng(seed)
    return env.reset()


def reach_offsets(env, act, seed: int) -> dict[str, float]:
    """One episode per env of ``env`` under ``act`` (obs -> actions) up to contact start:
    the figures of the module docstring."""
    obs = _start(env, seed)
    root0 = env.sim.state().body_pos[:, 0].copy()
    for _ in range(env.contact_start):
        with torch.no_grad():
            obs, *_ = env.step(act(obs))
    st = env.sim.state()
    hand_pos, hand_quat, pre_pos, pre_quat = env._hand_and_pregrasp(st)
    used = env.hand_used()
    q_inv = heading_inverse(st.body_quat[:, 0])
    wrist = to_heading(q_inv, pre_pos[:, :, 0] - hand_pos[:, :, 0])[used]  # x fwd, y left, z up
    dist = tt.hand_distance(hand_pos, pre_pos)[used]
    moved = to_heading(q_inv, (st.body_pos[:, 0] - root0)[:, None])[:, 0, 0]
    turn = body_angle_error(hand_quat[:, :, 0], pre_quat[:, :, 0])[used]
    placed = hand_pos - hand_pos[:, :, :1] + pre_pos[:, :, :1]  # the wrist moved onto its target
    return {"hand_distance_median_m": float(np.median(dist)),
            "forward_short_m": float(wrist[:, 0].mean()),
            "sideways_abs_median_m": float(np.median(np.abs(wrist[:, 1]))),
            "up_high_m": float(-wrist[:, 2].mean()),
            "share_high_over_0.1m": float((wrist[:, 2] < -0.1).mean()),
            "root_forward_m": float(moved.mean()),
            "wrist_distance_median_m": float(np.median(np.linalg.norm(wrist, axis=-1))),
            "wrist_angle_median_rad": float(np.median(turn)),
            "placed_wrist_distance_median_m": float(np.median(
                tt.hand_distance(placed, pre_pos)[used]))}


def contact_figures(env, act, seed: int) -> dict[str, float]:
    """One whole episode per env of ``env`` under ``act`` (``--contact``): the share of
    episodes whose used hands held the object before contact start, the share holding it during
    the carry and the mean number of carry steps held (over all episodes), and the share whose
    object rose more than 2 cm and more than ``lift_height`` above its start."""
    obs = _start(env, seed)
    n = env.num_envs
    z0 = env._object_pose(env.sim.state())[0][:, 2].copy()
    alive = np.ones(n, bool)
    before, carry, rise = np.zeros(n), np.zeros(n), np.zeros(n)
    for t in range(1, env.episode_steps + 1):  # the clock after the step
        with torch.no_grad():
            obs, _, term, trunc, _ = env.step(act(obs))
        st = env.sim.state()
        held = tt.correct_touch(env._touch(st), env.hand_used()) & alive
        if t < env.contact_start:  # the schedule's phases (schedule.phase_masks)
            before += held
        elif t < env.contact_end:
            carry += held
        rise = np.where(alive, np.maximum(rise, env._object_pose(st)[0][:, 2] - z0), rise)
        alive &= ~(np.asarray(term, bool) | np.asarray(trunc, bool))
    return {"held_before_start_share": float((before > 0).mean()),
            "held_in_carry_share": float((carry > 0).mean()),
            "held_carry_steps_mean": float(carry.mean()),
            "carry_steps": int(env.contact_end - env.contact_start),
            "rose_2cm_share": float((rise > 0.02).mean()),
            "lifted_share": float((rise > env.cfg.lift_height).mean())}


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
    p.add_argument("--contact", action="store_true",
                   help="also run whole episodes: how often the hand holds and lifts the object")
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
    if args.contact:
        out["untrained_contact"] = contact_figures(
            env, lambda o: torch.zeros(len(o), env.act_dim), args.seed)
        out["trained_contact"] = contact_figures(env, deterministic(policy), args.seed)
    env.close()
    env.sim.close()
    for name in [k for k in out if k.startswith(("untrained", "trained"))]:
        print(name, ", ".join(f"{k} {v:.3f}" for k, v in out[name].items()))
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
