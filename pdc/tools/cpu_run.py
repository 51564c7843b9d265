"""A long CPU training run, its result file and its curve: one command per stage.

    python -m pdc.tools.cpu_run train_imitator [--params params.yaml --overrides params-cpu.yaml]
    python -m pdc.tools.cpu_run distill_prior     # from the imitator's long run (models/phc_x_cpu)
    python -m pdc.tools.cpu_run train_oracle      # in the prior's long run (models/pulse_x_cpu)
    python -m pdc.tools.cpu_run train_tabletop    # the visual policy (stereo), same prior

The stage's section of ``params.yaml`` with ``params-cpu.yaml``'s section merged over it (key by
key) trains in its own folders, beside the mini run's and never in them:

    checkpoints/<name>_cpu/   checkpoints, history.csv, TensorBoard (resumable: run it again)
    models/<name>_cpu/        the model folder, metrics.json (headline), metrics_details.json,
                              train.csv

Then every kept checkpoint is evaluated (the stage's own evaluation), and two files are written:

    docs/results/<name>_cpu.json   the final metrics, the untrained figures, samples, training
                                   hours and seconds (the history's collection + update
                                   time), cores, the command, the git revision (and the one
                                   the run started at), the overrides, every checkpoint's
                                   figures and the first checkpoint that meets the stage's
                                   target (imitator: success >= 0.95, E_mpjpe <= 40 mm; state
                                   oracle: median pre-grasp distance at contact start <= 0.10
                                   m and a pick-up rate above 0, on the training objects;
                                   visual policy: that median at most half the untrained
                                   policy's), and the checkpoint best by the target's first
                                   figure (``best``: the final policy is the last one)
    docs/img/<name>_cpu_run.png    the stage's figures against samples and against wall-clock
                                   (imitator: success, E_mpjpe; tabletop: the pre-grasp
                                   distance, pick-up and success rates)

The runs chain: the prior's is distilled from the imitator's long run (``models/phc_x_cpu``; its
target is the student within 0.10 of the teacher's success and 25 mm of its E_mpjpe, and its
curve shows the student's success and E_mpjpe), and the oracle's and the visual policy's act
through the prior's long run (``models/pulse_x_cpu``). The tabletop results also hold the final
policy's figures on both object splits (``splits``: ``train`` and ``test``, each with success,
pick-up rate, E_pos and the distances, per object too).

Killed, it resumes from its newest checkpoint; finished, it only re-evaluates and rewrites the two
files. ``--train-only`` trains (or resumes) and stops there: the model folder is written, the
checkpoints are not evaluated and neither file is (a teacher for the next run in the chain,
when its own curve is not wanted now; run again without it to write them).

``--tag NAME`` runs an experiment beside the long run, never over it: every folder and file above
becomes ``<name>_cpu_<NAME>`` (a lever tried with its own ``--overrides`` file, for example
100 oracle iterations in 16 basis directions: docs/experiments/basis-16-directions.md). With
``--from CKPT`` (only with ``--tag``) the experiment starts from a checkpoint of the same
stage, weights, optimizer and iteration count, under its own params: a lever tried from the end
of a long run (its iterations are the total, CKPT's included; the grasp term from the oracle's
1,200th iteration: docs/experiments/wrist-and-grasp-terms.md). Its folder is seeded once,
when it has no checkpoint; run again, the experiment resumes as any other. At another
``num_envs`` than CKPT's the envs' own state (bodies, episodes, exploration noise) is dropped
and the experiment starts fresh episodes with CKPT's weights, optimizer and iteration count
(twice the batch from the oracle's iteration 1,200:
docs/experiments/authority-from-tabletop-starts.md).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import logging
import os
import pickle
import re
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import torch  # noqa: E402

from pdc.config import from_dict, load_params  # noqa: E402
from pdc.io import write_json  # noqa: E402
from pdc.rl.checkpoint import latest_checkpoint, load_checkpoint  # noqa: E402
from pdc.tools import oracle_curve, prior_curve  # noqa: E402
from pdc.tools.imitator_curve import evaluate_checkpoints, panel  # noqa: E402
from pdc.train.imitator import ImitatorPaths, TrainImitatorConfig, train_imitator  # noqa: E402
from pdc.train.prior import DistillPriorConfig, PriorPaths, distill_prior  # noqa: E402
from pdc.train.oracle import (OutputPaths, TabletopPaths, TrainOracleConfig,  # noqa: E402
                              train_oracle)
from pdc.train.provenance import git_revision  # noqa: E402
from pdc.train.tabletop import TrainTabletopConfig, train_tabletop  # noqa: E402

log = logging.getLogger(__name__)


def merge(base: dict, over: dict) -> dict:
    """``base`` with ``over`` merged in key by key (nested mappings merge, other values replace)."""
    out = dict(base)
    for key, value in over.items():
        out[key] = (merge(base[key], value) if isinstance(value, dict)
                    and isinstance(base.get(key), dict) else value)
    return out


@dataclass(frozen=True)
class LongRun:
    """How one stage trains and is evaluated checkpoint by checkpoint."""

    name: str  # result and folder name: <name>_cpu
    train: Callable[[dict, Path, Path, Path], dict]  # (section, root, checkpoints, model_dir)
    curve: Callable[[Path, Path], list[dict]]  # (root, checkpoints) -> [{iteration, samples,..}]
    headline: tuple[str, ...]  # the metrics copied into the result
    target: dict[str, tuple[str, float]] | Callable[[dict], dict[str, tuple[str, float]]]
    # metric -> (">=" or "<=", value): the run's goal (or a function of the untrained figures)
    panel: Callable  # (matplotlib axis, x, curve rows, x label): one panel of the curve
    config: type  # the stage's params dataclass (what its checkpoints keep under the stage)


MOTIONS = Path("data/processed/motions/motions.npz")  # dvc.yaml's path, under the root


def _train_imitator(section: dict, root: Path, checkpoints: Path, model_dir: Path) -> dict:
    cfg = from_dict(TrainImitatorConfig, section, "train_imitator")
    paths = ImitatorPaths(motions=root / MOTIONS,
                          checkpoints=checkpoints, model_dir=model_dir,
                          metrics=model_dir / "metrics.json", plots=model_dir / "train.csv")
    return train_imitator(cfg, paths)


def _imitator_curve(root: Path, checkpoints: Path) -> list[dict]:
    return evaluate_checkpoints(checkpoints, root / MOTIONS)


def _train_prior(section: dict, root: Path, checkpoints: Path, model_dir: Path) -> dict:
    cfg = from_dict(DistillPriorConfig, section, "distill_prior")
    paths = PriorPaths(teacher=root / "models/phc_x_cpu", motions=root / MOTIONS,
                       checkpoints=checkpoints, model_dir=model_dir,
                       metrics=model_dir / "metrics.json", plots=model_dir / "train.csv")
    if not (paths.teacher / "policy.pt").is_file():
        raise SystemExit(f"{paths.teacher}: missing; run `python -m pdc.tools.cpu_run "
                         "train_imitator` first")
    metrics = distill_prior(cfg, paths)
    metrics["untrained"] = {}  # a student has no untrained figures: its teacher is beside it
    return metrics


def _prior_curve(root: Path, checkpoints: Path) -> list[dict]:
    return prior_curve.evaluate_checkpoints(checkpoints, root / MOTIONS)


def _tabletop_inputs(root: Path) -> TabletopPaths:
    d = TabletopPaths.mini()
    return TabletopPaths(*(root / p for p in (d.scene, d.objects, d.pregrasps, d.motions,
                                               Path("models/pulse_x_cpu"))))


def _train_in_the_prior(train, evaluate_splits, cfg, root: Path, checkpoints: Path,
                        model_dir: Path) -> dict:
    """Train (or resume) a tabletop policy through the prior's long run, then evaluate the
    final one on both object splits."""
    inputs = _tabletop_inputs(root)
    if not (inputs.prior / "pulse.pt").is_file():
        raise SystemExit(f"{inputs.prior}: missing; run `python -m pdc.tools.cpu_run "
                         "distill_prior` first")
    metrics = train(cfg, inputs, OutputPaths(checkpoints, model_dir, model_dir / "metrics.json",
                                             model_dir / "train.csv"))
    metrics["splits"] = evaluate_splits(cfg, inputs, model_dir)
    return metrics


def _train_oracle(section: dict, root: Path, checkpoints: Path, model_dir: Path) -> dict:
    return _train_in_the_prior(train_oracle, oracle_curve.evaluate_splits,
                               from_dict(TrainOracleConfig, section, "train_oracle"), root,
                               checkpoints, model_dir)


def _oracle_curve(root: Path, checkpoints: Path) -> list[dict]:
    return oracle_curve.evaluate_checkpoints(checkpoints, _tabletop_inputs(root))


def _train_visual(section: dict, root: Path, checkpoints: Path, model_dir: Path) -> dict:
    return _train_in_the_prior(train_tabletop, oracle_curve.evaluate_visual_splits,
                               from_dict(TrainTabletopConfig, section, "train_tabletop"), root,
                               checkpoints, model_dir)


def _visual_curve(root: Path, checkpoints: Path) -> list[dict]:
    return oracle_curve.evaluate_checkpoints(checkpoints, _tabletop_inputs(root),
                                             "train_tabletop")


def _half_the_untrained(untrained: dict) -> dict[str, tuple[str, float]]:
    """The visual run's goal: the median pre-grasp distance at contact start at most half the
    untrained policy's."""
    return {"pregrasp_distance_median_m": ("<=", round(
        0.5 * untrained["pregrasp_distance_median_m"], 4))}


TABLETOP_HEADLINE = ("success_rate", "pick_rate", "epos_mm", "pregrasp_distance_median_m",
                     "pregrasp_distance_m", "min_pregrasp_distance_m", "per_object", "splits")

PRIOR_HEADLINE = ("success_rate", "mpjpe_mm", "g_mpjpe_mm", "acc_mm_per_frame2",
                  "vel_mm_per_frame", "teacher", "success_gap", "mpjpe_gap_mm", "standing",
                  "authority")

RUNS = {"train_imitator": LongRun(
    "phc_x", _train_imitator, _imitator_curve,
    ("success_rate", "mpjpe_mm", "g_mpjpe_mm", "acc_mm_per_frame2", "vel_mm_per_frame",
     "clips"),
    {"success_rate": (">=", 0.95), "mpjpe_mm": ("<=", 40.0)}, panel, TrainImitatorConfig),
    "distill_prior": LongRun(
    "pulse_x", _train_prior, _prior_curve, PRIOR_HEADLINE,
    {"success_gap": ("<=", 0.10), "mpjpe_gap_mm": ("<=", 25.0)}, panel, DistillPriorConfig),
    "train_oracle": LongRun(
    "tabletop_state", _train_oracle, _oracle_curve, TABLETOP_HEADLINE,
    {"pregrasp_distance_median_m": ("<=", 0.10), "pick_rate": (">", 0.0)},
    oracle_curve.panel, TrainOracleConfig),
    "train_tabletop": LongRun(
    "tabletop_stereo", _train_visual, _visual_curve, TABLETOP_HEADLINE, _half_the_untrained,
    oracle_curve.panel, TrainTabletopConfig)}

_OPS = {">=": lambda a, b: a >= b, "<=": lambda a, b: a <= b, ">": lambda a, b: a > b,
        "<": lambda a, b: a < b}


def meets(row: dict, target: dict[str, tuple[str, float]]) -> bool:
    """Whether a curve row meets every bound of ``target`` (a missing or NaN figure does
    not)."""
    return all(row.get(k) is not None and _OPS[op](row[k], v) for k, (op, v) in target.items())


def best_row(rows: list[dict], target: dict[str, tuple[str, float]]) -> dict | None:
    """The checkpoint best by the target's first figure (lowest for a "<=" bound, highest
    for ">="), with its iteration, samples and minutes; None where no row has that figure."""
    if not target:
        return None
    key, (op, _) = next(iter(target.items()))
    found = [r for r in rows if isinstance(r.get(key), (int, float)) and r[key] == r[key]]
    if not found:
        return None
    pick = min if op in ("<=", "<") else max
    r = pick(found, key=lambda row: row[key])
    return {k: r[k] for k in ("iteration", "samples", "minutes", key) if k in r}


def first_revision(checkpoints: Path) -> str:
    """The git revision the run started at (its oldest kept checkpoint's config)."""
    from pdc.rl.checkpoint import list_checkpoints, load_checkpoint
    found = list_checkpoints(checkpoints)
    return str(load_checkpoint(found[0][1])["config"].get("revision", "unknown")) if found \
        else "unknown"


def training_seconds(history: Path) -> dict[int, float]:
    """Cumulative collection + update seconds at each logged iteration of a history CSV."""
    out, total = {}, 0.0
    with history.open(newline="") as f:
        for row in csv.DictReader(f):
            total += float(row["perf/collect_s"] or 0) + float(row["perf/update_s"] or 0)
            out[int(row["iteration"])] = total
    return out


def plot_run(spec: LongRun, rows: list[dict], out: Path, title: str) -> None:
    """The stage's figures against samples (left) and training wall-clock minutes (right)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    spec.panel(axes[0], [r["samples"] for r in rows], rows, "samples")
    spec.panel(axes[1], [r["minutes"] for r in rows], rows, "training wall-clock (min)")
    fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def run_name(spec: LongRun, tag: str = "") -> str:
    """``<name>_cpu``, or ``<name>_cpu_<tag>`` for an experiment beside the long run."""
    if tag and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_-]*", tag):
        raise SystemExit(f"cpu_run: --tag {tag!r}: use letters, digits, '_' and '-' only")
    return f"{spec.name}_cpu" + (f"_{tag}" if tag else "")


def warm_start(source: Path, stage: str, section: dict, checkpoints: Path) -> None:
    """Seed the empty experiment folder ``checkpoints`` with the checkpoint ``source`` of
    ``stage``, its saved params replaced by ``section`` (so the stage resumes it under them;
    the inputs' fingerprints stay the source's and are still checked). A folder that already
    holds a checkpoint is left as it is."""
    if latest_checkpoint(checkpoints) is not None:
        return
    try:
        state = load_checkpoint(source)
    except (OSError, ValueError, RuntimeError, pickle.UnpicklingError) as err:
        raise SystemExit(f"cpu_run --from {source}: not a readable checkpoint ({err})") from err
    if stage not in state.get("config", {}):
        raise SystemExit(f"cpu_run --from {source}: not a {stage} checkpoint (its config holds "
                         f"{', '.join(sorted(state.get('config', {}))) or 'nothing'})")
    saved_envs = state["config"][stage].get("num_envs")
    state["config"][stage] = dataclasses.asdict(from_dict(RUNS[stage].config, section, stage))
    if saved_envs is not None and state["config"][stage].get("num_envs") != saved_envs:
        # the envs' own state (bodies, episodes, AR(1) noise) is per env: start fresh episodes
        # with the weights, optimizer and iteration count kept
        log.info("cpu_run --from %s: %s envs, the checkpoint has %s: its env state is dropped "
                 "and episodes start fresh", source, state["config"][stage]["num_envs"],
                 saved_envs)
        state["env"] = state["obs"] = state["critic_obs"] = None
        state.get("rng", {})["env"] = None
        state.get("ppo", {}).pop("noise", None)
    checkpoints.mkdir(parents=True, exist_ok=True)
    torch.save(state, checkpoints / source.name)


def run(stage: str, params: Path, overrides: Path, results_dir: Path = Path("docs/results"),
        img_dir: Path = Path("docs/img"), root: Path = Path("."),
        command: str | None = None, tag: str = "", train_only: bool = False,
        warm_from: Path | None = None) -> dict:
    """Train (or resume) the long run of ``stage`` (or the experiment ``tag`` beside it),
    evaluate its checkpoints, write the result JSON and the curve; returns the result.
    ``train_only``: stop after training (the model folder and its metrics are written, the
    checkpoints are not evaluated and no result file or curve is written); returns the
    final metrics."""
    if stage not in RUNS:
        raise SystemExit(f"cpu_run: no long run for stage '{stage}'; known: {', '.join(RUNS)}")
    spec = RUNS[stage]
    name = run_name(spec, tag)
    base = load_params(params)
    extra = load_params(overrides)
    if stage not in base:
        raise SystemExit(f"{params}: no section '{stage}'")
    section = merge(base[stage], extra.get(stage, {}))
    checkpoints = root / "checkpoints" / name
    model_dir = root / "models" / name
    if warm_from is not None:
        if not tag:
            raise SystemExit("cpu_run --from: only for an experiment (--tag), never over the "
                             "long run itself")
        warm_start(Path(warm_from), stage, section, checkpoints)
    metrics = spec.train(section, root, checkpoints, model_dir)
    headline = {k: metrics[k] for k in spec.headline if k in metrics}
    if train_only:
        return {"stage": stage, "metrics": headline, "samples": metrics["samples"],
                "train_only": True}
    seconds = training_seconds(checkpoints / "history.csv")
    rows = spec.curve(root, checkpoints)
    for r in rows:
        r["minutes"] = round(seconds.get(int(r["iteration"]), float("nan")) / 60.0, 2)
    hours = seconds[max(seconds)] / 3600.0 if seconds else 0.0
    target = spec.target(metrics["untrained"]) if callable(spec.target) else spec.target
    result = {
        "stage": stage, "metrics": headline,
        "untrained": {k: metrics["untrained"][k] for k in spec.headline
                      if k in metrics.get("untrained", {})},
        "samples": metrics["samples"], "iterations": metrics["iterations"],
        "hours": float(f"{hours:.3g}"), "seconds": round(hours * 3600.0, 1),
        "cores": os.cpu_count(),
        "target": {k: f"{op} {v:g}" for k, (op, v) in target.items()},
        "target_reached_at": next(({k: r[k] for k in ("iteration", "samples", "minutes")}
                                   for r in rows if meets(r, target)), None),
        "best": best_row(rows, target),
        "command": command or f"python -m pdc.tools.cpu_run {stage}",
        "revision": git_revision(root), "training_revision": first_revision(checkpoints),
        "overrides": extra.get(stage, {}), "curve": rows}
    write_json(results_dir / f"{name}.json", result)
    plot_run(spec, rows, img_dir / f"{name}_run.png",
             f"{stage} on the mini data, {result['samples']:,} samples, "
             f"{hours:.2f} h on {result['cores']} CPU cores")
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("stage", choices=sorted(RUNS))
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    parser.add_argument("--overrides", type=Path, default=Path("params-cpu.yaml"))
    parser.add_argument("--tag", default="", help="an experiment beside the long run: "
                        "folders and files <name>_cpu_<tag>")
    parser.add_argument("--train-only", action="store_true", help="train (or resume) and stop: "
                        "no checkpoint evaluation, no result file or curve (run again without "
                        "it to write them)")
    parser.add_argument("--from", dest="warm_from", type=Path, default=None,
                        help="with --tag: start the experiment from this checkpoint of the "
                        "stage under the experiment's params")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    command = "python -m pdc.tools.cpu_run " + " ".join(shlex.quote(a) for a in
                                                        (argv if argv is not None else sys.argv[1:]))
    r = run(args.stage, args.params, args.overrides, command=command, tag=args.tag,
            train_only=args.train_only, warm_from=args.warm_from)
    if r.get("train_only"):
        print(f"cpu_run {args.stage}: trained, {r['samples']} samples (not evaluated, no result "
              f"file): {r['metrics']}")
        return 0
    print(f"cpu_run {args.stage}: {r['samples']} samples in {r['hours']:.2f} h on {r['cores']} "
          f"cores: {r['metrics']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
