"""Simulator throughput: env-steps per second (N envs x policy steps per second, one policy step
= 4 physics substeps at 120 Hz) through the ``Simulator`` interface, against raw stepping of the
same model on the same threads with no Python in the loop, measured in the same run.

For each N (default 64 and 256), from the default standing pose with fixed random-ish PD
targets, best of ``--repeats`` interleaved runs of the same trajectory segment:

- ``interface``: ``CpuSimulator``: set_targets + step + state every policy step;
- ``raw_batch``: one ``mujoco.batch.Batch.step`` call for all the substeps;
- ``batch_loop``: one ``Batch.step`` call of 4 substeps per policy step, nothing else (no
  stage at the new state, no state read): the like-for-like partner of ``rollout_loop``;
- ``rollout_loop``: the best case of a ``mujoco.rollout`` backend, one ``Rollout.rollout`` call
  of 4 substeps per policy step carrying the physics state (no warm start carried, no body
  state extracted);
- ``raw_rollout``: one ``Rollout.rollout`` call for all the substeps.

``ratio`` is interface / the faster raw figure (target at least 0.7). The last line is JSON.
It records the 1-minute load average before and after: with other work on the cores, the
per-step loops suffer more than the single raw calls (every call waits for its slowest thread),
so compare ratios from quiet runs.

    python benchmarks/bench_sim.py [--envs 64 256 --env-steps 1536 --repeats 5 --threads 2]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import mujoco
import numpy as np
from mujoco import rollout
from mujoco.batch import Batch

from pdc.humanoid.builder import build_model
from pdc.sim import CpuSimulator
from pdc.sim.cpu import available_cpus

TARGET_RATIO = 0.7


def fixed_targets(model: mujoco.MjModel, num: int) -> np.ndarray:
    lo, hi = model.actuator_ctrlrange.T
    return lo + (hi - lo) * np.random.default_rng(0).uniform(0.4, 0.6, size=(num, model.nu))


def time_interface(sim: CpuSimulator, targets: np.ndarray, steps: int) -> tuple[float, np.ndarray]:
    n = sim.num_envs
    sim.reset(np.arange(n), np.tile(sim.qpos0, (n, 1)), np.zeros((n, sim.nv)))
    sim.set_targets(targets)
    sim.step()  # warm-up, not timed
    start = time.perf_counter()
    for _ in range(steps):
        sim.set_targets(targets)
        sim.step()
        state = sim.state()
    return n * steps / (time.perf_counter() - start), state.qpos


def time_raw_batch(batch: Batch, targets: np.ndarray, steps: int, substeps: int,
                   loop: bool = False) -> tuple[float, np.ndarray]:
    """One Batch call for all substeps, or (``loop``) one call per policy step."""
    batch.reset()
    batch.ctrl = targets
    batch.step(nstep=substeps)  # warm-up, as above
    start = time.perf_counter()
    if loop:
        for _ in range(steps):
            batch.step(nstep=substeps)
    else:
        batch.step(nstep=substeps * steps)
    return batch.nsim * steps / (time.perf_counter() - start), np.array(batch.qpos)


class RolloutRunner:
    """Fixed-size buffers for ``Rollout.rollout`` with skip_checks (its fastest path)."""

    def __init__(self, model: mujoco.MjModel, num: int, threads: int, targets: np.ndarray):
        self.model, self.num = model, num
        self.pool = rollout.Rollout(nthread=threads)
        self.datas = [mujoco.MjData(model) for _ in range(max(1, threads))]
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        state0 = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, state0, spec)
        self.state0 = np.tile(state0, (num, 1))
        self.targets = targets

    def run(self, nstep: int, calls: int) -> np.ndarray:
        state = self.state0.copy()
        control = np.ascontiguousarray(np.repeat(self.targets[:, None], nstep, axis=1))
        out = np.empty((self.num, nstep, state.shape[1]))
        sensors = np.empty((self.num, nstep, self.model.nsensordata))
        for _ in range(calls):
            self.pool.rollout([self.model] * self.num, self.datas, state, control, nstep=nstep,
                              state=out, sensordata=sensors, skip_checks=True)
            state = np.ascontiguousarray(out[:, -1])
        return state

    def time_loop(self, steps: int, substeps: int) -> float:
        self.run(substeps, 1)  # warm-up
        start = time.perf_counter()
        self.run(substeps, steps)
        return self.num * steps / (time.perf_counter() - start)

    def time_raw(self, steps: int, substeps: int) -> float:
        self.run(substeps, 1)
        start = time.perf_counter()
        self.run(substeps * steps, 1)
        return self.num * steps / (time.perf_counter() - start)


def bench(model: mujoco.MjModel, num: int, steps: int, repeats: int, threads: int,
          substeps: int) -> dict:
    targets = fixed_targets(model, num)
    sim = CpuSimulator(model, num, substeps=substeps, num_threads=threads)
    batch = Batch(model, num, threads)
    runner = RolloutRunner(model, num, threads, targets)
    runs: dict[str, list[float]] = {"interface": [], "raw_batch": [], "batch_loop": [],
                                    "rollout_loop": [], "raw_rollout": []}
    identical = True
    for _ in range(repeats):
        rate, qpos_sim = time_interface(sim, targets, steps)
        runs["interface"].append(rate)
        rate, qpos_raw = time_raw_batch(batch, targets, steps, substeps)
        runs["raw_batch"].append(rate)
        identical &= bool(np.array_equal(qpos_sim, qpos_raw))
        runs["batch_loop"].append(time_raw_batch(batch, targets, steps, substeps, loop=True)[0])
        runs["rollout_loop"].append(runner.time_loop(steps, substeps))
        runs["raw_rollout"].append(runner.time_raw(steps, substeps))
    sim.close()
    best = {k: max(v) for k, v in runs.items()}
    raw = max(best["raw_batch"], best["raw_rollout"])
    out = {f"{k}_env_steps_per_s": round(v, 1) for k, v in best.items()}
    out.update({f"{k}_median": round(float(np.median(v)), 1) for k, v in runs.items()})
    out.update(steps=steps, unstable=sim.num_unstable, interface_equals_raw=identical,
               ratio=round(best["interface"] / raw, 3),
               ratio_vs_raw_batch=round(best["interface"] / best["raw_batch"], 3))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", type=int, nargs="+", default=[64, 256])
    parser.add_argument("--env-steps", type=int, default=1536,
                        help="env-steps per measurement; policy steps = this / envs")
    parser.add_argument("--steps", type=int, default=None,
                        help="policy steps per measurement (overrides --env-steps)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=None, help="default: all CPUs")
    parser.add_argument("--substeps", type=int, default=4)
    args = parser.parse_args()
    threads = args.threads or available_cpus()
    load_start = os.getloadavg()[0]
    model = build_model()
    results = {}
    for num in args.envs:
        steps = args.steps or max(4, args.env_steps // num)
        res = bench(model, num, steps, args.repeats, threads, args.substeps)
        results[str(num)] = res
        print(f"{num:4d} envs x {steps} steps: interface {res['interface_env_steps_per_s']:8.0f}"
              f"  raw batch {res['raw_batch_env_steps_per_s']:8.0f}"
              f"  batch loop {res['batch_loop_env_steps_per_s']:8.0f}"
              f"  rollout loop {res['rollout_loop_env_steps_per_s']:8.0f}"
              f"  raw rollout {res['raw_rollout_env_steps_per_s']:8.0f} env-steps/s"
              f"  ratio {res['ratio']:.3f}", flush=True)
    ratio = min(r["ratio"] for r in results.values())
    print(json.dumps({"benchmark": "sim", "backend": "cpu (mujoco.batch.Batch)",
                      "threads": threads, "substeps": args.substeps, "mujoco": mujoco.__version__,
                      "load_avg_start": round(load_start, 2),
                      "load_avg_end": round(os.getloadavg()[0], 2), "results": results,
                      "ratio_min": ratio, "target_ratio": TARGET_RATIO,
                      "ok": ratio >= TARGET_RATIO}))


if __name__ == "__main__":
    main()
