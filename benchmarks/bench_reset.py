"""The MuJoCo Warp backend's reset (issue 20): seconds per ``Simulator.reset`` of K of N worlds,
against the host round trip it replaced, measured in the same run on the same worlds.

- ``host_round_trip``: the previous ``WarpSimulator._reset_rows``: every world's qpos, qvel,
  ctrl and sensordata copied to the host, the K rows written there, all of it copied back
  (four whole-array transfers each way per call, whatever K is);
- ``host_rows``: ``reset`` with NumPy rows (a task that builds its starts on the host): the K
  rows go over, the rest is written on the device through ``wp.to_torch``;
- ``device_rows``: ``reset`` with torch rows already on the device (a device-resident task's,
  e.g. the imitation env's): no host transfer but the [K] bool of the state check.

``ratio`` is host_round_trip / device_rows (above 1: the new path is faster). On a CPU Warp
device the three paths share the memory, so the figure there mostly says that nothing got
slower; the transfers it removes are a GPU's cost (docs/gpu_backend.md). Every path runs
``forward`` on all N worlds (MuJoCo Warp has no per-world forward), which bounds the gain. The
last line is JSON.

    python benchmarks/bench_reset.py [--envs 64 --rows 8 --repeats 20 --device cpu]

The paths run interleaved, round by round, best of ``--repeats``.

Needs the ``warp`` extra (``pip install -e ".[warp]"``).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from pdc.humanoid.builder import build_model
from pdc.sim import make_simulator


def host_round_trip(sim, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
    """The reset of worlds ``ids`` as the backend did it before device-side rows."""
    wp, mjw, m, d = sim._wp, sim._mjw, sim._m, sim._d
    with wp.ScopedDevice(sim.device):
        mask = np.zeros(sim.num_envs, bool)
        mask[ids] = True
        ctrl, sensordata = d.ctrl.numpy().copy(), d.sensordata.numpy().copy()
        mjw.reset_data(m, d, reset=wp.array(mask, dtype=bool))
        host_q, host_v = d.qpos.numpy().copy(), d.qvel.numpy().copy()
        host_q[ids], host_v[ids] = qpos, qvel
        d.qpos.assign(host_q)
        d.qvel.assign(host_v)
        d.ctrl.assign(ctrl)
        mjw.forward(m, d)
        fresh = d.sensordata.numpy().copy()
        sensordata[ids] = fresh[ids]
        d.sensordata.assign(sensordata)
    sim._time[ids] = 0.0


def best_seconds(paths: dict, repeats: int) -> dict[str, float]:
    """{name: best seconds per call} of each (call, sync) in ``paths``, interleaved round by
    round so that load on the cores falls on every path alike."""
    for fn, sync in paths.values():  # warm-up (kernels compiled and loaded)
        fn()
        sync()
    best = {name: float("inf") for name in paths}
    for _ in range(repeats):
        for name, (fn, sync) in paths.items():
            start = time.perf_counter()
            fn()
            sync()
            best[name] = min(best[name], time.perf_counter() - start)
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--rows", type=int, default=8, help="worlds reset per call (K)")
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--device", default="cpu", help="Warp device, e.g. cuda:0")
    args = p.parse_args()
    model = build_model()
    sim = make_simulator("warp", model, args.envs, device=args.device)
    rng = np.random.default_rng(0)
    ids = np.sort(rng.choice(args.envs, size=args.rows, replace=False))
    qpos = np.tile(model.qpos0, (args.rows, 1))
    qpos[:, 7:] += rng.uniform(-0.05, 0.05, (args.rows, model.nq - 7))
    qvel = np.zeros((args.rows, model.nv))
    dev = sim.torch_device
    q_t = torch.as_tensor(qpos, dtype=torch.float32, device=dev)
    v_t = torch.as_tensor(qvel, dtype=torch.float32, device=dev)
    sync = torch.cuda.synchronize if dev.type == "cuda" else (lambda: None)
    wp_sync = sim._wp.synchronize
    figures = best_seconds({
        "host_round_trip": (lambda: host_round_trip(sim, ids, qpos, qvel), wp_sync),
        "host_rows": (lambda: sim.reset(ids, qpos, qvel), wp_sync),
        "device_rows": (lambda: sim.reset(ids, q_t, v_t), lambda: (sync(), wp_sync())),
    }, args.repeats)
    state = sim.state()  # the last reset put the rows where asked
    assert np.allclose(state.qpos[ids], qpos, atol=1e-6)
    sim.close()
    for name, sec in figures.items():
        print(f"{name:16s} {1e3 * sec:8.3f} ms per reset of {args.rows} of {args.envs} worlds")
    out = {"bench": "reset", "device": args.device, "envs": args.envs, "rows": args.rows,
           **{f"{k}_ms": round(1e3 * v, 3) for k, v in figures.items()},
           "ratio": round(figures["host_round_trip"] / figures["device_rows"], 3)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
