"""Where a DAgger iteration of ``distill_prior`` spends its time, and what the update's torch
threads buy: the mini params' collect (student acting, teacher labelling, physics) and update
(epochs x minibatches Adam steps of the PULSE-X student), with the update on one intra-op thread
(the baseline: the section's ``torch_threads``) and on ``--update-threads``, in one run.

    python benchmarks/bench_distill.py [--teacher models/phc_x] [--iterations 6] [--warmup 2]
        [--update-threads 2] [--motions data/processed/motions/motions.npz]

Needs a trained teacher (``dvc repro train_imitator``). Each timed iteration is one collect and
one update; the two thread settings alternate iteration by iteration on the same trainer, so
both see the same machine (on a shared one the speed drifts within minutes). The trainer writes
nothing (its checkpoint folder is a temporary one).

The last line is JSON: ``collect_s`` and ``update_s`` per iteration for each setting,
``iteration_s`` and ``samples_per_s`` for each, ``ratio`` (samples/s with the update on
``--update-threads`` over the baseline's) and ``update_ratio`` (the baseline's update time over
the other's). The 1-minute load average is printed beside them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from pdc.config import load_section  # noqa: E402
from pdc.rl.runner import intra_op_threads  # noqa: E402
from pdc.train.prior import build_trainer  # noqa: E402
from pdc.train.prior_config import DistillPriorConfig, PriorPaths  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--teacher", default="models/phc_x")
    parser.add_argument("--motions", default="data/processed/motions/motions.npz")
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--iterations", type=int, default=6, help="timed, per setting")
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--update-threads", type=int, default=2)
    args = parser.parse_args(argv)
    teacher = ROOT / args.teacher
    if not (teacher / "policy.pt").is_file():
        raise SystemExit(f"{teacher}/policy.pt: no teacher (dvc repro train_imitator first)")
    cfg = load_section(DistillPriorConfig, "distill_prior", ROOT / args.params)
    base_threads = max(cfg.torch_threads, 1)
    torch.set_num_threads(base_threads)
    cfg = dataclasses.replace(cfg, dagger=dataclasses.replace(cfg.dagger, progress=False))
    settings = {"baseline": base_threads, "update_threads": args.update_threads}
    times = {name: {"collect": [], "update": []} for name in settings}
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        paths = PriorPaths(teacher=teacher, motions=ROOT / args.motions,
                           checkpoints=Path(tmp) / "ckpt", model_dir=Path(tmp) / "model",
                           metrics=Path(tmp) / "m.json", plots=Path(tmp) / "p.csv")
        trainer, _ = build_trainer(cfg, paths)
        d, names = cfg.dagger, list(settings)
        for i in range(args.warmup + 2 * args.iterations):
            name = names[i % 2]
            t0 = time.perf_counter()
            rollout, _ = trainer.collector.collect(d.horizon, trainer.student_act,
                                                   trainer.teacher_act)
            t1 = time.perf_counter()
            with intra_op_threads(settings[name]):
                trainer.update(rollout, cfg.loss.kl_weight_start)
            t2 = time.perf_counter()
            if i >= args.warmup:
                times[name]["collect"].append(t1 - t0)
                times[name]["update"].append(t2 - t1)
        trainer.env.sim.close()
    samples = d.horizon * cfg.num_envs
    out: dict = {"benchmark": "distill", "task": "distill_prior mini params (DAgger)",
                 "envs": cfg.num_envs, "horizon": d.horizon, "epochs": d.epochs,
                 "minibatches": d.minibatches, "iterations": args.iterations,
                 "cpus": os.cpu_count(), "threads": settings}
    for name, t in times.items():
        collect, update = statistics.median(t["collect"]), statistics.median(t["update"])
        out[name] = {"collect_s": round(collect, 4), "update_s": round(update, 4),
                     "iteration_s": round(collect + update, 4),
                     "samples_per_s": round(samples / (collect + update), 1)}
    out["ratio"] = round(out["update_threads"]["samples_per_s"]
                         / out["baseline"]["samples_per_s"], 3)
    out["update_ratio"] = round(out["baseline"]["update_s"] / out["update_threads"]["update_s"],
                                3)
    out["load_avg_start"], out["load_avg_end"] = load_start, os.getloadavg()[0]
    print(f"{cfg.num_envs} envs: update {out['baseline']['update_s']:.3f} s on {base_threads} "
          f"thread(s), {out['update_threads']['update_s']:.3f} s on {args.update_threads}; "
          f"iteration {out['baseline']['iteration_s']:.3f} -> "
          f"{out['update_threads']['iteration_s']:.3f} s (ratio {out['ratio']})")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
