"""The ``evaluate`` stage's work: every trained policy of every registered task
(``pdc.eval.registry``) with deterministic actions on fixed seeds. Per task, two files:
``metrics/eval_<task>_details.json`` (``status``, ``seed``, ``models.<folder name>``: the
task's metrics plus ``compute``, the training samples and hours, ``recording``, the metrics
line of the recorded episodes, and ``seconds``), which the report reads, and
the DVC metrics: the headline rows, in the training stages' columns (``metrics/eval_<task>.json``
for the imitation and prior tasks, ``metrics/eval_tabletop_<modality>_<split>.json`` and
``metrics/eval_kitchen_<scenes>_<objects>.json``: ``pdc.eval.headline.eval_headline``). An MP4 and an MCAP log per policy; ``reports/report.md``.

A task named in the params but not registered, or with no trained model, gets
``{"status": "not run", "reason": ...}`` in its details file and an empty
``metrics/eval_<task>.json``, and the report says why (under ``dvc repro`` every task runs: its
model folders are the stage's dependencies).
"""

from __future__ import annotations

import csv
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from pdc.eval.record import RecordConfig, record_episodes
from pdc.eval.headline import details_path, details_pattern, write_eval_headline
from pdc.eval.registry import EvalContext, EvaluateConfig, TaskNotAvailable, get_task
from pdc.eval.report import load_evals, write_report
from pdc.io import write_json

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EvaluatePaths:
    metrics: str  # pattern of each task's headline metrics file, with ``{task}``
    reports: Path  # report.md, videos/, logs/
    details: str | None = None  # pattern of each task's details; default: beside ``metrics``

    @property
    def details_file(self) -> str:
        return self.details or details_pattern(self.metrics)


def training_compute(name: str, train_metrics: Path) -> dict:
    """The compute a model's training stage used: ``samples`` and ``iterations`` from its
    details ``<name>_details.json``, ``hours`` summed from the curve ``<name>_train.csv``
    (collect + update seconds of every iteration, so resumed runs count in full); None where
    missing."""
    out = {"samples": None, "iterations": None, "hours": None}
    path = details_path(train_metrics / f"{name}.json")
    if path.is_file():
        m = json.loads(path.read_text())
        out["samples"], out["iterations"] = m.get("samples"), m.get("iterations")
    curve = train_metrics / f"{name}_train.csv"
    if curve.is_file():
        with curve.open() as f:
            rows = list(csv.DictReader(f))
        if rows and "perf/collect_s" in rows[0]:
            seconds = sum(float(r.get("perf/collect_s") or 0) + float(r.get("perf/update_s") or 0)
                          for r in rows)
            out["hours"] = seconds / 3600.0
    return out


def record_config(cfg: EvaluateConfig) -> RecordConfig:
    return RecordConfig(episodes=cfg.video_episodes, seed=cfg.seed,
                        max_steps=cfg.video_max_steps, height=cfg.video_height,
                        jpeg_quality=cfg.jpeg_quality)


def evaluate_task(name: str, ctx: EvalContext, reports: Path) -> dict:
    """One task's metrics file content (every model folder found)."""
    try:
        task = get_task(name)
    except TaskNotAvailable as exc:
        return {"task": name, "status": "not run", "reason": str(exc)}
    folders = task.find_models(ctx.models)
    if not folders:
        return {"task": name, "status": "not run",
                "reason": f"no trained model under {ctx.models} (run `dvc repro "
                          f"{task.train_stage or name}`)"}
    models = {}
    for folder in folders:
        start = time.perf_counter()
        log.info("evaluate %s: %s", name, folder)
        m = task.evaluate(folder, ctx)
        m["compute"] = training_compute(folder.name, ctx.train_metrics)
        if task.recording is not None and ctx.cfg.video_episodes > 0:
            rec = task.recording(folder, ctx)
            try:
                m["recording"] = record_episodes(
                    rec, record_config(ctx.cfg), reports / "videos" / f"{folder.name}.mp4",
                    reports / "logs" / f"{folder.name}.mcap", {"task": name})
            finally:
                rec.close()
        m["seconds"] = round(time.perf_counter() - start, 1)
        models[folder.name] = m
    return {"task": name, "status": "ok", "seed": ctx.cfg.seed, "models": models}


def evaluate_all(ctx: EvalContext, paths: EvaluatePaths) -> dict:
    """Evaluate every task of ``ctx.cfg.tasks``, write each task's details and headline
    metrics and the report; return task -> details."""
    if ctx.cfg.torch_threads > 0:
        torch.set_num_threads(ctx.cfg.torch_threads)
    torch.manual_seed(ctx.cfg.seed)
    out = {}
    for name in ctx.cfg.tasks:
        out[name] = evaluate_task(name, ctx, paths.reports)
        write_json(paths.details_file.format(task=name), out[name])
        write_eval_headline(paths.metrics.format(task=name), out[name])
    write_report(paths.reports / "report.md", load_evals(paths.details_file))
    return out
