"""Resuming a training stage: refuse to continue a checkpoint folder under other params, or
from other inputs (a regenerated motion library, a retrained prior or teacher, a rebuilt scene:
their fingerprints are kept in the checkpoint's config under ``input_sha256``).

``PDC_ON_CHANGED_PARAMS=restart`` in the environment starts such a run over instead (the
folder's old checkpoints are deleted, with a warning): what an ablation needs, ``dvc exp run
-S <stage>.<param>=...``, since DVC restores a stage's persistent checkpoint folder before it
runs the experiment (README, "Comparing runs").
"""

from __future__ import annotations

import dataclasses
import hashlib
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


# What a training stage reads from its input folders: weights, data, scenes and meshes (not the
# metrics, READMEs or plots an evaluation rewrites beside them).
FINGERPRINT_SUFFIXES = (".pt", ".npz", ".xml", ".obj", ".stl", ".urdf")


def fingerprint(path: Path) -> str:
    """sha256 of a file, or of a folder's files with ``FINGERPRINT_SUFFIXES`` (their relative
    paths and bytes, sorted)."""
    path = Path(path)
    if path.is_file():
        return hashlib.sha256(path.read_bytes()).hexdigest()
    digest = hashlib.sha256()
    for f in sorted(p for p in path.rglob("*") if p.is_file()
                    and p.suffix in FINGERPRINT_SUFFIXES):
        digest.update(str(f.relative_to(path)).encode() + b"\0")
        digest.update(hashlib.sha256(f.read_bytes()).digest())
    return digest.hexdigest()


def input_fingerprints(inputs: dict[str, Path]) -> dict[str, str]:
    """``{name: fingerprint}`` of a stage's input files and folders (missing ones left out)."""
    return {k: fingerprint(v) for k, v in inputs.items() if Path(v).exists()}


def changed_inputs(saved: dict | None, inputs: dict[str, str] | None) -> list[str]:
    if not saved or not inputs:  # a checkpoint older than the fingerprints: accepted
        return []
    return sorted(f"input {k}" for k in set(saved) & set(inputs) if saved[k] != inputs[k])


def check_resumable(folder: Path, cfg, section: str = "train_imitator",
                    inputs: dict[str, str] | None = None) -> None:
    """Refuse to continue a checkpointed run under a different config ``cfg`` (the dataclass
    of params section ``section``, kept in the checkpoint's config under that name) other than
    its length and thread counts: a changed sigma or reward must not silently extend an old
    run. A key the saved config lacks (a param added to the code since) is accepted at its
    default value: the old run ran without it, which is what the default means. ``inputs``
    (``input_fingerprints``): the stage's inputs now, compared with the checkpoint's
    ``input_sha256``."""
    path = latest_checkpoint(folder)
    if path is None:
        return
    config = load_checkpoint(path)["config"]
    saved = config.get(section, {})
    old = _flatten(json.loads(json.dumps(saved)))  # tuples and lists alike
    new = _flatten(json.loads(json.dumps(dataclasses.asdict(cfg))))
    default = _flatten(json.loads(json.dumps(dataclasses.asdict(type(cfg)()))))
    changed = sorted(k for k in set(old) | set(new)
                     if old.get(k) != new.get(k) and k not in _RESUMABLE_CHANGES
                     and not (k not in old and new.get(k) == default.get(k)))
    changed += changed_inputs(config.get("input_sha256"), inputs)
    several = dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1
    if changed and os.environ.get(ENV, "refuse") == "restart" and not several:
        log.warning("%s: its checkpoints were trained with other params or inputs (%s); "
                    "%s=restart: deleting them and starting over", folder, ", ".join(changed),
                    ENV)
        shutil.rmtree(folder)
        Path(folder).mkdir(parents=True)
        return
    if changed:
        raise CheckpointMismatch(
            f"{folder}: its checkpoints were trained with other params or inputs "
            f"({', '.join(changed)}); delete the folder to start over (or set {ENV}=restart, "
            "as for `dvc exp run -S`), or restore them to continue that run")
