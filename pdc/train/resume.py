"""Resuming a training stage, and keeping the runs of other params beside it.

A training stage's checkpoint folder (``checkpoints/<name>/``, a persistent DVC output) holds
the run of the current params and inputs at its top level (checkpoints, ``history.csv``,
TensorBoard events, the untrained figures, ``run.json``) and every run of other params or inputs
in ``runs/<key>/``, ``key`` the first 12 hex digits of ``run_key`` (the sha256 of that run's
params and input fingerprints).

``check_resumable`` (called by every training stage before it writes anything there) compares
the run at the top with the stage's params section and inputs now:

- the same, or changed only in how long and how fast it runs (``RESUMABLE``): it continues;
- different (``dvc exp run -S <stage>.<param>=...``, an edited ``params.yaml``, a regenerated
  motion library, a retrained prior): that run moves to ``runs/<its key>/``, and a run of the
  current params kept there earlier moves back to the top and continues where it stopped;
  without one the stage starts fresh.

So an experiment never extends or deletes another params' run, and going back to those params
finds it again. Inputs are compared by their fingerprints (sha256 of the motion library, the
teacher's or prior's weights, the scene, objects and pre-grasps), kept in the checkpoint's
config under ``input_sha256``. Under torch.distributed rank 0 moves the folders and the other
ranks wait for it, then all read the same run.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from pathlib import Path

from pdc.rl import distributed
from pdc.rl.checkpoint import latest_checkpoint, load_checkpoint


log = logging.getLogger(__name__)
RUNS = "runs"  # the checkpoint folder's subfolder of runs under other params or inputs
RUN_FILE = "run.json"  # the params and input fingerprints of the run beside it


class CheckpointMismatch(RuntimeError):
    """The checkpoint folder holds a run of another configuration."""


# Keys that may change between a run and its continuation: how long and how fast it runs, and
# (the prior) its evaluation alone.
RESUMABLE = {"num_threads", "torch_threads", "dist_backend", "runner.iterations",
             "runner.save_every", "runner.keep_checkpoints", "runner.log_every",
             "runner.progress", "runner.update_threads", "dagger.iterations",
             "dagger.save_every", "dagger.keep_checkpoints", "dagger.progress",
             "dagger.update_threads"}
RESUMABLE_PREFIXES = ("standing.", "authority.")


def resumable(key: str) -> bool:
    return key in RESUMABLE or key.startswith(RESUMABLE_PREFIXES)


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        out.update(_flatten(v, key + ".") if isinstance(v, dict) else {key: v})
    return out


def _plain(x) -> dict:
    """A dataclass or dict as flat JSON values (tuples and lists alike)."""
    return _flatten(json.loads(json.dumps(dataclasses.asdict(x) if dataclasses.is_dataclass(x)
                                          else x)))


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


def changed_params(saved: dict, cfg) -> list[str]:
    """The keys of ``cfg`` (a params section's dataclass) that differ from ``saved`` (that
    section as a run recorded it), ``RESUMABLE`` keys aside. A key ``saved`` lacks (a param
    added to the code since) counts at its default: the old run ran without it, which is what
    the default means."""
    old, new, default = _plain(saved), _plain(cfg), _plain(type(cfg)())
    return sorted(k for k in set(old) | set(new)
                  if old.get(k) != new.get(k) and not resumable(k)
                  and not (k not in old and new.get(k) == default.get(k)))


def run_key(saved: dict, cfg_type: type, inputs: dict[str, str] | None) -> str:
    """sha256 of a run's params (``saved``: its section, missing keys at their defaults,
    ``RESUMABLE`` keys aside) and input fingerprints: the name of its folder in ``runs/``."""
    params = {**_plain(cfg_type()), **_plain(saved)}
    body = {"params": {k: v for k, v in params.items() if not resumable(k)},
            "inputs": dict(inputs or {})}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def recorded_run(folder: Path, section: str, record_first: bool = False
                 ) -> tuple[dict, dict] | None:
    """(params section, input fingerprints) of the run in ``folder``: its newest checkpoint's
    config, else its ``run.json`` (that first with ``record_first``: a kept run's, which
    names the same params without loading a checkpoint); None for a folder with neither."""
    record = Path(folder) / RUN_FILE
    path = None if record_first and record.is_file() else latest_checkpoint(folder)
    if path is not None:
        config = load_checkpoint(path)["config"]
    elif record.is_file():
        config = json.loads(record.read_text())
    else:
        return None
    return config.get(section, {}), config.get("input_sha256") or {}


def _changes(recorded: tuple[dict, dict], cfg, inputs: dict[str, str] | None) -> list[str]:
    return changed_params(recorded[0], cfg) + changed_inputs(recorded[1], inputs)


def _move_contents(src: Path, dst: Path, skip: str | None = None) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    for entry in sorted(src.iterdir()):
        if entry.name != skip:
            entry.rename(dst / entry.name)


def _park(folder: Path, recorded: tuple[dict, dict], cfg_type: type) -> Path:
    """Move the run at the top of ``folder`` to ``runs/<its key>/``; that folder."""
    key = run_key(recorded[0], cfg_type, recorded[1])[:12]
    target, n = folder / RUNS / key, 1
    while target.exists():  # the same key twice (a run kept before the inputs were recorded)
        n += 1
        target = folder / RUNS / f"{key}-{n}"
    _move_contents(folder, target, skip=RUNS)
    return target


def _kept_match(folder: Path, section: str, cfg, inputs: dict[str, str] | None) -> Path | None:
    """The folder in ``runs/`` whose run the current params continue (its own key first)."""
    runs = folder / RUNS
    if not runs.is_dir():
        return None
    own = run_key(dataclasses.asdict(cfg), type(cfg), inputs)[:12]
    for sub in sorted(runs.iterdir(), key=lambda p: (p.name != own, p.name)):
        recorded = recorded_run(sub, section, record_first=True) if sub.is_dir() else None
        if recorded is not None and not _changes(recorded, cfg, inputs):
            return sub
    return None


def settle(folder: Path, cfg, section: str, inputs: dict[str, str] | None) -> str:
    """Put the run the current params continue at the top of ``folder`` (see the module's
    docstring) and record them in its ``run.json``; what was done: ``continue``, ``fresh``
    (nothing to continue), ``restored`` (a kept run moved back up)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    recorded = recorded_run(folder, section)
    what = "continue" if recorded is not None else "fresh"
    changes = _changes(recorded, cfg, inputs) if recorded is not None else []
    if changes:
        parked = _park(folder, recorded, type(cfg))
        log.warning("%s: its run was trained with other params or inputs (%s); kept in %s",
                    folder, ", ".join(changes), parked)
        what = "fresh"
    elif recorded is None and any(p.name != RUNS for p in folder.iterdir()):
        what = "continue"  # files of a run that recorded nothing yet: as before, continued
    if what == "fresh":
        match = _kept_match(folder, section, cfg, inputs)
        if match is not None:
            _move_contents(match, folder)
            match.rmdir()
            log.info("%s: continuing the run of these params kept in %s", folder, match)
            what = "restored"
    record = {section: dataclasses.asdict(cfg), "input_sha256": dict(inputs or {})}
    (folder / RUN_FILE).write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    return what


def check_resumable(folder: Path, cfg, section: str = "train_imitator",
                    inputs: dict[str, str] | None = None) -> None:
    """Make ``folder`` hold the run that ``cfg`` (the dataclass of params section ``section``)
    and ``inputs`` (``input_fingerprints`` of the stage's inputs now) continue, before the stage
    writes anything there: the run at its top when only ``RESUMABLE`` keys changed, else a run
    of these params kept in ``runs/``, else nothing (a fresh start); the run of other params
    is kept in ``runs/<key>/`` (``settle``). Every rank calls it; rank 0 moves the folders."""
    if distributed.is_main():
        settle(Path(folder), cfg, section, inputs)
    distributed.barrier()
