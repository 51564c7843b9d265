"""Model folders of the PPO-trained policies (imitator, state oracle): weights, resolved config,
git revision and a README beside each other, and loading them back."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import torch

from pdc.config import from_dict
from pdc.io import write_json
from pdc.rl.checkpoint import atomic_write

WEIGHTS = "policy.pt"


def save_policy(folder: Path, policy: torch.nn.Module, resolved: dict, readme: str) -> None:
    """``policy.pt`` (state dict, written atomically), ``config.json`` (``resolved``, which
    holds ``revision``), ``revision.txt`` and ``README.md`` (``readme``)."""
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{WEIGHTS}.tmp"
    torch.save(policy.state_dict(), tmp)
    tmp.replace(folder / WEIGHTS)
    write_json(folder / "config.json", resolved)
    (folder / "revision.txt").write_text(resolved["revision"] + "\n")
    (folder / "README.md").write_text(readme)


def load_policy(folder: str | Path, section: str, config_cls: type,
                make_policy: Callable, extra: tuple[str, ...] = ()) -> tuple[torch.nn.Module, dict]:
    """The policy of a model folder (eval mode) and its resolved config: the params section
    ``section`` is rebuilt as ``config_cls`` and ``make_policy(cfg, obs_dim, act_dim, *[resolved
    [k] for k in extra])`` makes the network the weights load into."""
    folder = Path(folder)
    if not (folder / WEIGHTS).is_file():
        raise FileNotFoundError(f"{folder}: no {WEIGHTS} (run `dvc repro {section}`)")
    resolved = json.loads((folder / "config.json").read_text())
    cfg = from_dict(config_cls, resolved[section], f"{folder}/config.json")
    policy = make_policy(cfg, resolved["obs_dim"], resolved["act_dim"],
                         *(resolved[k] for k in extra))
    policy.load_state_dict(torch.load(folder / WEIGHTS, weights_only=True))
    policy.eval()
    return policy, resolved


def copy_history(src: Path, dst: Path) -> None:
    """The training curve for DVC plots (the runner's history CSV), if there is one."""
    if src.exists():
        atomic_write(dst, lambda f: f.write(src.read_bytes()))
