"""Policy steps per second of the tabletop env with the agent's view rendered every step (stereo
80x80 by default, segmentation for the target mask included), against physics alone (the env
step: simulation, PULSE-X decoding, rewards) and rendering alone (the view of a fixed state),
for 16 and 64 envs, in one run. Needs the mini pipeline's artifacts (``make run``).

    MUJOCO_GL=egl python benchmarks/bench_vision.py [--envs 16 64] [--steps 20]
        [--modality stereo] [--size 80]

The last line is JSON: per env count ``physics_steps_per_s``, ``render_steps_per_s``,
``full_steps_per_s`` (env steps of all envs per second = samples/s), and the ratios
``full_vs_physics`` and ``full_vs_render``.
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
from pdc.train.oracle import TabletopPaths, make_tabletop_env  # noqa: E402

def rate(fn, steps: int, num_envs: int) -> float:
    """Env-steps (samples) per second of ``fn`` called ``steps`` times after one warm-up."""
    fn()
    t = time.perf_counter()
    for _ in range(steps):
        fn()
    return steps * num_envs / (time.perf_counter() - t)


def measure(num_envs: int, steps: int, modality: str, size: int) -> dict:
    env = make_tabletop_env(TabletopConfig(), num_envs, 4, 0, 0, TabletopPaths.mini())
    env.reset()
    zero = torch.zeros(num_envs, env.act_dim)

    def physics():
        env.step(zero)

    def render():
        env.render_view(modality, size)

    def full():
        env.step(zero)
        env.render_view(modality, size)

    out = {"physics_steps_per_s": rate(physics, steps, num_envs),
           "render_steps_per_s": rate(render, steps, num_envs),
           "full_steps_per_s": rate(full, steps, num_envs)}
    out["full_vs_physics"] = out["full_steps_per_s"] / out["physics_steps_per_s"]
    out["full_vs_render"] = out["full_steps_per_s"] / out["render_steps_per_s"]
    env.close()
    env.sim.close()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, nargs="+", default=[16, 64])
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--modality", default="stereo")
    p.add_argument("--size", type=int, default=80)
    args = p.parse_args()
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore")
    result = {"modality": args.modality, "size": args.size, "cpus": os.cpu_count()}
    for n in args.envs:
        r = measure(n, args.steps, args.modality, args.size)
        result[str(n)] = {k: round(v, 3) for k, v in r.items()}
        print(f"{n} envs: physics {r['physics_steps_per_s']:.0f} steps/s, rendering "
              f"{r['render_steps_per_s']:.0f}, both {r['full_steps_per_s']:.0f} "
              f"({r['full_vs_physics']:.2f} of physics alone)")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
