"""Progress bars that do not flood logs."""

from __future__ import annotations

import sys


def progress_interval() -> float:
    """Seconds between progress-bar refreshes: often on a terminal, rarely in a log file (a
    DVC or CI log would otherwise fill with bar redraws)."""
    return 0.5 if sys.stderr.isatty() else 30.0
