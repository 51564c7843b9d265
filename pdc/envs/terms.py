"""Named reward and termination terms.

A term is a pure function ``fn(ctx, **params) -> [N]`` of a context (a dict of batched arrays the
env fills each step). A config maps each term's name to its weight and parameters; ``combine``
sums ``weight * fn(ctx, **params)`` and returns every weighted term, so each is logged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

TermFn = Callable[..., np.ndarray]


@dataclass(frozen=True)
class TermConfig:
    """One term of a reward: its weight and keyword parameters."""

    weight: float = 1.0
    params: dict = field(default_factory=dict)


def combine(registry: dict[str, TermFn], config: dict[str, TermConfig], ctx: dict
            ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Total reward [N] and the weighted value [N] of each term named in ``config``."""
    unknown = sorted(set(config) - set(registry))
    if unknown:
        raise ValueError(f"unknown reward term(s) {', '.join(unknown)}; "
                         f"known: {', '.join(sorted(registry))}")
    parts = {name: cfg.weight * registry[name](ctx, **cfg.params) for name, cfg in config.items()}
    total = np.sum(list(parts.values()), axis=0) if parts else np.zeros(0)
    return total, parts
