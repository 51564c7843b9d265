"""The useful-action-space check of a latent prior (``distill_prior``'s ``standing`` metrics):
policy steps until the humanoid falls under random latents from the prior, against random PD
targets and holding the library's mean pose, from standing library frames."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from pdc.data.motionlib import MotionLibrary
from pdc.envs.latent import LatentActions, proprioception_of
from pdc.humanoid import skeleton as sk

HEAD = sk.BODY_NAMES.index("Head")


@dataclass(frozen=True)
class StandingConfig:
    """The useful-action-space check: steps until the humanoid falls under random actions."""

    num_steps: int = 150  # horizon, policy steps (30 Hz): 5 s
    fall_head_height: float = 0.9  # m: fallen once the head is below this (standing: ~1.5 m)
    start_head_height: float = 1.3  # m: starts are clips' first frames with the head above
    random_sigma: float = 0.3  # std of the Gaussian random-action baseline N(0, sigma)



def standing_starts(lib: MotionLibrary, min_head_height: float) -> np.ndarray:
    """Clips whose first frame stands (head above ``min_head_height`` m): the starts."""
    heads = lib.frames["body_pos"][lib.clip_start, HEAD, 2]
    clips = np.flatnonzero(heads >= min_head_height)
    if clips.size == 0:
        raise ValueError(f"no clip starts with the head above {min_head_height} m")
    return clips


def steps_until_fall(env, act: Callable[[torch.Tensor], torch.Tensor], clips: np.ndarray,
                     num_steps: int, fall_head_height: float) -> np.ndarray:
    """[N] policy steps until each env's head drops below ``fall_head_height`` (or its
    simulation goes unstable), from the first frames of ``clips`` (in the reference state,
    cycled over the envs); ``num_steps`` where it stays up. ``act(proprio [N, 868]) ->
    actions [N, 153]`` (the imitation action convention) is called every step. Drives
    ``env.sim`` directly (no reference, no termination) and leaves the env to be reset."""
    n = env.num_envs
    env.reset_to(np.arange(n), clips[np.arange(n) % len(clips)], np.zeros(n, dtype=np.int64))
    fell = np.full(n, num_steps, dtype=np.int64)
    up = np.ones(n, dtype=bool)
    for t in range(num_steps):
        with torch.no_grad():
            actions = act(proprioception_of(env.sim.state()))
        env.sim.set_targets(env.actions_to_targets(actions.double().numpy()))
        unstable = env.sim.step()
        down = up & ((env.sim.state().body_pos[:, HEAD, 2] < fall_head_height) | unstable)
        fell[down] = t + 1
        up &= ~down
        if not up.any():
            break
    return fell


def standing_comparison(env, latent: LatentActions, lib: MotionLibrary, cfg: StandingConfig,
                        generator: torch.Generator) -> dict:
    """Steps until falling under random latents from the prior, z ~ p(z | s_p) decoded (fresh
    every step), against random PD targets: uniform actions in [-1, 1] and N(0, sigma) (the
    T-pose plus noise), fresh every step; and, for reference, holding the library's mean pose
    (PD targets held still, no randomness). Mean steps and the share still up at the end."""
    a = latent.act_dim
    mean_pose = torch.from_numpy(env.mean_pose_action()).float()

    def prior(proprio):
        sigma = latent.prior(proprio).log_sigma.exp()
        noise = torch.randn(sigma.shape, generator=generator)
        return latent.actions(proprio, sigma * noise)  # D(mu_p + sigma_p * eps)

    policies = {
        "prior": prior,
        "random_uniform": lambda p: 2 * torch.rand((len(p), a), generator=generator) - 1,
        "random_normal": lambda p: cfg.random_sigma * torch.randn((len(p), a),
                                                                  generator=generator),
        "hold_mean_pose": lambda p: mean_pose.expand(len(p), -1),  # a reference, not random
    }
    clips = standing_starts(lib, cfg.start_head_height)
    out: dict = {"num_steps": cfg.num_steps, "fall_head_height": cfg.fall_head_height,
                 "random_sigma": cfg.random_sigma, "episodes": env.num_envs}
    for name, act in policies.items():
        steps = steps_until_fall(env, act, clips, cfg.num_steps, cfg.fall_head_height)
        out[name] = {"mean_steps": float(steps.mean()),
                     "still_up_frac": float((steps >= cfg.num_steps).mean())}
    out["prior_over_uniform"] = out["prior"]["mean_steps"] / out["random_uniform"]["mean_steps"]
    return out
