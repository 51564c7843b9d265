"""``reports/report.md`` from the evaluation's details (``metrics/eval_<task>_details.json``,
every figure; ``metrics/eval_<task>.json`` holds only the headline numbers): tables shaped like
the PDC paper's Table 1 (tabletop: Succ and E_pos by input modality on the training and
test objects) and Table 2 (kitchens: Succ_search, Succ_grasp, Succ_traj, E_pos on training and
test scenes x objects; drawers: Succ_search, Succ_drawer), per-object tables, the imitation and
prior checks, each number with the paper's published figure in the next column and the compute
used (samples, hours).

Paper figures come only from ``pdc/eval/paper_figures.json`` (each with its source: the line of
``../shared/paper/results.md`` it was read from); a cell with no figure there shows ``n/a``.
Every table keeps the paper's rows (Table 1's four inputs, PHC-X and PULSE-X, the paper's
objects) whether or not they ran here, so every published figure shows, beside ``not run``
where ours is missing. A task whose metrics are missing (not registered, no model, or its split
not run) shows ``not run`` with the reason, never an error. Our compute stands beside the
paper's: per tabletop policy, for the kitchen training, and in all (the kitchen's tabletop warm
start, ``warm_start``, plus its own). PULSE-X's imitation comes from the prior's metrics
(``summary``, ``per_clip``).

Kitchen metrics (``metrics/eval_kitchen_details.json``, written by the kitchen task's evaluator)
are read as ``models.<name>``: ``splits`` nested ``{"<train|test>_scenes": {"<train|test>_objects":
summary}}`` (as ``pdc.train.kitchen.evaluate_splits`` makes it; flat keys
``<s>_scenes/<o>_objects`` are read too; a ``{"skipped": reason}`` entry is ``not run``), each
summary with ``episodes_object``, ``succ_search``, ``succ_grasp``, ``succ_traj`` (fractions),
``e_pos_mm`` (or ``e_pos_m``), ``episodes_drawer``, ``drawer_succ_search``, ``succ_drawer`` and
``per_object`` (name -> ``episodes``, ``succ_traj``); optionally ``drawers`` keyed
``<train|test>_scenes`` with ``episodes``, ``succ_search``, ``succ_drawer``; and ``compute``
(``samples``, ``hours``), which the stage adds to every model.
"""

from __future__ import annotations

import json
from pathlib import Path

from pdc.eval.report_format import Paper, load_paper_figures, pct, table
from pdc.eval.report_imitation import imitation_section, prior_section
from pdc.eval.report_kitchen import kitchen_section
from pdc.eval.report_tabletop import tabletop_section


def _link(path, base: Path | None) -> str:
    """``path`` relative to the report's folder ``base`` where it lies inside it."""
    if path and base is not None:
        try:
            return str(Path(path).resolve().relative_to(Path(base).resolve()))
        except ValueError:
            pass
    return str(path)


def _md_link(path, base: Path | None) -> str:
    p = _link(path, base)
    return f"[{p}]({p})"


def recordings_section(evals: dict, base: Path | None = None) -> list[str]:
    rows = []
    for task, ev in evals.items():
        for name, m in ((ev or {}).get("models") or {}).items():
            r = m.get("recording")
            if r:
                rows.append([task, name, str(r.get("episodes")), str(r.get("steps")),
                             pct(r.get("success_rate")), _md_link(r.get("video"), base),
                             _md_link(r.get("mcap"), base)])
    out = ["## Recordings", ""]
    if not rows:
        return out + ["none.", ""]
    return out + table(["task", "policy", "episodes", "steps", "Succ %", "video", "MCAP"],
                        rows) + ["", "Open a `.mcap` in Foxglove (docs/evaluation.md).", ""]


def render_report(evals: dict[str, dict | None], figures: dict[str, dict] | None = None,
                  base: Path | None = None) -> str:
    """The report's Markdown from the eval metrics of each task (None: missing); file paths
    are shown relative to ``base`` (the report's folder)."""
    paper = Paper(load_paper_figures() if figures is None else figures)
    seeds = sorted({str(ev["seed"]) for ev in evals.values() if ev and "seed" in ev})
    lines = ["# Evaluation report", "",
             "Deterministic policies (action means) on fixed seeds"
             + (f" (seed {', '.join(seeds)})" if seeds else "")
             + ", written by the `evaluate` stage from `metrics/eval_*_details.json`. Each "
             "figure is followed by the paper's (Luo et al. 2025, PDC) where one was found.", ""]
    lines += tabletop_section(evals.get("tabletop"), paper)
    lines += kitchen_section(evals.get("kitchen"), paper, evals.get("tabletop"))
    lines += imitation_section(evals.get("imitation"), paper, evals.get("prior"))
    lines += prior_section(evals.get("prior"), paper)
    lines += recordings_section(evals, base)
    lines += ["## Notes", ""] + [f"- {n}" for n in paper.notes()]
    return "\n".join(lines) + "\n"


def load_evals(pattern: str, tasks=("tabletop", "kitchen", "imitation", "prior")) -> dict:
    """task -> the parsed ``pattern.format(task=...)`` file, or None where it does not exist."""
    out = {}
    for task in tasks:
        path = Path(pattern.format(task=task))
        out[task] = json.loads(path.read_text()) if path.is_file() else None
    return out


def write_report(path: str | Path, evals: dict, figures: dict | None = None) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render_report(evals, figures, path.parent))
    return path
