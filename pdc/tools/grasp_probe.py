"""Can this hand hold this object at all? Scripted grasps from each pre-grasp, no policy and
no prior (docs/plan.md, "Feasibility").

    python -m pdc.tools.grasp_probe [--objects DIR] [--pregrasps F] [--trials 30] \\
        [--weld wrist|pelvis] [--friction F] [--density-scale S] [--seed 0]

Per pre-grasp sequence, a model of the humanoid, the object resting on a table at the
sequence's resting orientation, and a mocap anchor welded to the used hand's wrist (``wrist``:
the hand placed and moved exactly, the arm's sag left out) or to the pelvis (``pelvis``: the
arm's PD holds the hand). Only the hands collide. The hand is put at its pre-grasp
(``place_hand_qpos``); each trial then closes the fingers past the pre-grasp by a sampled curl
per finger (``pdc.data.mini.hands``' full curl times it) and thumb motion, moves the anchor a
sampled few cm in the wrist's frame while closing, and lifts it 15 cm. The first trial is the
full fist. Printed per object: its mass and the best rise of the object over the trials (m);
one JSON line last.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco
import numpy as np

from pdc.assets.mjcf import ObjectAsset, add_object
from pdc.data import rotations as rot
from pdc.data.mini.hands import FLEX, THUMB_FLEX
from pdc.data.pregrasp import FINGER_DOF_INDEX, place_hand_qpos
from pdc.envs.grip import finger_dofs
from pdc.humanoid import skeleton as sk
from pdc.humanoid.builder import HumanoidConfig, build_model, build_spec

TABLE_Z, OBJECT_XY = 0.75, (0.5, 0.0)
CLOSE_S, LIFT_S, END_S, LIFT_M = (0.2, 0.6), (0.8, 1.8), 2.5, 0.15


def probe_model(asset: ObjectAsset, quat: np.ndarray, weld: str, side: str,
                friction: float | None, density_scale: float):
    """(model, object rest height z): the humanoid, the object on a table, the anchor."""
    spec = build_spec(HumanoidConfig(floor=True))
    z = TABLE_Z + asset.rest_height(quat) + 1e-3
    add_object(spec, asset, pos=[*OBJECT_XY, z], quat=quat, prefix="o/")
    spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX,
                            size=[0.3, 0.4, TABLE_Z / 2], pos=[OBJECT_XY[0], 0, TABLE_Z / 2])
    spec.worldbody.add_body(name="anchor", mocap=True)
    eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                           name1="Pelvis" if weld == "pelvis" else f"{side}_Wrist",
                           name2="anchor")
    data = np.zeros(12)
    data[6] = data[10] = 1.0  # the body at the anchor itself (identity relative pose)
    eq.data = data
    m = spec.compile()
    hands = {sk.BODY_NAMES[b] for s in sk.SIDES for b in sk.HAND_WITH_WRIST_IDS[s]}
    for g in range(m.ngeom):
        body = m.body(m.geom_bodyid[g]).name
        if body in sk.BODY_NAMES:
            if body not in hands:
                m.geom_contype[g] = m.geom_conaffinity[g] = 0
            elif friction is not None:
                m.geom_friction[g, 0] = friction
    ob = m.body("o/object").id
    m.body_mass[ob] *= density_scale
    m.body_inertia[ob] *= density_scale
    mujoco.mj_setConst(m, mujoco.MjData(m))  # the inverse weights the solver reads
    return m, z


def closing(m: mujoco.MjModel, sides: list[str], curl: np.ndarray, thumb: np.ndarray):
    """[nu] PD-target offsets that close each used hand: ``curl`` [5] (Index, Middle, Pinky,
    Ring, Thumb order; the thumb's entry unused) times the full curl's flexion, ``thumb`` [3]
    (its y flexion scale, x roll and z swing, rad)."""
    out = np.zeros(m.nu)
    for side in sides:
        sign = -1.0 if side == "L" else 1.0
        for k, finger, seg, axis in finger_dofs(side):
            if finger != "Thumb":
                out[k] = sign * curl[sk.FINGERS.index(finger)] * FLEX[seg - 1] if axis == "x" else 0
            elif axis == "y":
                out[k] = thumb[0] * THUMB_FLEX[seg - 1]
            elif seg == 1:
                out[k] = sign * thumb[1] if axis == "x" else sign * thumb[2]
    return out


def trial(m, hm, z, g: dict, i: int, sides: list[str], weld: str, offset: np.ndarray,
          close: np.ndarray) -> float:
    """The object's rise (m) at the end of one scripted grasp (``hm``: the free-root humanoid
    alone, for ``place_hand_qpos``)."""
    data = mujoco.MjData(m)
    opos, q_o = np.array([*OBJECT_XY, z]), g["object_quat_w"][i]
    dof, root = np.zeros(sk.NUM_DOFS), None
    for side in sides:
        s = sk.SIDES.index(side)
        q = place_hand_qpos(hm, side, rot.quat_rotate(q_o, g["wrist_pos_o"][i, s]) + opos,
                            rot.quat_mul(q_o, g["wrist_quat_o"][i, s]), g["finger_dof"][i, s])
        root = q[:7] if root is None else root
        dof[FINGER_DOF_INDEX[side]] = g["finger_dof"][i, s]
    ja, oa = m.joint("root").qposadr[0], m.joint("o/root").qposadr[0]
    data.qpos[ja:ja + 7], data.qpos[ja + 7:ja + 7 + sk.NUM_DOFS] = root, dof
    data.qpos[oa:oa + 3], data.qpos[oa + 3:oa + 7] = opos, q_o
    mujoco.mj_forward(m, data)
    body = m.body("Pelvis" if weld == "pelvis" else f"{sides[0]}_Wrist").id
    mid = m.body("anchor").mocapid[0]
    anchor, aq = data.xpos[body].copy(), data.xquat[body].copy()
    data.mocap_pos[mid], data.mocap_quat[mid] = anchor, aq
    move = rot.quat_rotate(data.xquat[m.body(f"{sides[0]}_Wrist").id], offset)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    ramp = lambda t, a, b: min(max((t - a) / (b - a), 0.0), 1.0)  # noqa: E731
    for step in range(int(END_S / m.opt.timestep)):
        t = step * m.opt.timestep
        c = ramp(t, *CLOSE_S)
        data.ctrl[:] = np.clip(dof + c * close, lo, hi)
        data.mocap_pos[mid] = anchor + c * move + [0.0, 0.0, LIFT_M * ramp(t, *LIFT_S)]
        mujoco.mj_step(m, data)
    unstable = data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
    rise = float(data.qpos[oa + 2] - z)
    return -np.inf if unstable or not np.isfinite(rise) else rise


def probe(objects: Path, pregrasps: Path, trials: int, weld: str, friction: float | None,
          density_scale: float, seed: int, log=print) -> dict:
    rng = np.random.default_rng(seed)
    hm = build_model(HumanoidConfig())
    with np.load(pregrasps) as f:
        g = {k: f[k] for k in f.files}
    out = {}
    for i, name in enumerate(g["objects"].tolist()):
        sides = [s for s, u in zip(sk.SIDES, g["hand_used"][i]) if u]
        m, z = probe_model(ObjectAsset.load(objects / name), g["object_quat_w"][i], weld,
                           sides[0], friction, density_scale)
        best = -np.inf
        for k in range(trials):
            if k == 0:
                curl, thumb, offset = np.ones(5), np.array([1.0, 0.45, 0.0]), np.zeros(3)
            else:
                curl, thumb = rng.uniform(0, 1, 5), rng.uniform(-0.8, 1.2, 3)
                offset = np.array([rng.uniform(-0.02, 0.02), rng.uniform(-0.03, 0.03),
                                   -rng.uniform(0.0, 0.05)])
            best = max(best, trial(m, hm, z, g, i, sides, weld, offset, closing(m, sides, curl,
                                                                            thumb)))
        mass = float(m.body_mass[m.body("o/object").id])
        out[name] = {"hands": "".join(sides), "mass_kg": round(mass, 3),
                     "best_rise_m": round(best, 3), "lifted": bool(best > 0.05)}
        log(f"{name:<16} hands {''.join(sides):<2} mass {mass:.3f} kg: best rise "
            f"{best:.3f} m over {trials} scripted grasps")
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--objects", type=Path, default=Path("data/processed/objects"))
    p.add_argument("--pregrasps", type=Path,
                   default=Path("data/processed/pregrasps/pregrasps.npz"))
    p.add_argument("--trials", type=int, default=30)
    p.add_argument("--weld", choices=("wrist", "pelvis"), default="wrist")
    p.add_argument("--friction", type=float, help="the hands' sliding friction (default: "
                   "the model's)")
    p.add_argument("--density-scale", type=float, default=1.0,
                   help="the objects' mass and inertia times this")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if not args.pregrasps.is_file():
        p.error(f"{args.pregrasps}: missing (run `dvc repro extract_pregrasps`)")
    out = probe(args.objects, args.pregrasps, args.trials, args.weld, args.friction,
                args.density_scale, args.seed)
    print(json.dumps({"weld": args.weld, "trials": args.trials, "friction": args.friction,
                      "density_scale": args.density_scale, "objects": out}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
