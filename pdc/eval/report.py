"""``reports/report.md`` from the evaluation's details (``metrics/eval_<task>_details.json``,
every figure; ``metrics/eval_<task>.json`` holds only the headline numbers): tables shaped like
the PDC paper's Table 1 (tabletop: Succ and E_pos by input modality on the training and
test objects) and Table 2 (kitchens: Succ_search, Succ_grasp, Succ_traj, E_pos on training and
test scenes x objects; drawers: Succ_search, Succ_drawer), per-object tables, the imitation and
prior checks, each number with the paper's published figure in the next column and the compute
used (samples, hours).

Paper figures come only from ``pdc/eval/paper_figures.json`` (each with its source); a cell with
no figure there shows ``n/a``. A task whose metrics are missing (not registered, no model, or
its split not run) shows ``not run`` with the reason, never an error.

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
import math
from pathlib import Path

PAPER_FIGURES = Path(__file__).with_name("paper_figures.json")
SPLITS = ("train", "test")
NOT_RUN = "not run"


def load_paper_figures(path: str | Path = PAPER_FIGURES) -> dict[str, dict]:
    """key -> record (``value``, ``unit``, ``source``, ``checked_against_paper``)."""
    data = json.loads(Path(path).read_text())
    return {f["key"]: f for f in data["figures"]}


def _num(x) -> float | None:
    if isinstance(x, bool):
        return float(x)
    if isinstance(x, (int, float)) and math.isfinite(x):
        return float(x)
    return None


def pct(x) -> str:
    v = _num(x)
    return "—" if v is None else f"{100 * v:.1f}"


def mm(x, scale: float = 1.0) -> str:
    v = _num(x)
    return "—" if v is None else f"{scale * v:.0f}"


def count(x) -> str:
    v = _num(x)
    if v is None:
        return "—"
    return f"{v:.1e}" if v >= 1e7 else f"{int(v):,}"


def hours(x) -> str:
    v = _num(x)
    return "—" if v is None else (f"{v:.3f}" if v < 1 else f"{v:.1f}")


class Paper:
    """Looks up paper figures and remembers which were shown, for the notes."""

    def __init__(self, figures: dict[str, dict]):
        self.figures, self.used = figures, {}

    def __call__(self, key: str) -> str:
        f = self.figures.get(key)
        if f is None:
            return "n/a"
        self.used[key] = f
        v = f["value"]
        text = count(v) if f.get("unit") == "samples" else f"{v:g}"
        return text if f.get("checked_against_paper") else text + " †"

    def notes(self) -> list[str]:
        out = ["n/a: no published figure for this cell was found (`pdc/eval/paper_figures.json` "
               "lists every figure found and where it was read)."]
        for key, f in sorted(self.used.items()):
            mark = "" if f.get("checked_against_paper") else " † (not checked against the paper)"
            out.append(f"`{key}` = {f['value']:g} {f.get('unit', '')}: {f['what']}; source: "
                       f"{f['source']}{mark}.")
        return out


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def _status(ev: dict | None, task: str) -> str | None:
    """None when ``ev`` has results, else why not."""
    if ev is None:
        return f"metrics/eval_{task}_details.json does not exist"
    if ev.get("status") != "ok":
        return ev.get("reason", ev.get("status", "unknown"))
    return None


def _compute(m: dict) -> tuple[str, str]:
    c = m.get("compute") or {}
    return count(c.get("samples")), hours(c.get("hours"))


# -- tabletop -----------------------------------------------------------------------------------
def _policy_label(m: dict) -> tuple[str, str]:
    if m.get("kind") == "state":
        return "state oracle (Omnigrasp-style)", "privileged state"
    size = m.get("image_size")
    return f"PDC {m.get('modality')}", f"{m.get('modality')} {size} px" if size else "pixels"


def _split(m: dict, split: str) -> dict | None:
    s = (m.get("splits") or {}).get(split)
    return s if s and s.get("status", "ok") == "ok" else None


def tabletop_section(ev: dict | None, paper: Paper) -> list[str]:
    out = ["## Tabletop (the paper's Table 1)", ""]
    why = _status(ev, "tabletop")
    if why:
        return out + [f"{NOT_RUN}: {why}", ""]
    models = ev["models"]
    header = ["policy", "input"]
    for split in SPLITS:
        header += [f"{split} objects: Succ %", "paper", "E_pos mm", "paper"]
    header += ["samples", "paper", "hours", "paper"]
    rows = []
    for name, m in models.items():
        label, inp = _policy_label(m)
        mod = m.get("modality", "state")
        row = [label, inp]
        for split in SPLITS:
            s = _split(m, split)
            if s is None:
                row += [NOT_RUN, paper(f"tabletop/{mod}/{split}/succ"), NOT_RUN,
                        paper(f"tabletop/{mod}/{split}/e_pos_mm")]
                continue
            row += [f"{pct(s.get('success_rate'))} ({s.get('episodes', 0)})",
                    paper(f"tabletop/{mod}/{split}/succ"), mm(s.get("epos_mm")),
                    paper(f"tabletop/{mod}/{split}/e_pos_mm")]
        samples, hrs = _compute(m)
        row += [samples, paper(f"tabletop/{mod}/compute/samples"), hrs,
                paper(f"tabletop/{mod}/compute/hours")]
        rows.append(row)
    out += _table(header, rows)
    out += ["", "Succ: picked up with the commanded hand(s), brought within 25 cm of the marker, "
            "put down (episodes in brackets); E_pos: mean object-to-marker distance while "
            "carried after the pick-up (— when nothing was picked up).", ""]
    out += ["### Success by hand", ""]
    rows = []
    for name, m in models.items():
        for split in SPLITS:
            s = _split(m, split)
            if s is None:
                continue
            cells = []
            for g in ("left", "right", "both"):
                n = s.get(f"episodes_{g}", 0)
                cells.append(f"{pct(s.get(f'success_{g}'))} ({n})" if n else "— (0)")
            rows.append([_policy_label(m)[0], split] + cells)
    out += _table(["policy", "objects", "left", "right", "both"], rows) + [""]
    out += ["### Per object", ""]
    rows = []
    for name, m in models.items():
        mod = m.get("modality", "state")
        for split in SPLITS:
            s = _split(m, split)
            for obj, r in sorted(((s or {}).get("per_object") or {}).items()):
                rows.append([_policy_label(m)[0], split, obj, str(r.get("episodes", 0)),
                             pct(r.get("success_rate")), paper(f"tabletop/{mod}/object/{obj}/succ"),
                             mm(r.get("epos_mm"))])
    out += _table(["policy", "objects", "object", "episodes", "Succ %", "paper", "E_pos mm"],
                  rows) + [""]
    return out


# -- kitchen ------------------------------------------------------------------------------------
KITCHEN_COMBOS = [(s, o) for s in SPLITS for o in SPLITS]


def kitchen_split(m: dict, scenes: str, objects: str) -> dict | None:
    """The summary of one scenes x objects combination (None: missing or skipped)."""
    splits = m.get("splits") or {}
    found = None
    for key in (f"{scenes}_scenes/{objects}_objects", f"{scenes}_scenes_{objects}_objects",
                f"{scenes}/{objects}"):
        if key in splits:
            found = splits[key]
    nested = splits.get(f"{scenes}_scenes") or splits.get(scenes)
    if found is None and isinstance(nested, dict):
        found = nested.get(f"{objects}_objects") or nested.get(objects)
    if not isinstance(found, dict) or "skipped" in found or found.get("status", "ok") != "ok":
        return None
    return found


def _kitchen_epos_mm(s: dict):
    return s["e_pos_mm"] if "e_pos_mm" in s else (
        None if _num(s.get("e_pos_m")) is None else 1000.0 * s["e_pos_m"])


def _drawers(m: dict, scenes: str) -> dict | None:
    d = m.get("drawers") or {}
    found = d.get(f"{scenes}_scenes") or d.get(scenes)
    if found:
        return found
    s = kitchen_split(m, scenes, "train") or kitchen_split(m, scenes, "test")
    if s and "succ_drawer" in s:
        return {"succ_search": s.get("drawer_succ_search"), "succ_drawer": s["succ_drawer"],
                "episodes": s.get("episodes_drawer", s.get("drawer_episodes"))}
    return None


def kitchen_section(ev: dict | None, paper: Paper) -> list[str]:
    out = ["## Kitchens (the paper's Table 2)", ""]
    why = _status(ev, "kitchen")
    models = {} if why else ev["models"]
    if why:
        out += [f"{NOT_RUN}: {why}", ""]
        models = {"kitchen": None}
    metrics = ("succ_search", "succ_grasp", "succ_traj")
    header = ["policy", "scenes", "objects", "episodes"]
    for k in metrics:
        header += [f"Succ_{k[5:]} %", "paper"]
    header += ["E_pos mm", "paper", "samples", "hours"]
    rows = []
    for name, m in models.items():
        samples, hrs = _compute(m or {})
        for scenes, objects in KITCHEN_COMBOS:
            key = f"kitchen/{scenes}_scenes/{objects}_objects"
            s = kitchen_split(m, scenes, objects) if m else None
            episodes = s.get("episodes_object", s.get("episodes", "—")) if s else NOT_RUN
            row = [name, scenes, objects, str(episodes)]
            for k in metrics:
                row += [pct(s.get(k)) if s else NOT_RUN, paper(f"{key}/{k}")]
            row += [mm(_kitchen_epos_mm(s)) if s else NOT_RUN, paper(f"{key}/e_pos_mm"),
                    samples, hrs]
            rows.append(row)
    out += ["### Search, grasp and transport", ""] + _table(header, rows) + [""]
    rows = []
    for name, m in models.items():
        for scenes in SPLITS:
            d = _drawers(m, scenes) if m else None
            key = f"kitchen/drawers/{scenes}_scenes"
            rows.append([name, scenes, str(d.get("episodes") or "—") if d else NOT_RUN,
                         pct(d.get("succ_search")) if d else NOT_RUN, paper(f"{key}/succ_search"),
                         pct(d.get("succ_drawer")) if d else NOT_RUN, paper(f"{key}/succ_drawer")])
    out += ["### Drawers", ""]
    out += _table(["policy", "scenes", "episodes", "Succ_search %", "paper", "Succ_drawer %",
                   "paper"], rows) + [""]
    rows = []
    for name, m in models.items():
        for scenes, objects in KITCHEN_COMBOS:
            s = kitchen_split(m, scenes, objects) if m else None
            for obj, r in sorted(((s or {}).get("per_object") or {}).items()):
                succ = next((r[k] for k in ("success_rate", "succ_traj", "success") if k in r),
                            None)
                rows.append([name, scenes, objects, obj, str(r.get("episodes", "—")), pct(succ),
                             paper(f"kitchen/object/{obj}/succ")])
    out += ["### Per object", ""]
    if rows:
        out += _table(["policy", "scenes", "objects", "object", "episodes", "Succ %", "paper"],
                      rows)
    else:
        out += [f"{NOT_RUN}."]
    return out + [""]


# -- imitation and prior ------------------------------------------------------------------------
def imitation_section(ev: dict | None, paper: Paper) -> list[str]:
    out = ["## Motion imitation (PHC-X)", ""]
    why = _status(ev, "imitation")
    if why:
        return out + [f"{NOT_RUN}: {why}", ""]
    rows, clips = [], []
    for name, m in ev["models"].items():
        s = m["summary"]
        samples, hrs = _compute(m)
        rows.append([name, str(s.get("clips")), pct(s.get("success_rate")),
                     paper(f"imitation/{name}/succ"), mm(s.get("mpjpe_mm")),
                     mm(s.get("g_mpjpe_mm")), f"{s.get('acc_mm_per_frame2', float('nan')):.2f}",
                     f"{s.get('vel_mm_per_frame', float('nan')):.2f}", samples,
                     paper(f"imitation/{name}/compute/samples"), hrs])
        for clip, r in sorted((m.get("per_clip") or {}).items()):
            clips.append([name, clip, "yes" if r.get("success") else "no",
                          str(r.get("frames", "—")), mm(r.get("mpjpe_mm")),
                          mm(r.get("g_mpjpe_mm"))])
    out += _table(["model", "clips", "Succ %", "paper", "E_mpjpe mm", "E_g-mpjpe mm",
                   "E_acc mm/f²", "E_vel mm/f", "samples", "paper", "hours"], rows)
    out += ["", "Success: the mean body-position error never exceeds 0.5 m during the clip "
            "(PHC's rule).", "", "### Per clip", ""]
    out += _table(["model", "clip", "success", "frames", "E_mpjpe mm", "E_g-mpjpe mm"], clips)
    return out + [""]


def prior_section(ev: dict | None, paper: Paper) -> list[str]:
    out = ["## Latent motion prior (PULSE-X): the standing check", ""]
    why = _status(ev, "prior")
    if why:
        return out + [f"{NOT_RUN}: {why}", ""]
    rows = []
    for name, m in ev["models"].items():
        st = m["standing"]
        samples, hrs = _compute(m)
        steps = [f"{st[k]['mean_steps']:.1f}" for k in ("prior", "random_uniform",
                                                         "random_normal", "hold_mean_pose")]
        rows.append([name, str(st["episodes"]), *steps, str(st["num_steps"]), samples, hrs])
    out += _table(["model", "episodes", "prior latents", "uniform random", "normal random",
                   "hold mean pose", "of steps", "samples", "hours"], rows)
    return out + ["", "Mean policy steps until the head drops below the fall height, from "
                  "standing starts: the prior's random latents should stay up longer than "
                  "random PD targets.", ""]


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
    return out + _table(["task", "policy", "episodes", "steps", "Succ %", "video", "MCAP"],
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
    lines += kitchen_section(evals.get("kitchen"), paper)
    lines += imitation_section(evals.get("imitation"), paper)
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
