"""Resuming a training stage: refuse to continue a checkpoint folder under other params."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from pdc.rl.checkpoint import latest_checkpoint, load_checkpoint


class CheckpointMismatch(RuntimeError):
    """The checkpoint folder holds a run of another configuration."""


# Keys that may change between a run and its continuation: how long and how fast it runs.
_RESUMABLE_CHANGES = {"num_threads", "torch_threads", "dist_backend", "runner.iterations",
                      "runner.save_every", "runner.keep_checkpoints", "runner.log_every",
                      "runner.progress", "runner.update_threads"}


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        out.update(_flatten(v, key + ".") if isinstance(v, dict) else {key: v})
    return out


def check_resumable(folder: Path, cfg, section: str = "train_imitator") -> None:
    """Refuse to continue a checkpointed run under a different config ``cfg`` (the dataclass
    of params section ``section``, kept in the checkpoint's config under that name) other than
    its length and thread counts: a changed sigma or reward must not silently extend an old
    run. A key the saved config lacks (a param added to the code since) is accepted at its
    default value: the old run ran without it, which is what the default means."""
    path = latest_checkpoint(folder)
    if path is None:
        return
    saved = load_checkpoint(path)["config"].get(section, {})
    old = _flatten(json.loads(json.dumps(saved)))  # tuples and lists alike
    new = _flatten(json.loads(json.dumps(dataclasses.asdict(cfg))))
    default = _flatten(json.loads(json.dumps(dataclasses.asdict(type(cfg)()))))
    changed = sorted(k for k in set(old) | set(new)
                     if old.get(k) != new.get(k) and k not in _RESUMABLE_CHANGES
                     and not (k not in old and new.get(k) == default.get(k)))
    if changed:
        raise CheckpointMismatch(
            f"{folder}: its checkpoints were trained with other params ({', '.join(changed)}); "
            "delete the folder to start over, or restore those params to continue that run")
