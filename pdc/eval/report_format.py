"""The report's building blocks: number formats, Markdown tables, the paper figures'
lookup (``Paper``), a task's status and a model's compute cells (``pdc.eval.report``)."""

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


def num(x) -> float | None:
    if isinstance(x, bool):
        return float(x)
    if isinstance(x, (int, float)) and math.isfinite(x):
        return float(x)
    return None


def pct(x) -> str:
    v = num(x)
    return "—" if v is None else f"{100 * v:.1f}"


def mm(x, scale: float = 1.0) -> str:
    v = num(x)
    return "—" if v is None else f"{scale * v:.0f}"


def count(x) -> str:
    v = num(x)
    if v is None:
        return "—"
    return f"{v:.1e}" if v >= 1e7 else f"{int(v):,}"


def hours(x) -> str:
    v = num(x)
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
        v, published = f["value"], str(f.get("published", ""))
        text = count(v) if f.get("unit") == "samples" else f"{v:g}"
        try:  # as the paper prints it (100.0, 61.0) where the record gives that text
            text = published if float(published) == v else text
        except ValueError:
            pass
        return text if f.get("checked_against_paper") else text + " †"

    def objects(self, prefix: str) -> list[tuple[str, str]]:
        """(object, its split) of every ``<prefix>/object/<object>/succ`` figure."""
        head = f"{prefix}/object/"
        found = [(k[len(head):-len("/succ")], f.get("objects", "train"))
                 for k, f in self.figures.items() if k.startswith(head) and k.endswith("/succ")]
        return sorted(found, key=lambda o: (o[1] != "train", o[0]))  # training objects first

    def notes(self) -> list[str]:
        """The n/a rule; the figures shown that were read from the paper's tables, grouped by
        where they were read; each figure not checked against the paper with what it is."""
        out = ["n/a: no published figure for this cell was found (`pdc/eval/paper_figures.json` "
               "lists every figure found and where it was read)."]
        by_source: dict[str, list[str]] = {}
        for key, f in sorted(self.used.items(), key=lambda kv: (kv[1].get("line", 0), kv[0])):
            if f.get("checked_against_paper"):
                by_source.setdefault(f["source"], []).append(
                    f"`{key}` = {f['value']:g} {f.get('unit', '')}".rstrip())
        for source, figures in by_source.items():
            out.append(f"{source}: {', '.join(figures)}.")
        for key, f in sorted(self.used.items()):
            if not f.get("checked_against_paper"):
                out.append(f"`{key}` = {f['value']:g} {f.get('unit', '')}: {f['what']}; source: "
                           f"{f['source']} † (not checked against the paper).")
        return out


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def status(ev: dict | None, task: str) -> str | None:
    """None when ``ev`` has results, else why not."""
    if ev is None:
        return f"metrics/eval_{task}_details.json does not exist"
    if ev.get("status") != "ok":
        return ev.get("reason", ev.get("status", "unknown"))
    return None


def compute_cells(m: dict) -> tuple[str, str]:
    c = m.get("compute") or {}
    return count(c.get("samples")), hours(c.get("hours"))
