"""How far a PULSE-X decoder answers to its latent: the authority a task policy acting through it
has (docs/prior.md, "The latent's authority").

From the standing library frames (the first frames of standing clips,
``pdc.eval.standing.standing_starts``, in the reference state), for each latent scale s: the
mean |D(s_p, mu_p + z) - D(s_p, mu_p)| over numbers, z ~ N(0, s^2), in action units and in
radians of PD target (action units x ``action_scale`` x half of each joint's range: priors of
different action scales compare only in radians), and the mean norm of the Jacobian
d action / d z per action number.

In closed loop (``rollout_authority``): from each of ``starts`` standing starts, ``rollouts``
copies of the humanoid act through the decoder for ``explore_steps`` (1 s) with fresh
z_task ~ N(0, s^2) every step, then on the prior's mean (z_task = 0) to ``total_steps`` (5 s).
Reported per s: the spread of each wrist's position at the end of the exploration (the RMS
distance of the rollouts from their mean position, per start, averaged over starts: how far a
task policy exploring at s moves a hand), the share of rollouts whose head never dropped below
``fall_head_height`` in the 5 s, and the mean |action change| per unit of z (the decoder's
gain, action units). ``held``: one z_task ~ N(0, s^2) per rollout, held for the whole
exploration: what a task policy's command (its mean, smooth in time) can do, where fresh draws
average out in the PD loop. The starts (``start_frames``): ``standing``, the tabletop's (the
library frames ``MotionLibrary.standing_frames`` passes at the tabletop's standing speed,
``starts`` of them evenly spaced over that set, in their reference state); ``clips``, the first
frames of clips whose head is above ``min_head_height`` (the earlier measure,
docs/experiments/authority-from-tabletop-starts.md).

    python -m pdc.eval.authority --prior models/pulse_x [--motions F --envs 16 --seed 0]
        [--rollouts 8 --starts 2 --sigmas 0.36 1 --basis 16 --held --start-frames standing]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from pdc.data.motionlib import STANDING_SPEED, MotionLibrary
from pdc.envs.imitation import ImitationConfig, ImitationEnv
from pdc.envs.latent import LatentActions, proprioception_of
from pdc.eval.standing import HEAD, standing_starts
from pdc.humanoid import skeleton as sk
from pdc.humanoid.builder import build_model
from pdc.sim.cpu import CpuSimulator

SCALES = (0.36, 1.0, 3.0)  # the task policy's sigma, a unit, the prior's tails
WRISTS = {"L": sk.BODY_NAMES.index("L_Wrist"), "R": sk.BODY_NAMES.index("R_Wrist")}


START_FRAMES = ("standing", "clips")  # the tabletop's standing frames | clips' first frames


def check_start_frames(start_frames: str) -> None:
    if start_frames not in START_FRAMES:
        raise ValueError(f"authority.start_frames {start_frames!r}: use one of "
                         f"{', '.join(START_FRAMES)}")


@dataclass(frozen=True)
class AuthorityConfig:
    """The closed-loop authority check (``rollout_authority``; ``distill_prior``'s
    ``authority`` metrics)."""

    sigmas: tuple[float, ...] = (0.36, 1.0)  # z_task scales: the task policy's sigma, a unit
    rollouts: int = 8  # copies of the humanoid per start
    starts: int = 2  # standing starts (``start_frames``: which frames)
    explore_steps: int = 30  # 1 s of latent noise at 30 Hz
    total_steps: int = 150  # 5 s in all: upright after it
    fall_head_height: float = 0.9  # m
    min_head_height: float = 1.3  # m: a start's head above this (``start_frames: clips``)
    basis: int = 0  # >0: measured again with that many residual-basis directions as the action
    held: bool = False  # also with one z_task per rollout held for the exploration (``held``)
    start_frames: str = "standing"  # standing: the tabletop's starts | clips: clips' first frames
    num_threads: int = 1  # simulation threads (the figures do not depend on it)

    def __post_init__(self):
        check_start_frames(self.start_frames)


def authority_starts(lib: MotionLibrary, starts: int, start_frames: str = "standing",
                     min_head_height: float = 1.3) -> tuple[np.ndarray, np.ndarray]:
    """(clips [starts], frames within them [starts]) the closed-loop check starts from:
    ``standing``, ``starts`` frames evenly spaced over the tabletop's standing frames
    (``MotionLibrary.standing_frames`` at its standing speed); ``clips``, the first frames of
    the clips that start standing (``standing_starts``), in order, repeated if too few."""
    if starts < 1:
        raise ValueError(f"authority: starts {starts}: need at least 1")
    check_start_frames(start_frames)
    if start_frames == "clips":
        clips = standing_starts(lib, min_head_height)
        return clips[np.arange(starts) % len(clips)], np.zeros(starts, dtype=np.int64)
    ids = lib.standing_frames(STANDING_SPEED)
    picked = ids[np.linspace(0, len(ids) - 1, starts).round().astype(np.int64)]
    clips = np.searchsorted(lib.clip_start, picked, side="right") - 1
    return clips.astype(np.int64), (picked - lib.clip_start[clips]).astype(np.int64)


def scale_key(sigma: float) -> str:
    """The key of one latent scale's figures in ``rollout_authority``'s result: ``s<sigma>``."""
    return f"s{sigma:g}"


def standing_proprio(lib: MotionLibrary, num_envs: int, min_head_height: float = 1.3
                     ) -> tuple[torch.Tensor, np.ndarray]:
    """Proprioception [N, 868] of the humanoid put in the first frames of standing clips, and
    half of each joint's range [153]."""
    sim = CpuSimulator(build_model(), num_envs, num_threads=1)
    try:
        env = ImitationEnv(ImitationConfig(num_envs=num_envs), lib, sim,
                           np.random.default_rng(0))
        clips = standing_starts(lib, min_head_height)
        env.reset_to(np.arange(num_envs), clips[np.arange(num_envs) % len(clips)],
                     np.zeros(num_envs, dtype=np.int64))
        half_range = 0.5 * (sim.ctrl_range[:, 1] - sim.ctrl_range[:, 0])
        return proprioception_of(sim.state()), half_range
    finally:
        sim.close()


def action_authority(latent: LatentActions, proprio: torch.Tensor, half_range: np.ndarray,
                     scales=SCALES, seed: int = 0) -> dict:
    """The figures above for one prior at the given states."""
    g = torch.Generator().manual_seed(seed)
    zero = torch.zeros(len(proprio), latent.latent_dim)
    base = latent.actions(proprio, zero)
    to_rad = torch.from_numpy(latent.action_scale * half_range).float()
    out = {"action_scale": latent.action_scale,
           "mean_abs_action": float(base.abs().mean()),
           "mean_abs_target_rad": float((base * to_rad).abs().mean())}
    for s in scales:
        z = s * torch.randn(zero.shape, generator=g)
        change = latent.actions(proprio, z) - base
        out[f"s{s:g}"] = {"action_change": float(change.abs().mean()),
                          "target_change_rad": float((change * to_rad).abs().mean())}
    model = latent.model
    z = latent.prior(proprio).mean.clone().requires_grad_(True)
    with torch.enable_grad():
        jac = torch.autograd.functional.jacobian(
            lambda zz: model.decode(proprio[:1], zz).sum(0), z[:1])  # [153, 1, 48]
    out["jacobian_norm_per_action"] = float(jac.squeeze(1).norm(dim=1).mean())
    return out


def rollout_authority(latent: LatentActions, lib: MotionLibrary, sigmas=(0.36, 1.0),
                      rollouts: int = 8, starts: int = 2, explore_steps: int = 30,
                      total_steps: int = 150, fall_head_height: float = 0.9,
                      min_head_height: float = 1.3, seed: int = 0,
                      num_threads: int = 1, held: bool = False,
                      start_frames: str = "standing") -> dict:
    """The closed-loop figures of the module docstring, for each latent scale in ``sigmas``:
    {"s<sigma>": {"wrist_spread_m": {"L", "R"}, "upright_frac", "action_change_per_z"}}, with
    ``starts`` standing starts (``authority_starts``) x ``rollouts`` envs. ``held``: one
    z_task per rollout, held for the whole exploration (a task policy's command, not its
    per-step noise)."""
    if explore_steps > total_steps:
        raise ValueError(f"explore_steps {explore_steps} > total_steps {total_steps}")
    n = starts * rollouts
    clips, frames = authority_starts(lib, starts, start_frames, min_head_height)
    group = np.repeat(np.arange(starts), rollouts)
    sim = CpuSimulator(build_model(), n, num_threads=num_threads)
    g = torch.Generator().manual_seed(seed)
    out: dict = {"rollouts": rollouts, "starts": starts, "start_frames": start_frames,
                 "explore_s": explore_steps / 30.0, "total_s": total_steps / 30.0}
    try:  # the prior's absolute actions, at its action scale
        env = ImitationEnv(ImitationConfig(num_envs=n, action_scale=latent.action_scale), lib,
                           sim, np.random.default_rng(seed))
        for sigma in sigmas:
            env.reset_to(np.arange(n), clips[group], frames[group])
            state = sim.state()
            up = np.ones(n, dtype=bool)
            gains, wrists = [], {}
            drawn = sigma * torch.randn((n, latent.latent_dim), generator=g)
            for t in range(total_steps):
                proprio = proprioception_of(state)
                if t >= explore_steps:
                    z = torch.zeros(n, latent.latent_dim)
                elif held or t == 0:
                    z = drawn
                else:
                    z = sigma * torch.randn((n, latent.latent_dim), generator=g)
                actions = latent.actions(proprio, z)
                if t < explore_steps and sigma > 0:
                    base = latent.actions(proprio, torch.zeros_like(z))
                    gains.append(float((actions - base).abs().mean()) / sigma)
                sim.set_targets(env.actions_to_targets(actions.double().numpy()))
                unstable = sim.step()
                state = sim.state()  # one copy a step: the fall check, the wrists, next proprio
                up &= ~unstable & (state.body_pos[:, HEAD, 2] >= fall_head_height)
                if t + 1 == explore_steps:
                    wrists = {side: state.body_pos[:, b] for side, b in WRISTS.items()}
            spread = {side: float(np.mean([
                np.sqrt(((p[group == k] - p[group == k].mean(axis=0)) ** 2).sum(-1).mean())
                for k in range(starts)])) for side, p in wrists.items()}
            out[scale_key(sigma)] = {"wrist_spread_m": spread, "upright_frac": float(up.mean()),
                                  "action_change_per_z": float(np.mean(gains)) if gains
                                  else 0.0}
    finally:
        sim.close()
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--prior", type=Path, default=Path("models/pulse_x"))
    p.add_argument("--motions", type=Path, default=Path("data/processed/motions/motions.npz"))
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rollouts", type=int, default=8, help="closed loop: envs per start")
    p.add_argument("--starts", type=int, default=2, help="closed loop: standing starts")
    p.add_argument("--sigmas", type=float, nargs="+", default=[0.36, 1.0])
    p.add_argument("--basis", type=int, default=0, help="act in the first K directions of "
                   "the prior's residual basis (pdc.envs.residual_basis); 0: the raw latent")
    p.add_argument("--start-frames", choices=START_FRAMES, default="standing",
                   help="closed loop: the tabletop's standing frames, or clips' first frames")
    p.add_argument("--threads", type=int, default=1, help="closed loop: simulation threads")
    p.add_argument("--held", action="store_true", help="closed loop: one z_task per rollout "
                   "held for the exploration (closed_loop_held) besides the fresh draws")
    args = p.parse_args(argv)
    lib = MotionLibrary.load(args.motions)
    latent = LatentActions.load(args.prior, basis=args.basis)
    proprio, half_range = standing_proprio(lib, args.envs)
    out = action_authority(latent, proprio, half_range, seed=args.seed)
    loop = dict(seed=args.seed, num_threads=args.threads, start_frames=args.start_frames)
    out["closed_loop"] = rollout_authority(latent, lib, args.sigmas, args.rollouts,
                                           args.starts, **loop)
    if args.held:
        out["closed_loop_held"] = rollout_authority(latent, lib, args.sigmas, args.rollouts,
                                                    args.starts, held=True, **loop)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
