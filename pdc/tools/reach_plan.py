"""How close the prior lets the commanded hand get: a cross-entropy search over open-loop plans
of held latents from one tabletop start, no policy
(docs/experiments/correlated-exploration.md).

    python -m pdc.tools.reach_plan [--prior models/pulse_x_cpu] [--basis 16] [--seed 1] \\
        [--segments 6] [--iterations 25] [--population 64] [--elites 8]

Every env of one tabletop env starts from the same start (``env.fixed_start``: the first
env's of a reset from ``--seed``: object, standing pose, spawn). A plan is ``--segments`` actions in the prior's
residual basis, each held for an equal share of the steps to contact start; the search samples
``--population`` plans around its mean (the first row is the mean itself), keeps the
``--elites`` nearest (a fallen humanoid counts 1 m farther), and refits the mean and spread.
Printed per iteration, and as one JSON line last: the hand-to-pre-grasp distance at contact
start of the zero plan (the prior's mean, as the untrained oracle), of the best plan found, and
of the mean plan; the best plan's closest approach before contact start. A trained oracle's
figure on the same start is the gap the policy leaves (``python -m pdc.tools.oracle_reach``
gives its distances over many starts).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from pdc.envs import tabletop_terms as tt
from pdc.envs.tabletop import TabletopConfig
from pdc.train.oracle import TabletopPaths, make_tabletop_env

FALL_Z = 0.6  # m: a pelvis below this at contact start is a fall


def _start(env, seed: int) -> None:
    """Reset ``env`` (built with ``fixed_start``: every env from the first env's start) from
    ``seed``, so each rollout also meets the same later goals; no automatic reset."""
    env.auto_reset = False
    env.rng = np.random.default_rng(seed)
    env.reset()


def rollout(env, plans: np.ndarray, seed: int) -> dict[str, np.ndarray]:
    """Run ``plans`` [num_envs, segments, act_dim] from the fixed start to contact start: per
    plan the used hands' distance to their pre-grasps at contact start and at its closest
    (m), and the pelvis height at contact start."""
    _start(env, seed)
    steps, segments = env.contact_start, plans.shape[1]
    closest = np.full(env.num_envs, np.inf)
    used = env.hand_used()
    for t in range(steps):
        env.step(torch.as_tensor(plans[:, t * segments // steps], dtype=torch.float32))
        hand_pos, _, pre_pos, _ = env._hand_and_pregrasp(env.sim.state())
        dist = tt.mean_used(tt.hand_distance(hand_pos, pre_pos), used)
        closest = np.minimum(closest, dist)
    return {"distance": dist, "closest": closest,
            "pelvis_z": np.asarray(env.sim.state().body_pos[:, 0, 2])}


def search(env, seed: int, segments: int, iterations: int, elites: int,
           rng: np.random.Generator, log=print) -> dict:
    """The cross-entropy search of the module docstring on ``env`` (its envs are the
    population); returns the figures."""
    n, act_dim = env.num_envs, env.act_dim
    zero = rollout(env, np.zeros((n, segments, act_dim)), seed)
    mean, spread = np.zeros((segments, act_dim)), np.ones((segments, act_dim))
    best, best_closest, history = np.inf, np.inf, []
    start = time.time()
    for it in range(iterations):
        plans = mean + spread * rng.standard_normal((n, segments, act_dim))
        plans[0] = mean
        out = rollout(env, plans, seed)
        cost = out["distance"] + (out["pelvis_z"] < FALL_Z)
        keep = np.argsort(cost, kind="stable")[:elites]
        if cost[keep[0]] < best:
            best, best_closest = float(cost[keep[0]]), float(out["closest"][keep[0]])
        mean, spread = plans[keep].mean(0), plans[keep].std(0) + 1e-3
        history.append({"iteration": it + 1, "mean_plan_m": float(out["distance"][0]),
                        "best_m": best, "upright": float((out["pelvis_z"] >= FALL_Z).mean())})
        log(f"iteration {it + 1}: mean plan {out['distance'][0]:.3f} m, best {best:.3f} m, "
            f"upright {history[-1]['upright']:.2f}, {time.time() - start:.0f} s")
    final = rollout(env, np.broadcast_to(mean, (n, segments, act_dim)).copy(), seed)
    return {"object": str(env.target_names(np.arange(1))[0]),
            "hand_used": env.hand_used(np.arange(1))[0].tolist(),
            "zero_plan_m": float(zero["distance"][0]), "best_m": best,
            "best_closest_m": best_closest, "mean_plan_m": float(final["distance"][0]),
            "history": history}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--prior", type=Path, default=Path("models/pulse_x_cpu"))
    p.add_argument("--basis", type=int, default=16, help="residual-basis directions (0: raw z)")
    p.add_argument("--scene", type=Path, default=Path("data/processed/kitchens/tabletop"))
    p.add_argument("--objects", type=Path, default=Path("data/processed/objects"))
    p.add_argument("--pregrasps", type=Path,
                   default=Path("data/processed/pregrasps/pregrasps.npz"))
    p.add_argument("--motions", type=Path, default=Path("data/processed/motions/motions.npz"))
    p.add_argument("--spawn-y", default="hand", choices=("hand", "region"))
    p.add_argument("--seed", type=int, default=1, help="the start: a reset from this seed")
    p.add_argument("--segments", type=int, default=6)
    p.add_argument("--iterations", type=int, default=25)
    p.add_argument("--population", type=int, default=64)
    p.add_argument("--elites", type=int, default=8)
    p.add_argument("--search-seed", type=int, default=0)
    p.add_argument("--substeps", type=int, default=4)
    args = p.parse_args(argv)
    if not 0 < args.elites <= args.population:
        p.error(f"--elites must be in [1, --population], got {args.elites}")
    torch.set_num_threads(1)
    inputs = TabletopPaths(scene=args.scene, objects=args.objects, pregrasps=args.pregrasps,
                           motions=args.motions, prior=args.prior)
    cfg = TabletopConfig(latent_basis=args.basis, spawn_y=args.spawn_y, fixed_start=True)
    env = make_tabletop_env(cfg, args.population, args.substeps, 1, args.seed, inputs)
    out = search(env, args.seed, args.segments, args.iterations, args.elites,
                 np.random.default_rng(args.search_seed))
    env.close()
    env.sim.close()
    print(json.dumps({"prior": str(args.prior), "basis": args.basis, "seed": args.seed,
                      "segments": args.segments, "population": args.population,
                      **{k: v for k, v in out.items() if k != "history"},
                      "history": out["history"]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
