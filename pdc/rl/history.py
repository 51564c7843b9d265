"""Per-iteration training history as CSV (DVC ``plots``): one row per logged iteration.

Columns are fixed by the first row written (or the existing header on resume); later keys not
in them are dropped, missing values and NaN are written empty. Each row is appended and
fsynced; on resume the file is first cut back (atomically) to rows <= the resumed iteration, so
rows from a killed run's unsaved iterations never repeat.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

from pdc.rl.checkpoint import atomic_write


class History:
    def __init__(self, path: str | Path, resume_iteration: int = 0):
        self.path = Path(path)
        self.columns: list[str] | None = None
        rows: list[dict] = []
        if resume_iteration > 0 and self.path.is_file():
            with self.path.open(newline="") as f:
                reader = csv.DictReader(f)
                self.columns = list(reader.fieldnames or []) or None
                rows = [r for r in reader if _iteration(r) is not None
                        and _iteration(r) <= resume_iteration]
        text = io.StringIO()
        if self.columns:
            w = csv.DictWriter(text, self.columns, lineterminator="\n")
            w.writeheader()
            w.writerows(rows)
        atomic_write(self.path, lambda f: f.write(text.getvalue().encode()))

    def append(self, row: dict) -> None:
        new = self.columns is None
        if new:
            self.columns = list(row)
        clean = {k: _cell(row.get(k)) for k in self.columns}
        text = io.StringIO()
        w = csv.DictWriter(text, self.columns, lineterminator="\n")
        if new:
            w.writeheader()
        w.writerow(clean)
        with self.path.open("a", newline="") as f:
            f.write(text.getvalue())
            f.flush()
            os.fsync(f.fileno())


def _iteration(row: dict) -> int | None:
    try:
        return int(row.get("iteration") or "")
    except ValueError:
        return None


def _cell(v):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return v
