"""Small file helpers shared by the stages: atomic JSON writes."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path


def write_json(path: str | Path, obj) -> Path:
    """Write ``obj`` as indented JSON through a temporary file and a rename, so a reader (or an
    interrupted run) never sees half a file. NaN and infinities become ``null`` (strict JSON:
    DVC and other readers reject ``NaN``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(json.dumps(_finite(obj), indent=2, sort_keys=True, default=str,
                              allow_nan=False) + "\n")
    os.replace(tmp, path)
    return path


def _finite(obj):
    """``obj`` with every non-finite float replaced by None (dicts, lists and tuples walked)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj
