"""Checkpoint files: ``<folder>/ckpt_<iteration:06d>.pt``, written atomically, newest kept.

A checkpoint is one ``torch.save`` dict (loaded with ``weights_only=True``):
  format 1, iteration, samples, config (resolved configs as plain dicts),
  ppo {model, optimizer, generator}, rng {torch, numpy, env}, env (env.state_dict() or None),
  obs / critic_obs (the observation the next step acts on), episode {return, length} trackers.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

FORMAT = 1
_NAME = re.compile(r"^ckpt_(\d+)\.pt$")


def checkpoint_path(folder: str | Path, iteration: int) -> Path:
    return Path(folder) / f"ckpt_{iteration:06d}.pt"


def list_checkpoints(folder: str | Path) -> list[tuple[int, Path]]:
    """(iteration, path) of every checkpoint in ``folder``, oldest first."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := _NAME.match(p.name))]
    return sorted(found)


def latest_checkpoint(folder: str | Path) -> Path | None:
    found = list_checkpoints(folder)
    return found[-1][1] if found else None


def atomic_write(path: str | Path, write) -> None:
    """Call ``write(file)`` on a temp file beside ``path``, fsync, then ``os.replace`` it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_checkpoint(folder: str | Path, iteration: int, state: dict[str, Any],
                    keep: int = 3) -> Path:
    """Write ``state`` as the checkpoint of ``iteration``; delete all but the ``keep`` newest."""
    path = checkpoint_path(folder, iteration)
    atomic_write(path, lambda f: torch.save({"format": FORMAT, **state}, f))
    for _, old in list_checkpoints(folder)[:-max(keep, 1)]:
        old.unlink(missing_ok=True)
    return path


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict:
    state = torch.load(path, map_location=map_location, weights_only=True)
    if state.get("format") != FORMAT:
        raise ValueError(f"{path}: checkpoint format {state.get('format')}, expected {FORMAT}")
    return state


def load_model(model: torch.nn.Module, path: str | Path) -> dict:
    """Load a checkpoint's policy weights (incl. the normaliser) into ``model``; the state."""
    state = load_checkpoint(path)
    model.load_state_dict(state["ppo"]["model"])
    return state


# -- random-number-generator states as checkpoint-safe values ----------------------------------
def numpy_global_state() -> dict:
    s = np.random.get_state(legacy=False)
    return {**s, "state": {**s["state"], "key": torch.from_numpy(s["state"]["key"].copy())}}


def set_numpy_global_state(s: dict) -> None:
    np.random.set_state({**s, "state": {**s["state"], "key": s["state"]["key"].numpy()}})


def generator_state(rng: Any) -> Any:
    """State of a torch.Generator (a uint8 tensor) or numpy Generator (its bit_generator dict)."""
    if isinstance(rng, torch.Generator):
        return rng.get_state()
    if isinstance(rng, np.random.Generator):
        return rng.bit_generator.state
    raise TypeError(f"env.rng: unsupported generator type {type(rng).__name__}")


def set_generator_state(rng: Any, state: Any) -> None:
    if isinstance(rng, torch.Generator):
        rng.set_state(state)
    elif isinstance(rng, np.random.Generator):
        rng.bit_generator.state = state
    else:
        raise TypeError(f"env.rng: unsupported generator type {type(rng).__name__}")
