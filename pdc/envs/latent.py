"""The latent action interface: downstream policies act in PULSE-X's latent space.

    latent = LatentActions.load("models/pulse_x")          # frozen prior + decoder
    proprio = proprioception_of(sim.state())                # [N, 868], any task's humanoid
    actions = latent.actions(proprio, z_task)               # [N, 153]
    targets = env.actions_to_targets(actions)               # PD targets, the imitation convention

``actions`` is the paper's residual action space: ``D(s_p, mu_p(s_p) + z_task)``, the decoder
fed the prior's mean plus the task policy's output, so ``z_task = 0`` is the prior's most likely
behaviour. The actions follow the imitation env's convention (PD targets = rest pose +
``action_scale`` x half of each joint's range x action, clipped to the ranges); ``action_scale``
is the factor the teacher was trained with.

Proprioception is the same function for every task (``pdc.envs.observations.proprioception``);
the imitation env's observation is ``concat(proprioception, imitation goal)``:
``split_imitation_obs`` cuts it at ``PROPRIO_DIM``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from pdc.envs.observations import proprioception
from pdc.humanoid import skeleton as sk
from pdc.models.pulse import Gaussian, Pulse, load_pulse


def proprio_dim(num_bodies: int = sk.NUM_BODIES,
                num_contacts: int = len(sk.HAND_BODY_IDS)) -> int:
    """Length of ``proprioception``: root height, (B-1) relative positions, B 6-D rotations,
    B linear and B angular velocities, C contact forces."""
    return 1 + 3 * (num_bodies - 1) + 6 * num_bodies + 3 * num_bodies + 3 * num_bodies \
        + 3 * num_contacts


def imitation_goal_dim(num_bodies: int = sk.NUM_BODIES) -> int:
    """Length of ``imitation_goal``: 3 + 6 + 3 + 3 + 3 + 6 numbers per body."""
    return 24 * num_bodies


PROPRIO_DIM = proprio_dim()  # 868
IMITATION_GOAL_DIM = imitation_goal_dim()  # 1248


def split_imitation_obs(obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(proprioception [..., 868], imitation goal [..., 1248]) of an imitation observation
    [..., 2116] (``ImitationEnv._observe``'s order); views, no copies."""
    if obs.shape[-1] != PROPRIO_DIM + IMITATION_GOAL_DIM:
        raise ValueError(f"imitation observation of {obs.shape[-1]} numbers, expected "
                         f"{PROPRIO_DIM} + {IMITATION_GOAL_DIM}")
    return obs[..., :PROPRIO_DIM], obs[..., PROPRIO_DIM:]


def proprioception_of(state) -> torch.Tensor:
    """[N, 868] float32 proprioception of a ``pdc.sim.SimState`` (heading frame); a state of
    torch tensors (``Simulator.torch_state``) gives it on their device."""
    prop = proprioception(state.body_pos, state.body_quat, state.body_vel, state.body_angvel,
                          state.contact_force)
    if torch.is_tensor(prop):
        return prop.to(torch.float32)
    return torch.from_numpy(np.asarray(prop, dtype=np.float32))


class LatentActions:
    """PULSE-X's frozen prior and decoder as an action space (not an ``nn.Module``: its weights
    never join a task policy's parameters or optimiser).

    ``latent_dim`` (48, or the basis' rows: the task policy's action size), ``act_dim`` (153),
    ``proprio_dim`` (868), ``action_scale``. ``basis`` [k, 48]: the task's action ``a`` [k] is
    the residual ``a @ basis`` (``pdc.envs.residual_basis``); None: the residual itself.
    """

    def __init__(self, model: Pulse, action_scale: float = 1.0,
                 basis: torch.Tensor | None = None):
        self.model = model.eval()
        self.model.requires_grad_(False)
        if basis is not None and (basis.ndim != 2 or basis.shape[1] != model.latent_dim):
            raise ValueError(f"basis of shape {tuple(basis.shape)}: expected [k, "
                             f"{model.latent_dim}]")
        self.basis = basis
        self.latent_dim = model.latent_dim if basis is None else int(basis.shape[0])
        self.act_dim = model.act_dim
        self.proprio_dim = model.proprio_dim
        self.action_scale = float(action_scale)

    @classmethod
    def load(cls, folder: str | Path = "models/pulse_x",
             device: str | torch.device = "cpu", basis: int = 0) -> "LatentActions":
        """The prior of model folder ``folder``; ``basis`` k > 0: acting in the first k
        directions of its residual basis (``<folder>/residual_basis.pt``)."""
        model, resolved = load_pulse(folder, device)
        rows = None
        if basis:
            from pdc.envs import residual_basis
            rows = residual_basis.load(Path(folder), basis).to(device)
        return cls(model, resolved["pulse"].get("action_scale", 1.0), rows)

    def to(self, device: str | torch.device) -> "LatentActions":
        self.model.to(device)
        if self.basis is not None:
            self.basis = self.basis.to(device)
        return self

    @torch.no_grad()
    def prior(self, proprio: torch.Tensor) -> Gaussian:
        """p(z | s_p): proprio [N, 868] -> Gaussian [N, latent_dim]."""
        return self.model.prior_dist(proprio)

    @torch.no_grad()
    def actions(self, proprio: torch.Tensor, z_task: torch.Tensor) -> torch.Tensor:
        """[N, act_dim] = D(s_p, mu_p(s_p) + z_task); proprio [N, 868], z_task [N, latent_dim]
        (with a basis: ``z_task @ basis``). No gradient flows (the action is a function of the
        env's state and the sampled latent action, as PPO treats it)."""
        if z_task.shape[-1] != self.latent_dim:
            raise ValueError(f"z_task has {z_task.shape[-1]} numbers, the latent {self.latent_dim}")
        z_task = z_task.to(proprio.dtype)
        if self.basis is not None:
            z_task = z_task @ self.basis
        z = self.model.prior_dist(proprio).mean + z_task
        return self.model.decode(proprio, z)
