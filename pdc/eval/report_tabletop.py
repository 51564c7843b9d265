"""The report's tabletop section: the paper's Table 1 (Succ and E_pos by input modality, training
and test objects), by hand and per object, with our compute (``pdc.eval.report``)."""

from __future__ import annotations

from pdc.eval.report_format import (NOT_RUN, Paper, SPLITS, compute_cells, mm, pct, status, table)


PAPER_MODALITIES = ("state", "rgb", "rgbd", "stereo")  # the rows of the paper's Table 1
HANDS = ("left", "right", "both")


def _policy_label(m: dict) -> tuple[str, str]:
    if m.get("kind") == "state" or m.get("modality", "state") == "state":
        return "state oracle (Omnigrasp-style)", "privileged state"
    size = m.get("image_size")
    return f"PDC {m.get('modality')}", f"{m.get('modality')} {size} px" if size else "pixels"


def _split(m: dict | None, split: str) -> dict | None:
    s = ((m or {}).get("splits") or {}).get(split)
    return s if s and s.get("status", "ok") == "ok" else None


def _tabletop_rows(models: dict) -> list[tuple[str, str, str, dict | None]]:
    """(label, input, modality, metrics or None) of every model, then of each of the paper's
    modalities that no model has (None: its row shows the paper's figures beside not run)."""
    rows = []
    for m in models.values():
        label, inp = _policy_label(m)
        rows.append((label, inp, m.get("modality", "state"), m))
    have = {mod for _, _, mod, _ in rows}
    for mod in PAPER_MODALITIES:
        if mod not in have:
            rows.append((_policy_label({"modality": mod})[0], NOT_RUN, mod, None))
    return rows


def tabletop_section(ev: dict | None, paper: Paper) -> list[str]:
    out = ["## Tabletop (the paper's Table 1)", ""]
    why = status(ev, "tabletop")
    if why:
        out += [f"{NOT_RUN}: {why}", ""]
    rows_of = _tabletop_rows({} if why else ev["models"])
    header = ["policy", "input"]
    for split in SPLITS:
        header += [f"{split} objects: Succ %", "paper", "E_pos mm", "paper"]
    header += ["samples", "paper", "hours", "paper"]
    rows = []
    for label, inp, mod, m in rows_of:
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
        samples, hrs = compute_cells(m) if m else (NOT_RUN, NOT_RUN)
        row += [samples, paper(f"tabletop/{mod}/compute/samples"), hrs,
                paper(f"tabletop/{mod}/compute/hours")]
        rows.append(row)
    out += table(header, rows)
    out += ["", "Succ: picked up with the commanded hand(s), brought within 25 cm of the marker, "
            "put down (episodes in brackets); E_pos: mean object-to-marker distance while "
            "carried after the pick-up (— when nothing was picked up). The paper's compute: "
            "IsaacLab on 8 L40 GPUs.", ""]
    out += ["### Success by hand", ""]
    header = ["policy", "objects"]
    for g in HANDS:
        header += [f"{g}: Succ %", "paper", f"{g}: E_pos mm", "paper"]
    rows = []
    for label, _, mod, m in rows_of:
        for split in SPLITS:
            s = _split(m, split)
            cells = [label, split]
            for g in HANDS:
                n = s.get(f"episodes_{g}", 0) if s else 0
                succ = NOT_RUN if s is None else (
                    f"{pct(s.get(f'success_{g}'))} ({n})" if n else "— (0)")
                cells += [succ, paper(f"tabletop/{mod}/{split}/{g}/succ"),
                          NOT_RUN if s is None else mm(s.get(f"epos_mm_{g}")),
                          paper(f"tabletop/{mod}/{split}/{g}/e_pos_mm")]
            rows.append(cells)
    out += table(header, rows)
    out += ["", "Episodes in brackets; E_pos by hand is — where the evaluation does not split "
            "it by hand (`epos_mm_<hand>`). The paper's test set has no left-hand grasps.", ""]
    out += ["### Per object", ""]
    rows = []
    for label, _, mod, m in rows_of:
        seen = set()
        for split in SPLITS:
            s = _split(m, split)
            for obj, r in sorted(((s or {}).get("per_object") or {}).items()):
                seen.add(obj)
                rows.append([label, split, obj, str(r.get("episodes", 0)),
                             pct(r.get("success_rate")), paper(f"tabletop/{mod}/object/{obj}/succ"),
                             mm(r.get("epos_mm"))])
        for obj, split in paper.objects(f"tabletop/{mod}"):  # the paper's, not evaluated here
            if obj not in seen:
                rows.append([label, split, obj, NOT_RUN, NOT_RUN,
                             paper(f"tabletop/{mod}/object/{obj}/succ"), NOT_RUN])
    out += table(["policy", "objects", "object", "episodes", "Succ %", "paper", "E_pos mm"],
                  rows) + [""]
    return out
