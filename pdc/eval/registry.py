"""The evaluation tasks: one registry entry per task, so the ``evaluate`` stage and
``python -m pdc play`` treat every task the same way.

An entry (``EvalTask``) is three functions and a name:

    find_models(models: Path) -> list[Path]
        the trained model folders of this task under the models root (may be empty)
    evaluate(folder: Path, ctx: EvalContext) -> dict
        the metrics of one model folder (JSON-able; written under ``models.<folder name>`` of
        ``metrics/eval_<task>.json``; ``compute`` and ``recording`` are added by the stage)
    recording(folder: Path, ctx: EvalContext) -> pdc.eval.record.Recording   (optional)
        a one-env env, the deterministic policy and a TaskView, for videos and MCAP logs

Register with ``register(EvalTask(...))`` in ``pdc/eval/tasks.py``; ``get_task(name)`` finds
an entry (and says clearly when a task has none yet).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from pdc.train.oracle import TabletopPaths


@dataclass(frozen=True)
class EvaluateConfig:
    """The ``evaluate`` params section: deterministic actions, fixed seeds."""

    seed: int = 1             # every env generator, torch, the recorded episodes
    tasks: tuple[str, ...] = ("imitation", "prior", "tabletop", "kitchen")
    splits: tuple[str, ...] = ("train", "test")  # object splits (kitchens: scenes too)
    num_threads: int = 0      # simulation threads; 0 = every CPU of this process
    torch_threads: int = 1
    episodes: int = 16        # episodes per split for a state policy (parallel envs, one each)
    visual_episodes: int = 4  # the same for a policy that renders its input (pixels)
    imitation_envs: int = 16  # parallel envs for the imitation clips (every clip once)
    standing_envs: int = 8    # episodes of the prior's standing check
    kitchen_envs_per_scene: int = 2  # kitchen envs per scene and split pair (one segment each)
    video_episodes: int = 1   # recorded episodes per policy (MP4 + MCAP); 0: none
    video_max_steps: int = 300  # at most this many recorded steps per policy
    video_height: int = 160   # px; the third-person view is 4/3 as wide
    jpeg_quality: int = 80    # MCAP camera frames


@dataclass(frozen=True)
class EvalContext:
    """What a task's functions may read: the params and the stage's input paths."""

    cfg: EvaluateConfig = field(default_factory=EvaluateConfig)
    models: Path = Path("models")
    train_metrics: Path = Path("metrics")  # the training stages' metrics and curves
    inputs: TabletopPaths = field(default_factory=TabletopPaths.mini)  # scene, objects, ...
    kitchens: Path = Path("data/processed/kitchens")


@dataclass(frozen=True)
class EvalTask:
    name: str
    find_models: Callable[[Path], list[Path]]
    evaluate: Callable[[Path, EvalContext], dict]
    recording: Callable[[Path, EvalContext], object] | None = None
    train_stage: str = ""     # the stage that makes its models (for messages)


class TaskNotAvailable(LookupError):
    """No evaluator is registered for a task name."""


TASKS: dict[str, EvalTask] = {}


def register(task: EvalTask) -> EvalTask:
    TASKS[task.name] = task
    return task


def get_task(name: str) -> EvalTask:
    import pdc.eval.tasks  # noqa: F401  (registers the built-in tasks)
    if name not in TASKS:
        raise TaskNotAvailable(f"{name} task not available yet: no evaluator is registered for "
                               f"it in pdc/eval/tasks.py (available: {', '.join(sorted(TASKS))})")
    return TASKS[name]


LONG_RUN_SUFFIX = "_cpu"  # pdc.tools.cpu_run's folders (models/<stage>_cpu): not pipeline outputs


def model_folders(root: Path, pattern: str, weights: str = "policy.pt") -> list[Path]:
    """Folders ``root/<pattern>`` that hold ``weights``, sorted by name; the long runs'
    ``<name>_cpu`` folders and their experiments' ``<name>_cpu_<tag>`` (``pdc.tools.cpu_run``,
    git-ignored, not DVC outputs) are left out, so a local long run does not change what the
    pipeline's ``evaluate`` reports."""
    return sorted(p for p in Path(root).glob(pattern)
                  if (p / weights).is_file() and not p.name.endswith(LONG_RUN_SUFFIX)
                  and LONG_RUN_SUFFIX + "_" not in p.name)
