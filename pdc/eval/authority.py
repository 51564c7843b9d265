"""How far a PULSE-X decoder answers to its latent: the authority a task policy acting through it
has (docs/prior.md, "The latent's authority").

From the standing library frames (``pdc.eval.standing.standing_starts``, the reference state),
for each latent scale s: the mean |D(s_p, mu_p + z) - D(s_p, mu_p)| over numbers, z ~ N(0, s^2),
in action units and in radians of PD target (action units x ``action_scale`` x half of each
joint's range: priors of different action scales compare only in radians), and the mean norm
of the Jacobian d action / d z per action number.

    python -m pdc.eval.authority --prior models/pulse_x [--motions F --envs 16 --seed 0]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from pdc.data.motionlib import MotionLibrary
from pdc.envs.imitation import ImitationConfig, ImitationEnv
from pdc.envs.latent import LatentActions, proprioception_of
from pdc.eval.standing import standing_starts
from pdc.humanoid.builder import build_model
from pdc.sim.cpu import CpuSimulator

SCALES = (0.36, 1.0, 3.0)  # the task policy's sigma, a unit, the prior's tails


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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--prior", type=Path, default=Path("models/pulse_x"))
    p.add_argument("--motions", type=Path, default=Path("data/processed/motions/motions.npz"))
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    proprio, half_range = standing_proprio(MotionLibrary.load(args.motions), args.envs)
    print(json.dumps(action_authority(LatentActions.load(args.prior), proprio, half_range,
                                      seed=args.seed)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
