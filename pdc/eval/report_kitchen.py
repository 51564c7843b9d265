"""The report's kitchen section: the paper's Table 2 (Succ_search, Succ_grasp, Succ_traj, E_pos
on training and test scenes x objects), the drawers, per object, and our compute in all
(``pdc.eval.report``)."""

from __future__ import annotations

from pdc.eval.report_format import (NOT_RUN, Paper, SPLITS, compute_cells, count, hours, mm, num,
                                    pct, status, table)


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
        None if num(s.get("e_pos_m")) is None else 1000.0 * s["e_pos_m"])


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


def _sum(*values):
    """The sum of numbers, None if any is missing."""
    nums = [num(v) for v in values]
    return None if any(v is None for v in nums) else sum(nums)


def _compute_in_all(name: str, m: dict | None, tabletop: dict | None) -> list[str]:
    """A kitchen model's training in all, the paper's way: its tabletop warm start's compute
    (``tabletop_<warm_start>`` of the tabletop metrics) plus its own."""
    warm = (m or {}).get("warm_start")
    label = f"tabletop_{warm or '<warm start>'} + {name}"
    if m is None:
        return [name, label, NOT_RUN, NOT_RUN]
    start = (((tabletop or {}).get("models") or {}).get(f"tabletop_{warm}") or {}).get(
        "compute") or {}
    own = m.get("compute") or {}
    return [name, label, count(_sum(start.get("samples"), own.get("samples"))),
            hours(_sum(start.get("hours"), own.get("hours")))]


def kitchen_section(ev: dict | None, paper: Paper, tabletop: dict | None = None) -> list[str]:
    out = ["## Kitchens (the paper's Table 2)", ""]
    why = status(ev, "kitchen")
    models = {} if why else ev["models"]
    if why:
        out += [f"{NOT_RUN}: {why}", ""]
        models = {"kitchen": None}
    metrics = ("succ_search", "succ_grasp", "succ_traj")
    header = ["policy", "scenes", "objects", "episodes"]
    for k in metrics:
        header += [f"Succ_{k[5:]} %", "paper"]
    header += ["E_pos mm", "paper", "samples", "paper", "hours", "paper"]
    rows = []
    for name, m in models.items():
        samples, hrs = compute_cells(m) if m else (NOT_RUN, NOT_RUN)
        for scenes, objects in KITCHEN_COMBOS:
            key = f"kitchen/{scenes}_scenes/{objects}_objects"
            s = kitchen_split(m, scenes, objects) if m else None
            episodes = s.get("episodes_object", s.get("episodes", "—")) if s else NOT_RUN
            row = [name, scenes, objects, str(episodes)]
            for k in metrics:
                row += [pct(s.get(k)) if s else NOT_RUN, paper(f"{key}/{k}")]
            row += [mm(_kitchen_epos_mm(s)) if s else NOT_RUN, paper(f"{key}/e_pos_mm"),
                    samples, paper("kitchen/compute/samples"), hrs,
                    paper("kitchen/compute/hours")]
            rows.append(row)
    out += ["### Search, grasp and transport", ""] + table(header, rows)
    out += ["", "samples, hours: the kitchen training alone (the paper's: its fine-tuning from "
            "the tabletop policy).", ""]
    rows = []
    for name, m in models.items():
        ours = _compute_in_all(name, m, tabletop)
        rows.append(ours[:3] + [paper("compute/all/samples"), ours[3],
                                paper("compute/all/hours")])
    out += ["### Compute in all (the tabletop warm start, then the kitchen)", ""]
    out += table(["policy", "training", "samples", "paper", "hours", "paper"], rows) + [""]
    rows = []
    for name, m in models.items():
        for scenes in SPLITS:
            d = _drawers(m, scenes) if m else None
            key = f"kitchen/drawers/{scenes}_scenes"
            rows.append([name, scenes, str(d.get("episodes") or "—") if d else NOT_RUN,
                         pct(d.get("succ_search")) if d else NOT_RUN, paper(f"{key}/succ_search"),
                         pct(d.get("succ_drawer")) if d else NOT_RUN, paper(f"{key}/succ_drawer")])
    out += ["### Drawers", ""]
    out += table(["policy", "scenes", "episodes", "Succ_search %", "paper", "Succ_drawer %",
                   "paper"], rows) + [""]
    rows = []
    for name, m in models.items():
        seen = set()
        for scenes, objects in KITCHEN_COMBOS:
            s = kitchen_split(m, scenes, objects) if m else None
            for obj, r in sorted(((s or {}).get("per_object") or {}).items()):
                seen.add(obj)
                succ = next((r[k] for k in ("success_rate", "succ_traj", "success") if k in r),
                            None)
                rows.append([name, scenes, objects, obj, str(r.get("episodes", "—")), pct(succ),
                             paper(f"kitchen/object/{obj}/succ")])
        for obj, objects in paper.objects("kitchen"):  # the paper's, not evaluated here
            if obj not in seen:
                rows.append([name, "—", objects, obj, NOT_RUN, NOT_RUN,
                             paper(f"kitchen/object/{obj}/succ")])
    out += ["### Per object", ""]
    if not rows:
        return out + [f"{NOT_RUN}.", ""]
    out += table(["policy", "scenes", "objects", "object", "episodes", "Succ %", "paper"], rows)
    return out + ["", "The paper gives one success per object over its kitchens; scenes —: a "
                  "paper object not evaluated here.", ""]
