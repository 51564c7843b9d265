"""The imitation observation's cost: ``proprioception`` + ``imitation_goal`` (heading-frame
pieces as a yaw rotation's cos and sin) against their definitions written with quaternion
rotations (``*_by_quaternions``, the code before), on the same batch, in one run.

    python benchmarks/bench_observations.py [--envs 32] [--repeats 300]

Inputs: random states of ``--envs`` humanoids (52 bodies, 30 hand contact sensors) and random
reference frames, float64 as the simulator gives them. Each variant is timed ``repeats`` times
(best of 3 rounds, one thread: NumPy's element-wise work does not thread). The outputs are
checked equal (to 1e-12) first. The last line is JSON: milliseconds per call of each variant and
``speedup`` (definition over fast path). Training spends this once per env step
(``ImitationEnv._observe``): ``benchmarks/bench_train.py`` shows its share of an iteration.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=32)
    p.add_argument("--repeats", type=int, default=300)
    args = p.parse_args()

    import numpy as np

    from pdc.data import rotations as rot
    from pdc.envs import observations as obs

    rng = np.random.default_rng(0)
    n, b = args.envs, 52

    def quats():
        return rot.quat_normalize(rng.normal(size=(n, b, 4)))

    state = (rng.normal(size=(n, b, 3)), quats(), rng.normal(size=(n, b, 3)),
             rng.normal(size=(n, b, 3)))
    ref = (rng.normal(size=(n, b, 3)), quats().astype(np.float32).astype(np.float64),
           rng.normal(size=(n, b, 3)), rng.normal(size=(n, b, 3)))
    force = rng.normal(size=(n, 30, 3))
    variants = {
        "fast": lambda: (obs.proprioception(*state, force), obs.imitation_goal(*state, *ref)),
        "quaternions": lambda: (obs.proprioception_by_quaternions(*state, force),
                                obs.imitation_goal_by_quaternions(*state, *ref))}
    for a, q in zip(variants["fast"](), variants["quaternions"]()):
        np.testing.assert_allclose(a, q, atol=1e-12)

    ms = {}
    for name, fn in variants.items():
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(args.repeats):
                fn()
            best = min(best, (time.perf_counter() - t0) / args.repeats)
        ms[name] = best * 1e3
    result = {"benchmark": "observations", "envs": n, "repeats": args.repeats,
              "fast_ms": round(ms["fast"], 3), "quaternions_ms": round(ms["quaternions"], 3),
              "speedup": round(ms["quaternions"] / ms["fast"], 2),
              "load_avg": round(os.getloadavg()[0], 2)}
    print(f"{n} envs: {ms['fast']:.2f} ms a step (quaternion definitions {ms['quaternions']:.2f}"
          f" ms): {result['speedup']:.2f}x")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
