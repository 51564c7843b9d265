"""Resuming a training stage: refuse to continue a checkpoint folder under other params.

``PDC_ON_CHANGED_PARAMS=restart`` in the environment starts such a run over instead (the
folder's old checkpoints are deleted, with a warning): what an ablation needs, ``dvc exp run
-S <stage>.<param>=...``, since DVC restores a stage's persistent checkpoint folder before it
runs the experiment (README, "Comparing runs").
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
from pathlib import Path

import torch.distributed as dist

from pdc.rl.checkpoint import latest_checkpoint, load_checkpoint


log = logging.getLogger(__name__)
ENV = "PDC_ON_CHANGED_PARAMS"  # "restart": start a run of other params over; else refuse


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
    several = dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1
    if changed and os.environ.get(ENV, "refuse") == "restart" and not several:
        log.warning("%s: its checkpoints were trained with other params (%s); %s=restart: "
                    "deleting them and starting over", folder, ", ".join(changed), ENV)
        shutil.rmtree(folder)
        Path(folder).mkdir(parents=True)
        return
    if changed:
        raise CheckpointMismatch(
            f"{folder}: its checkpoints were trained with other params ({', '.join(changed)}); "
            f"delete the folder to start over (or set {ENV}=restart, as for `dvc exp run -S`), "
            "or restore those params to continue that run")
