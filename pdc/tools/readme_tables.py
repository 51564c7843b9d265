"""The README's generated tables: what a long CPU run of each training stage gives
(``docs/results/<stage>_cpu.json``) and what a fresh clone's ``make run`` gives
(``metrics/*.json``), each between two marker comments in README.md.

    python -m pdc.tools.readme_tables            # print both blocks
    python -m pdc.tools.readme_tables --write    # rewrite them in README.md
    python -m pdc.tools.readme_tables --check    # exit 1, naming the block, when README.md differs

Every figure comes from a file: rerun a stage or a long run, then ``--write``;
``tests/test_readme_tables.py`` fails while README.md's copy differs from what this prints.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# the long runs, in pipeline order: result file (docs/results/) -> stage
RESULTS = {"phc_x_cpu.json": "train_imitator", "pulse_x_cpu.json": "distill_prior",
           "tabletop_state_cpu.json": "train_oracle", "tabletop_stereo_cpu.json": "train_tabletop"}
# a result file's measure -> its name in the table
MEASURES = {
    "success_rate": "success rate",
    "mpjpe_mm": "E_mpjpe (mm)",
    "success_gap": "success gap to the teacher",
    "mpjpe_gap_mm": "E_mpjpe gap to the teacher (mm)",
    "pregrasp_distance_median_m": "median hand-to-pre-grasp distance at contact start (m)",
    "pick_rate": "pick-up rate",
}
# the metrics files in pipeline order (a file's name starts with one of these)
ORDER = ("retarget", "extract_pregrasps", "synth_kitchens", "plan_demos", "phc_x", "pulse_x",
         "tabletop_state", "tabletop_", "kitchen_", "eval_imitation", "eval_prior",
         "eval_tabletop_state", "eval_tabletop_", "eval_kitchen_")


def _num(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int):
        return f"{v:,}"
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:,.0f}"


def _authority_held(metrics: dict) -> tuple[float, float] | None:
    """(smaller wrist's spread in m, share upright) of a latent held for 1 s at sigma 1 in the
    prior's residual basis, or None where the result file has no such figure."""
    held = ((metrics.get("authority") or {}).get("basis") or {}).get("held", {}).get("s1")
    if not held or "wrist_spread_m" not in held:
        return None
    return min(held["wrist_spread_m"].values()), held.get("upright_frac")


def _target(target: str) -> str:
    return target.replace(">=", "≥").replace("<=", "≤")


def results_rows(results: Path) -> list[list[str]]:
    """One row per long run: each measure its result file has a target for, untrained ->
    trained (target); the prior's held authority too."""
    rows = []
    for name, stage in RESULTS.items():
        path = results / name
        if not path.is_file():
            continue
        r = json.loads(path.read_text())
        m, u = r.get("metrics") or {}, r.get("untrained") or {}
        measures = []
        for key, target in (r.get("target") or {}).items():
            before = f"{_num(u.get(key))} → " if key in u else ""
            measures.append(f"{MEASURES.get(key, key)} {before}**{_num(m.get(key))}** "
                            f"({_target(target)})")
        held = _authority_held(m)
        if held:
            measures.append(f"authority, held latent: wrist **{_num(held[0])}** m, "
                            f"**{_num(held[1])}** upright (≥ 0.1, ≥ 0.9)")
        reached = r.get("target_reached_at")
        met = (f"yes, at {reached['samples']:,} samples" if isinstance(reached, dict)
               else "no")
        run = f"{r['samples']:,} samples, {r['hours']:.2f} h, {r['cores']} cores"
        curve = results.parent / "img" / f"{path.stem}_run.png"
        files = f"[json](docs/results/{name})" + (
            f", [curve](docs/img/{curve.name})" if curve.is_file() else "")
        rows.append([f"`{stage}`", "; ".join(measures), met, run, files])
    return rows


def _order(name: str) -> tuple[int, str]:
    return next((i for i, p in enumerate(ORDER) if name.startswith(p)), len(ORDER)), name


def metrics_rows(metrics: Path) -> list[list[str]]:
    files = sorted((p for p in metrics.glob("*.json") if not p.stem.endswith("_details")
                    and not p.stem.endswith("_untrained")), key=lambda p: _order(p.stem))
    rows = []
    for path in files:
        row = json.loads(path.read_text())
        before = path.with_name(f"{path.stem}_untrained.json")
        untrained = json.loads(before.read_text()) if before.is_file() else {}
        cells = []
        for key, value in row.items():
            cell = f"`{key}` {_num(value)}"
            if key in untrained:
                cell += f" ({_num(untrained[key])})"
            cells.append(cell)
        rows.append([f"`metrics/{path.name}`", ", ".join(cells) or "(not run)"])
    return rows


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def blocks(root: Path = ROOT) -> dict[str, str]:
    """name -> the generated Markdown of each block."""
    return {
        "cpu-results": _table(
            ["stage", "untrained → trained (target)", "targets met", "run", "files"],
            results_rows(root / "docs" / "results")),
        "fresh-clone": _table(
            ["metrics file", "headline figures (untrained policy in brackets)"],
            metrics_rows(root / "metrics")),
    }


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- {name}: generated[^\n]*-->)\n(.*?)\n?(<!-- end {name} -->)",
                      re.DOTALL)


def marker(name: str) -> str:
    return (f"<!-- {name}: generated by `python -m pdc.tools.readme_tables --write`; "
            f"do not edit -->")


def differences(readme: str, generated: dict[str, str]) -> list[str]:
    """The blocks whose README copy differs from ``generated`` (or is missing)."""
    out = []
    for name, text in generated.items():
        m = _pattern(name).search(readme)
        if not m:
            out.append(f"{name}: no block between '{marker(name)}' and '<!-- end {name} -->'")
        elif m.group(2) != text:
            out.append(f"{name}: README.md's copy differs from the files")
    return out


def rewrite(readme: str, generated: dict[str, str]) -> str:
    for name, text in generated.items():
        readme, n = _pattern(name).subn(lambda m: f"{m.group(1)}\n{text}\n{m.group(3)}", readme)
        if not n:
            raise SystemExit(f"README.md has no '{marker(name)}' ... '<!-- end {name} -->' "
                             "block")
    return readme


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", type=Path, default=ROOT,
                    help="the repository whose docs/results/, metrics/ and README.md are read")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--write", action="store_true", help="rewrite README.md's blocks")
    mode.add_argument("--check", action="store_true", help="exit 1 when README.md differs")
    args = ap.parse_args(argv)
    generated = blocks(args.root)
    readme_path = args.root / "README.md"
    if args.write:
        readme_path.write_text(rewrite(readme_path.read_text(), generated))
        return 0
    if args.check:
        bad = differences(readme_path.read_text(), generated)
        for line in bad:
            print(line, file=sys.stderr)
        if bad:
            print("run: python -m pdc.tools.readme_tables --write", file=sys.stderr)
        return 1 if bad else 0
    for name, text in generated.items():
        print(f"{marker(name)}\n{text}\n<!-- end {name} -->\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
