"""Named reward and termination terms.

A term is a pure function ``fn(ctx, **params) -> [N]`` of a context (a dict of batched arrays the
env fills each step). A config maps each term's name to its weight and parameters, and
optionally to ``term``, the registry's function to use when the entry's name is not one (so one
function serves twice with different parameters: a coarse and a fine kernel of one distance);
``combine`` sums ``weight * fn(ctx, **params)`` and returns every weighted term, so each is
logged. The terms and ``combine`` take NumPy arrays or torch tensors (the array API,
docs/gpu_backend.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from array_api_compat import array_namespace

TermFn = Callable[..., np.ndarray]


@dataclass(frozen=True)
class TermConfig:
    """One term of a reward: its weight, keyword parameters and (when the entry's name is not
    the registry's) the registered function ``term`` it uses."""

    weight: float = 1.0
    params: dict = field(default_factory=dict)
    term: str = ""


def combine(registry: dict[str, TermFn], config: dict[str, TermConfig], ctx: dict
            ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Total reward [N] and the weighted value [N] of each term named in ``config``."""
    fns = {name: cfg.term or name for name, cfg in config.items()}
    unknown = sorted(f"{name} (term: {fn})" if fn != name else name
                     for name, fn in fns.items() if fn not in registry)
    if unknown:
        raise ValueError(f"unknown reward term(s) {', '.join(unknown)}; "
                         f"known: {', '.join(sorted(registry))}")
    parts = {name: cfg.weight * registry[fns[name]](ctx, **cfg.params)
             for name, cfg in config.items()}
    if not parts:
        return np.zeros(0), parts
    xp = array_namespace(*parts.values())
    total = xp.sum(xp.stack(list(parts.values())), axis=0)
    return total, parts
