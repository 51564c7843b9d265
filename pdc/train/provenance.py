"""Provenance written beside every model: the resolved config and the git revision."""

from __future__ import annotations

import subprocess
from pathlib import Path


def git_revision(root: str | Path = ".") -> str:
    """``<commit>`` (+ ``-dirty`` when the work tree has changes), or ``unknown``."""
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, capture_output=True, text=True, check=True).stdout
        return rev + ("-dirty" if dirty.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
