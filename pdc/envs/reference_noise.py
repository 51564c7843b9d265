"""Perturbed references for distillation: the motion library with smooth random arm offsets.

A latent prior learns to encode what its proprioception does not already say. On a small motion
set the next reference pose follows from the current state, so the decoder learns to ignore z
(docs/prior.md, "The latent's authority"). Adding smooth random offsets to the reference's arm
joints (keyframes every ``hold`` frames, Gaussian ``sd`` rad, linearly interpolated) makes where
the arms go next unknown to the proprioception and known to the goal, so the encoder has to
carry it and the decoder learns to move the arms with z.

    offsets = smooth_offsets(rng, num_frames, len(arm), sd, hold)       # [F, A] rad
    ref = perturbed_reference(fk, base, ref, arm, offsets, fps, lo, hi)  # the env's _ref dict

Body positions, rotations and velocities follow the new joint angles through forward
kinematics, applied as differences to the library's own values (so an unperturbed frame is
returned unchanged).
"""

from __future__ import annotations

import mujoco
import numpy as np

from pdc.data import rotations as rot
from pdc.sim.frames import body_velocity_w

ARM_JOINTS = ("Shoulder", "Elbow", "Wrist")


def arm_dofs(dof_names) -> np.ndarray:
    """Indices of the shoulder, elbow and wrist hinges (both arms) in ``dof_names``."""
    return np.array([i for i, n in enumerate(dof_names) if any(k in str(n) for k in ARM_JOINTS)])


def smooth_offsets(rng: np.random.Generator, num_frames: int, num_dofs: int, sd: float,
                   hold: int) -> np.ndarray:
    """[num_frames, num_dofs] offsets: N(0, sd^2) keyframes every ``hold`` frames, linear
    in between."""
    keys = rng.normal(0.0, sd, (num_frames // hold + 2, num_dofs))
    x = np.arange(num_frames) / hold
    return np.stack([np.interp(x, np.arange(len(keys)), keys[:, j]) for j in range(num_dofs)],
                    axis=1)


class ReferenceFK:
    """Forward kinematics of reference frames on the humanoid (root from the library, joints
    given): body positions, rotations, linear and angular velocities, world frame."""

    def __init__(self, model: mujoco.MjModel, layout):
        self.model, self.data, self.layout = model, mujoco.MjData(model), layout

    def __call__(self, ref: dict, dof_pos: np.ndarray, dof_vel: np.ndarray
                 ) -> tuple[np.ndarray, ...]:
        """ref: the library's frames (root_pos, root_quat, body_vel, body_angvel [F, ...]);
        dof_pos, dof_vel [F, D] -> body_pos, body_quat, body_vel, body_angvel [F, B, ...]."""
        m, d, lay = self.model, self.data, self.layout
        num = len(dof_pos)
        nb = np.arange(m.nbody)[lay.bodies].size  # ``bodies`` may be a slice
        out = [np.zeros((num, nb, k)) for k in (3, 4, 3, 3)]
        for i in range(num):
            q = ref["root_quat"][i]
            ang_b = rot.quat_rotate(rot.quat_conj(q), ref["body_angvel"][i, 0])
            d.qpos[:] = np.concatenate([ref["root_pos"][i], q, dof_pos[i]])
            d.qvel[:] = np.concatenate([ref["body_vel"][i, 0], ang_b, dof_vel[i]])
            mujoco.mj_forward(m, d)
            b = lay.bodies
            out[0][i], out[1][i] = d.xpos[b], d.xquat[b]
            out[2][i], out[3][i] = body_velocity_w(d.cvel[b], d.xpos[b],
                                                   d.subtree_com[lay.root_bodies])
        return tuple(out)


def perturbed_reference(fk: ReferenceFK, base: tuple[np.ndarray, ...], ref: dict,
                        dofs: np.ndarray, offsets: np.ndarray, fps: float, lo: np.ndarray,
                        hi: np.ndarray) -> dict:
    """A copy of the env's reference ``ref`` (``ImitationEnv._ref``) with ``offsets`` [F, len
    (dofs)] added to joints ``dofs`` (clipped to [lo, hi]); their velocities get the offsets'
    time derivative, and every body quantity moves by FK(perturbed) - ``base`` (= FK of the
    unperturbed frames, computed once). Clip boundaries are ignored in the derivative (offsets
    are smooth across them)."""
    out = {k: v.copy() for k, v in ref.items()}
    dof = ref["dof_pos"].copy()
    dof[:, dofs] = np.clip(dof[:, dofs] + offsets, lo[dofs], hi[dofs])
    vel = ref["dof_vel"].copy()
    vel[:, dofs] += np.gradient(dof[:, dofs] - ref["dof_pos"][:, dofs], axis=0) * fps
    pos, quat, lin, ang = fk(ref, dof, vel)
    out["dof_pos"], out["dof_vel"] = dof, vel
    out["body_pos"] = ref["body_pos"] + pos - base[0]
    turn = rot.quat_mul(quat, rot.quat_conj(base[1]))  # world-frame change of each body
    out["body_quat"] = rot.quat_normalize(rot.quat_mul(turn, ref["body_quat"]))
    out["body_vel"] = ref["body_vel"] + lin - base[2]
    out["body_angvel"] = ref["body_angvel"] + ang - base[3]
    return out
