"""Evaluate every checkpoint of an imitator run and plot success and E_mpjpe against samples.

    python -m pdc.tools.imitator_curve --checkpoints checkpoints/phc_x \
        --motions data/processed/motions/motions.npz --out docs/img/phc_x_curve.png

Each checkpoint's policy runs every clip once with deterministic actions (the same evaluation as
``metrics/phc_x.json``); the figures go to a CSV beside the PNG.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from tqdm import tqdm  # noqa: E402

from pdc.config import from_dict  # noqa: E402
from pdc.data.motionlib import MotionLibrary  # noqa: E402
from pdc.eval.imitation import evaluate_imitation  # noqa: E402
from pdc.rl.checkpoint import list_checkpoints, load_checkpoint  # noqa: E402
from pdc.train.imitator import (TrainImitatorConfig, deterministic, make_env,  # noqa: E402
                                make_policy)


def evaluate_checkpoints(checkpoints: Path, motions: Path) -> list[dict]:
    found = list_checkpoints(checkpoints)
    if not found:
        raise SystemExit(f"{checkpoints}: no checkpoints")
    first = load_checkpoint(found[0][1])
    cfg = from_dict(TrainImitatorConfig, first["config"]["train_imitator"], "checkpoint config")
    env = make_env(cfg, MotionLibrary.load(motions))
    policy = make_policy(cfg, env.obs_dim, env.act_dim)
    rows = []
    for _, path in tqdm(found, desc="evaluate", unit="ckpt"):
        state = load_checkpoint(path)
        policy.load_state_dict(state["ppo"]["model"])
        summary = evaluate_imitation(env, deterministic(policy))["summary"]
        rows.append({"iteration": state["iteration"], "samples": state["samples"], **summary})
    env.sim.close()
    return rows


def panel(ax, x: list, rows: list[dict], xlabel: str) -> None:
    """Success (%, left axis) and E_mpjpe, E_g-mpjpe (mm, right axis) of ``rows`` against
    ``x`` on one matplotlib axis."""
    ax.plot(x, [100 * r["success_rate"] for r in rows], "o-", color="tab:green")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate (%)", color="tab:green")
    ax.set_ylim(-2, 102)
    ax2 = ax.twinx()
    ax2.plot(x, [r["mpjpe_mm"] for r in rows], "s-", color="tab:blue", label="E_mpjpe")
    ax2.plot(x, [r["g_mpjpe_mm"] for r in rows], "^--", color="tab:purple",
             label="E_g-mpjpe")
    ax2.set_ylabel("error (mm)")
    ax2.legend(loc="upper right")


def plot(rows: list[dict], out: Path, title: str) -> None:
    fig, ax = plt.subplots(figsize=(7, 3.6))
    panel(ax, [r["samples"] for r in rows], rows, "samples")
    ax.set_title(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoints", type=Path, default=Path("checkpoints/phc_x"))
    parser.add_argument("--motions", type=Path,
                        default=Path("data/processed/motions/motions.npz"))
    parser.add_argument("--out", type=Path, default=Path("phc_x_curve.png"))
    parser.add_argument("--title", default="PHC-X on the mini clips (CPU)")
    args = parser.parse_args(argv)
    rows = evaluate_checkpoints(args.checkpoints, args.motions)
    with args.out.with_suffix(".csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    plot(rows, args.out, args.title)
    print(f"wrote {args.out} and {args.out.with_suffix('.csv')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
