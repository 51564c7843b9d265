"""Training throughput across processes: samples per second of PPO on the imitation env (the
``train_imitator`` stage's loop: collect ``horizon`` steps of every env, then the update) for
1 and 2 processes (torchrun, gloo, data-parallel; pdc.rl.distributed) and 16, 64 and 256 envs
per process, in one run.

    python benchmarks/bench_scaling.py [--nproc 1 2] [--envs 16 64 256] [--iterations 2]
        [--warmup 1] [--horizon 16] [--threads 0] [--motions data/processed/motions/motions.npz]
        [--backend cpu|warp] [--device cuda:0] [--resident off on]

On a GPU (issue 20): ``--backend warp --device cuda:0 --resident off on --nproc 1 --envs 1024
4096 16384`` times the imitation env on MuJoCo Warp with the task math on the host and on the
device (``env.device_resident``: the policy and PPO's storage there too).

Each configuration runs in fresh processes (``--worker``): ``warmup`` untimed iterations, then
``iterations`` timed ones (barrier to barrier); samples = iterations x horizon x envs x nproc.
The networks and PPO settings are the mini ``train_imitator`` params (MLP 256, 256; epochs 4,
minibatches 4), one torch thread per process; simulation threads ``--threads`` (0: the stage's
default, the CPUs shared out among the processes). The last line is JSON: per configuration
``samples_per_s``, ``collect_s`` and ``update_s`` per iteration, ``ratio`` to the 1-process /
16-env baseline of this run (the first configuration when there is none; with ``--resident
off on`` also ``resident_vs_host`` per process and env count), and ``vs_paper`` (the paper: 5 x 10^9 samples in 10 days on 8
GPUs, about 5,800 samples/s). Also the 1-minute load average before and after: on a shared
machine the figures move with the other work.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PAPER_SAMPLES_PER_S = 5e9 / (10 * 24 * 3600)  # ~5,787
REPO = Path(__file__).resolve().parents[1]


def worker(args) -> None:
    """One configuration in this process (or this torchrun rank): time the training loop."""
    import torch

    from pdc.config import from_dict, load_section
    from pdc.data.motionlib import MotionLibrary
    from pdc.rl import distributed
    from pdc.rl.runner import Runner
    from pdc.train.imitator import TrainImitatorConfig, make_env, make_policy

    torch.set_num_threads(1)
    with distributed.process_group("auto"):
        base = load_section(TrainImitatorConfig, "train_imitator", REPO / "params.yaml")
        cfg = dataclasses.replace(
            base, num_envs=args.envs[0], num_threads=args.threads, sim_backend=args.backend,
            sim_device=args.device,
            env=dataclasses.replace(base.env, device_resident=args.resident[0] == "on"),
            ppo=dataclasses.replace(base.ppo, horizon=args.horizon),
            runner=from_dict(type(base.runner), {"iterations": 1 << 30, "save_every": 1 << 30,
                                                 "progress": False}))
        env = make_env(distributed.rank_config(cfg), MotionLibrary.load(args.motions))
        policy = make_policy(cfg, env.obs_dim, env.act_dim).to(env.device)
        with tempfile.TemporaryDirectory() as tmp:
            runner = Runner(env, policy, cfg.ppo, cfg.runner, Path(tmp) / f"r{distributed.rank()}",
                            device=env.device)
            runner.obs = env.reset()
            collect = update = 0.0
            for i in range(args.warmup + args.iterations):
                if i == args.warmup:
                    distributed.barrier()
                    start = time.perf_counter()
                    collect = update = 0.0
                t0 = time.perf_counter()
                runner.collect()
                t1 = time.perf_counter()
                runner.ppo.update()
                collect += t1 - t0
                update += time.perf_counter() - t1
            distributed.barrier()
            seconds = time.perf_counter() - start
        env.sim.close()
        world = distributed.world_size()
        samples = args.iterations * args.horizon * cfg.num_envs * world
        if distributed.is_main():
            Path(args.out).write_text(json.dumps({
                "nproc": world, "envs_per_proc": cfg.num_envs, "envs": cfg.num_envs * world,
                "resident": args.resident[0], "device": str(env.device),
                "sim_threads": env.sim.num_threads, "samples": samples, "seconds": seconds,
                "samples_per_s": samples / seconds,
                "collect_s": collect / args.iterations, "update_s": update / args.iterations}))


def run_config(nproc: int, envs: int, resident: str, args) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.json"
        flags = ["--worker", "--out", str(out), "--envs", str(envs), "--motions", args.motions,
                 "--iterations", str(args.iterations), "--warmup", str(args.warmup),
                 "--horizon", str(args.horizon), "--threads", str(args.threads),
                 "--backend", args.backend, "--device", args.device, "--resident", resident]
        script = str(Path(__file__).resolve())
        cmd = ([sys.executable, script] if nproc == 1 else
               [sys.executable, "-m", "torch.distributed.run", "--standalone",
                f"--nproc-per-node={nproc}", script])
        env = {**os.environ, "OMP_NUM_THREADS": "1",
               "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO),
                                                           os.environ.get("PYTHONPATH")]))}
        done = subprocess.run(cmd + flags, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stdout}\n{done.stderr}")
        return json.loads(out.read_text())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--nproc", type=int, nargs="+", default=[1, 2])
    p.add_argument("--envs", type=int, nargs="+", default=[16, 64, 256],
                   help="envs per process")
    p.add_argument("--iterations", type=int, default=2, help="timed PPO iterations")
    p.add_argument("--warmup", type=int, default=1, help="untimed iterations first")
    p.add_argument("--horizon", type=int, default=16, help="steps per env per iteration")
    p.add_argument("--threads", type=int, default=0,
                   help="simulation threads per process (0: the CPUs shared out)")
    p.add_argument("--motions", default=str(REPO / "data/processed/motions/motions.npz"))
    p.add_argument("--backend", choices=["cpu", "warp"], default="cpu", help="simulator")
    p.add_argument("--device", default="", help="warp: its device (empty: the stage's default)")
    p.add_argument("--resident", nargs="+", choices=["off", "on"], default=["off"],
                   help="env.device_resident: the task math on the host (off) / the sim device")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--out", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        worker(args)
        return
    if not Path(args.motions).is_file():
        sys.exit(f"{args.motions}: missing (run `dvc repro retarget`, or pass --motions)")
    load_start = os.getloadavg()[0]
    results = []
    for nproc in args.nproc:
        for envs in args.envs:
            for resident in args.resident:
                r = run_config(nproc, envs, resident, args)
                results.append(r)
                print(f"{nproc} process(es) x {envs} envs ({r['sim_threads']} sim thread(s) "
                      f"each, resident {resident}, {r['device']}): {r['samples_per_s']:.0f} "
                      f"samples/s (per iteration: collect {r['collect_s']:.2f} s, update "
                      f"{r['update_s']:.2f} s)", flush=True)
    base = next((r for r in results if r["nproc"] == 1 and r["envs_per_proc"] == 16
                 and r["resident"] == args.resident[0]), results[0])
    resident_vs_host = {}
    for r in results:
        host = next((h for h in results if h["resident"] == "off" and h["nproc"] == r["nproc"]
                     and h["envs_per_proc"] == r["envs_per_proc"]), None)
        if r["resident"] == "on" and host is not None:
            resident_vs_host[f"{r['nproc']}x{r['envs_per_proc']}"] = round(
                r["samples_per_s"] / host["samples_per_s"], 4)
    for r in results:
        r["ratio"] = r["samples_per_s"] / base["samples_per_s"]
        r["vs_paper"] = r["samples_per_s"] / PAPER_SAMPLES_PER_S
        for k in ("seconds", "samples_per_s", "collect_s", "update_s", "ratio", "vs_paper"):
            r[k] = round(r[k], 4 if k in ("ratio", "vs_paper") else 3)
    best = max(results, key=lambda r: r["samples_per_s"])
    print(f"best {best['samples_per_s']:.0f} samples/s ({best['nproc']} x "
          f"{best['envs_per_proc']} envs) = {best['vs_paper']:.3f} of the paper's "
          f"{PAPER_SAMPLES_PER_S:.0f}")
    print(json.dumps({"benchmark": "scaling", "task": "imitation (train_imitator mini params)",
                      "horizon": args.horizon, "iterations": args.iterations,
                      "warmup": args.warmup, "cpus": os.cpu_count(),
                      "baseline": f"{base['nproc']}x{base['envs_per_proc']}",
                      "paper_samples_per_s": round(PAPER_SAMPLES_PER_S, 1),
                      "load_avg_start": round(load_start, 2),
                      "load_avg_end": round(os.getloadavg()[0], 2),
                      "backend": args.backend,
                      "ratios": {f"{r['nproc']}x{r['envs_per_proc']}"
                                 + ("" if len(args.resident) == 1 else f"/{r['resident']}"):
                                 r["ratio"] for r in results},
                      "resident_vs_host": resident_vs_host,
                      "results": results}))


if __name__ == "__main__":
    main()
