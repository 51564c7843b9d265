"""Policy steps per second of the tabletop env and of a kitchen env with the agent's view
rendered every step (stereo 80x80 by default, target mask included), against physics alone (the
env step: simulation, PULSE-X decoding, rewards) and rendering alone (the view of a fixed
state), in one run: the three are timed in alternating rounds, so a load that changes during the
run touches all three alike. Needs the mini pipeline's artifacts (``make run``).

    MUJOCO_GL=egl python benchmarks/bench_vision.py [--scenes tabletop kitchen] [--envs 16]
        [--steps 20] [--rounds 4] [--modality stereo] [--size 80]

The last line is JSON: per scene and env count ``physics_steps_per_s``,
``render_steps_per_s``, ``full_steps_per_s`` (env steps of all envs per second = samples/s),
``render_scene_grid_steps_per_s`` (rendering alone with the floor drawn as the scene's own 0.1 m
grid, not the view's ``RENDER_PLANE_GRID``: the lever's baseline), and the ratios
``full_vs_physics``, ``full_vs_render`` and ``plane_grid_speedup`` (rendering alone over its
scene-grid baseline); ``load`` is the 1-minute load average before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from pdc.envs.tabletop import TabletopConfig  # noqa: E402
from pdc.envs.tabletop_view import RENDER_QUALITY  # noqa: E402
from pdc.vision.factory import make_render_pool  # noqa: E402
from pdc.vision.view import MODALITIES  # noqa: E402
from pdc.train.oracle import TabletopPaths, make_tabletop_env  # noqa: E402


def make_env(scene: str, num_envs: int):
    """The tabletop env, or the first training kitchen's env, with ``num_envs`` envs."""
    paths = TabletopPaths.mini()
    if scene == "tabletop":
        return make_tabletop_env(TabletopConfig(), num_envs, 4, 0, 0, paths)
    from pdc.train.kitchen import KitchenPaths, TrainKitchenConfig, make_kitchen_env
    kpaths = KitchenPaths(kitchens=paths.scene.parent, objects=paths.objects,
                          pregrasps=paths.pregrasps, motions=paths.motions, prior=paths.prior,
                          tabletop=paths.prior)  # no tabletop policy is loaded
    cfg = TrainKitchenConfig(num_threads=1)
    multi = make_kitchen_env(cfg, kpaths, "train", "train", num_envs, "stereo", 80, 0,
                             max_scenes=1)
    return multi.envs[0].env  # the KitchenEnv (its render_view counts Succ_search pixels)


def measure(scene: str, num_envs: int, steps: int, rounds: int, modality: str,
            size: int) -> dict:
    env = make_env(scene, num_envs)
    env.reset()
    zero = torch.zeros(num_envs, env.act_dim)

    def physics():
        env.step(zero)

    def render():
        env.render_view(modality, size)

    def full():
        env.step(zero)
        env.render_view(modality, size)

    render()  # the env's own pool; then the same pool but for the floor's grid: the scene's
    ours = env._pool
    fine = make_render_pool(env.render_backend, env.scene.model, MODALITIES[modality], size,
                            size, device=env.render_device or None, depth=modality == "rgbd",
                            segmentation=True, quality=RENDER_QUALITY)

    def render_scene_grid():
        env._pool = fine
        try:
            env.render_view(modality, size)
        finally:
            env._pool = ours

    fns = {"physics": physics, "render": render, "full": full,
           "render_scene_grid": render_scene_grid}
    spent = dict.fromkeys(fns, 0.0)
    for fn in fns.values():  # warm-up
        fn()
    per_round = max(1, steps // rounds)
    for _ in range(rounds):
        for name, fn in fns.items():
            t = time.perf_counter()
            for _ in range(per_round):
                fn()
            spent[name] += time.perf_counter() - t
    out = {f"{k}_steps_per_s": rounds * per_round * num_envs / v for k, v in spent.items()}
    out["full_vs_physics"] = out["full_steps_per_s"] / out["physics_steps_per_s"]
    out["full_vs_render"] = out["full_steps_per_s"] / out["render_steps_per_s"]
    out["plane_grid_speedup"] = out["render_steps_per_s"] / out["render_scene_grid_steps_per_s"]
    fine.close()
    env.close()
    env.sim.close()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenes", nargs="+", default=["tabletop", "kitchen"],
                   choices=["tabletop", "kitchen"])
    p.add_argument("--envs", type=int, nargs="+", default=[16])
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--modality", default="stereo")
    p.add_argument("--size", type=int, default=80)
    args = p.parse_args()
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore")
    result = {"modality": args.modality, "size": args.size, "cpus": os.cpu_count(),
              "load": [round(os.getloadavg()[0], 2)]}
    for scene in args.scenes:
        for n in args.envs:
            r = measure(scene, n, args.steps, args.rounds, args.modality, args.size)
            result.setdefault(scene, {})[str(n)] = {k: round(v, 3) for k, v in r.items()}
            print(f"{scene}, {n} envs: physics {r['physics_steps_per_s']:.0f} steps/s, "
                  f"rendering {r['render_steps_per_s']:.0f}, both {r['full_steps_per_s']:.0f} "
                  f"({r['full_vs_physics']:.2f} of physics alone)", flush=True)
    result["load"].append(round(os.getloadavg()[0], 2))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
