"""Can the humanoid follow each clip exactly? The non-physical help every clip of a motion
library needs (docs/imitation.md, "Feasibility of the clips").

    python -m pdc.tools.clip_feasibility [--motions data/processed/motions/motions.npz]

Per frame of a clip (the first and last frame left out), MuJoCo's inverse dynamics
(``mj_inverse``) along the reference: qpos from the clip, qvel and qacc by central differences
of it at the clip's fps (``mj_differentiatePos``). With every constraint off, the root rows of
``qfrc_inverse`` are the wrench [6] the pelvis must receive from outside (world-frame force,
torque about the pelvis in its own frame); the floor must supply it. The floor contacts are
MuJoCo's own (its collision with a margin of ``CONTACT_HEIGHT``, so a sole resting at z = 0
counts); their forces are the best admissible ones, each inside its friction cone (an
8-edge pyramid at the model's friction), fitted by non-negative least squares to that wrench.
MuJoCo's soft contacts push only as deep as a body sinks into the floor, and a clip's soles
rest exactly on it, so the forces are fitted rather than read from the soft model. What
remains is the root residual, the help no contact can give: force against body weight
``|F_root| / (m g)`` and torque ``|tau_root| / (m g h)``, h the centre of mass height standing.

The required centre of pressure: the point of the floor about which that wrench has no
horizontal moment; ``cop_out`` is its distance outside the convex hull of the floor contacts
(0 inside; frames whose required vertical force is under ``MIN_COP_LOAD`` m g left out). A clip
whose centre of mass is not over its support needs it.

Foot sliding, per foot body (ankle and toe boxes) and frame: ``slide``, the mean horizontal
speed of its sole corners that stay within ``PLANTED_HEIGHT`` of the floor over the frame and
both neighbours (a planted foot; 0 for a foot that stays put); ``skim``, the same for corners
within ``CONTACT_HEIGHT`` in that frame (a foot lifting off or landing at speed counts).
Central differences, m/s.

Printed per clip: frames, median and 95th percentile of both residuals, the range of the
required vertical force (m g), the 95th percentile of ``cop_out`` (cm), foot sliding (median,
95th percentile, maximum) and skimming (95th percentile); one JSON line last.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco
import numpy as np
from scipy.optimize import nnls

from pdc.data.motionlib import MotionLibrary
from pdc.humanoid import skeleton as sk
from pdc.humanoid.builder import HumanoidConfig, build_model, sole_points

CONTACT_HEIGHT = 0.01  # m: a sole corner this close to the floor touches it
PLANTED_HEIGHT = 0.002  # m: a sole corner this close to the floor bears load
MIN_COP_LOAD = 0.2  # m g: below this required vertical force the centre of pressure is not used
FRICTION_EDGES = 8  # edges of the pyramid inside each contact's friction cone


def short_name(clip_name: str) -> str:
    """``MiniSet/subject1/walk_curve_stageii`` -> ``walk_curve``."""
    name = str(clip_name).rsplit("/", 1)[-1]
    for tail in ("_stageii", "_poses"):
        name = name.removesuffix(tail)
    return name


def clip_qpos(clip: dict[str, np.ndarray]) -> np.ndarray:
    """The humanoid's qpos [T, 7 + 153] of a clip's frame arrays (root pos, quat w-x-y-z, dofs)."""
    return np.concatenate([clip["root_pos"], clip["root_quat"], clip["dof_pos"]],
                          axis=1).astype(np.float64)


class FeasibilityModel:
    """The humanoid (floor on, contact margin ``CONTACT_HEIGHT``) and its scales: mass (kg),
    gravity (m/s^2), weight ``m g`` (N) and standing centre-of-mass height ``h`` (m)."""

    def __init__(self, skeleton: sk.Skeleton | None = None):
        self.model = build_model(HumanoidConfig(), skeleton)
        self.data = mujoco.MjData(self.model)
        self.floor = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.model.geom_margin[self.floor] = CONTACT_HEIGHT
        self.mass = float(self.model.body_subtreemass[1])
        self.gravity = float(-self.model.opt.gravity[2])  # m/s^2
        self.weight = self.mass * self.gravity
        mujoco.mj_forward(self.model, self.data)  # qpos0: standing on the floor
        self.com_height = float(self.data.subtree_com[1, 2])
        offsets = skeleton.offsets_h if skeleton is not None else sk.Skeleton.default().offsets_h
        self.soles = sole_points(offsets)  # skeleton body -> [4, 3] corners, body frame
        angles = 2 * np.pi * np.arange(FRICTION_EDGES) / FRICTION_EDGES
        self._tangents = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], 1)

    def _edges(self, friction: float) -> np.ndarray:
        """[3, K] world force directions spanning the pyramid of one floor contact."""
        return (np.array([0.0, 0.0, 1.0]) + friction * self._tangents).T

    def frame(self, qpos: np.ndarray, qvel: np.ndarray, qacc: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, float, float]:
        """Of one state: residual [6] (root force, N, world; torque, N m, pelvis frame), the
        fitted floor force [3] (N, world), the required vertical force (N) and ``cop_out``
        (m; NaN under ``MIN_COP_LOAD``)."""
        m, d = self.model, self.data
        d.qpos[:], d.qvel[:], d.qacc[:] = qpos, qvel, qacc
        flags = m.opt.disableflags
        m.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
        mujoco.mj_inverse(m, d)
        m.opt.disableflags = flags
        need = d.qfrc_inverse[:6].copy()
        force_w = need[:3]
        moment_w = np.cross(d.xpos[1], force_w) + d.xmat[1].reshape(3, 3) @ need[3:]
        mujoco.mj_collision(m, d)
        columns, forces, points = [], [], []
        jacp = np.zeros((3, m.nv))
        for c in d.contact[:d.ncon]:
            if self.floor not in (c.geom1, c.geom2):
                continue
            other = c.geom2 if c.geom1 == self.floor else c.geom1
            mujoco.mj_jac(m, d, jacp, None, c.pos, m.geom_bodyid[other])
            edges = self._edges(float(c.friction[0]))
            columns.append(jacp[:, :6].T @ edges)
            forces.append(edges)
            points.append(c.pos[:2].copy())
        cop_out = np.nan
        if force_w[2] >= MIN_COP_LOAD * self.weight:
            cop = np.array([-moment_w[1], moment_w[0]]) / force_w[2]
            cop_out = _distance_outside(cop, np.array(points)) if points else np.inf
        if not columns:
            return need, np.zeros(3), float(force_w[2]), cop_out
        scale = np.r_[np.full(3, 1 / self.weight), np.full(3, 1 / (self.weight * self.com_height))]
        basis = np.concatenate(columns, axis=1)
        lam, _ = nnls(basis * scale[:, None], need * scale, maxiter=50 * basis.shape[1])
        return need - basis @ lam, np.concatenate(forces, axis=1) @ lam, float(force_w[2]), cop_out

    def sole_corners_w(self, qpos: np.ndarray) -> np.ndarray:
        """[4 foot bodies, 4 corners, 3] world sole corners of one pose."""
        m, d = self.model, self.data
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        return np.stack([d.xpos[b + 1] + p @ d.xmat[b + 1].reshape(3, 3).T
                         for b, p in self.soles.items()])


def _distance_outside(point: np.ndarray, hull: np.ndarray) -> float:
    """Distance (m) from ``point`` [2] to the convex hull of ``hull`` [N, 2]; 0 inside."""
    weight = 100.0  # the convex-combination row, weighted so it holds to 1e-6
    a = np.vstack([hull.T, np.full(len(hull), weight)])
    w, _ = nnls(a, np.r_[point, weight])
    return float(np.linalg.norm(hull.T @ w - point))


def finite_differences(model: mujoco.MjModel, qpos: np.ndarray, fps: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference (qvel, qacc) [T - 2, nv] at frames 1 .. T-2 of ``qpos`` [T, nq]."""
    dt = 1.0 / fps
    vel = np.zeros((len(qpos) - 1, model.nv))  # between frames t and t + 1
    for t in range(len(qpos) - 1):
        mujoco.mj_differentiatePos(model, vel[t], dt, qpos[t], qpos[t + 1])
    return 0.5 * (vel[1:] + vel[:-1]), (vel[1:] - vel[:-1]) / dt


def trajectory_feasibility(fm: FeasibilityModel, qpos: np.ndarray, fps: float
                           ) -> dict[str, np.ndarray]:
    """Per frame 1 .. T-2 of ``qpos`` [T, nq]: ``force`` |F_root| / (m g), ``torque``
    |tau_root| / (m g h), ``contact`` [T-2, 3] fitted floor force / (m g) (world), ``need_z``
    the required vertical force / (m g), ``cop_out`` (m, NaN where not defined); ``slide`` and
    ``skim`` (m/s), flat arrays over the frames and foot bodies that touch the floor."""
    if len(qpos) < 3:
        raise ValueError(f"a clip needs at least 3 frames, got {len(qpos)}")
    qvel, qacc = finite_differences(fm.model, qpos, fps)
    res, contact, need_z, cop_out = map(np.array, zip(
        *(fm.frame(qpos[t + 1], qvel[t], qacc[t]) for t in range(len(qvel)))))
    corners = np.stack([fm.sole_corners_w(q) for q in qpos])  # [T, 4 bodies, 4 corners, 3]
    speed = np.linalg.norm(corners[2:, ..., :2] - corners[:-2, ..., :2], axis=-1) * fps / 2
    height = corners[..., 2]
    planted = np.maximum(np.maximum(height[:-2], height[1:-1]), height[2:]) < PLANTED_HEIGHT
    return {"force": np.linalg.norm(res[:, :3], axis=1) / fm.weight,
            "torque": np.linalg.norm(res[:, 3:], axis=1) / (fm.weight * fm.com_height),
            "contact": contact / fm.weight, "need_z": need_z / fm.weight, "cop_out": cop_out,
            "slide": _corner_mean(speed, planted),
            "skim": _corner_mean(speed, height[1:-1] < CONTACT_HEIGHT)}


def _corner_mean(speed: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Mean of ``speed`` [T, B, 4] over the masked corners of each (frame, body) with any."""
    feet = mask.any(axis=2)
    return (speed * mask).sum(axis=2)[feet] / mask.sum(axis=2)[feet]


def summarize(per_frame: dict[str, np.ndarray]) -> dict[str, float]:
    """Per-clip figures of ``trajectory_feasibility``'s arrays."""
    def pct(x, q):
        return float(np.percentile(x, q)) if len(x) else 0.0
    f, tq, s = per_frame["force"], per_frame["torque"], per_frame["slide"]
    cop = per_frame["cop_out"][np.isfinite(per_frame["cop_out"])]
    return {"frames": int(len(f)), "force_median": pct(f, 50), "force_p95": pct(f, 95),
            "torque_median": pct(tq, 50), "torque_p95": pct(tq, 95),
            "need_z_min": pct(per_frame["need_z"], 0), "need_z_max": pct(per_frame["need_z"], 100),
            "cop_out_p95": pct(cop, 95),
            "slide_median": pct(s, 50), "slide_p95": pct(s, 95), "slide_max": pct(s, 100),
            "skim_p95": pct(per_frame["skim"], 95)}


def library_feasibility(path: str | Path) -> dict[str, dict[str, float]]:
    """Clip short name -> ``summarize`` figures, for every clip of the library at ``path``."""
    lib = MotionLibrary.load(path)
    skeleton = sk.Skeleton(lib.skeleton_offsets.astype(np.float64),
                           lib.pelvis_rest_s.astype(np.float64))
    fm = FeasibilityModel(skeleton)
    return {short_name(lib.clip_names[i]):
            summarize(trajectory_feasibility(fm, clip_qpos(lib.clip(i)), lib.fps))
            for i in range(lib.num_clips)}


def format_table(figures: dict[str, dict[str, float]]) -> str:
    """A markdown table of ``library_feasibility``'s figures."""
    head = ("| clip | frames | F_root/mg median | p95 | tau_root/mgh median | p95 "
            "| F_z/mg range | CoP out p95 (cm) | slide median (m/s) | p95 | max | skim p95 |")
    lines = [head, "|" + "|".join(["---"] + ["---:"] * 11) + "|"]
    for name, f in figures.items():
        lines.append(f"| {name} | {f['frames']} | {f['force_median']:.3f} | {f['force_p95']:.3f} "
                     f"| {f['torque_median']:.3f} | {f['torque_p95']:.3f} "
                     f"| {f['need_z_min']:.2f}-{f['need_z_max']:.2f} "
                     f"| {100 * f['cop_out_p95']:.1f} | {f['slide_median']:.3f} "
                     f"| {f['slide_p95']:.3f} | {f['slide_max']:.3f} | {f['skim_p95']:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--motions", type=Path, default=Path("data/processed/motions/motions.npz"))
    args = p.parse_args(argv)
    if not args.motions.is_file():
        p.error(f"{args.motions}: missing (run `dvc repro retarget`)")
    figures = library_feasibility(args.motions)
    print(format_table(figures))
    print(json.dumps({"motions": str(args.motions), "contact_height_m": CONTACT_HEIGHT,
                      "planted_height_m": PLANTED_HEIGHT,
                      "clips": {k: {n: round(v, 4) for n, v in f.items()}
                                for k, f in figures.items()}}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
