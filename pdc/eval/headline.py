"""Headline metrics: what each stage declares as its DVC ``metrics`` files.

``dvc metrics show`` prints one row per metrics file and one column per key found in any of
them, ``dvc exp show`` one column per file and key, and ``dvc metrics diff`` one line per
changed key. So the pipeline's metrics files share one small vocabulary of short keys,
``COLUMNS`` (the paper's metrics, the prior's authority, what the data stages kept,
``samples``; one meaning each, whichever file holds it), and hold one flat row each: a stage
that has several rows of figures (the untrained policy beside the trained one, a kitchen's
scene x object splits, an evaluated model's object splits) writes one file per row,
``ROW_FILES`` naming them (``metrics/phc_x.json`` and ``metrics/phc_x_untrained.json``;
``row_path``). The whole pipeline's ``dvc metrics show`` is then one page, under 200
characters wide. Everything else (per clip, per object, per scene, recordings, seeds,
settings, iterations, wall-clock timings) goes to the stage's details file, a plain JSON
output beside it (``metrics/<name>_details.json``, or the ``stats.json`` of a data stage's
output folder), which the report and ``play`` read.

A row is a flat dict from ``COLUMNS`` keys to numbers (None for a metric undefined in a run,
such as E_pos when nothing was picked up): no strings, lists, booleans or nesting, no other
key (a timing or a seed, named as such, would make every ``dvc metrics diff`` between two runs
of the same seed noisy), and at most ``MAX_NUMBERS`` numbers. ``check_headline`` enforces this
and ``write_headline`` checks before writing, so a stage fails at once, naming the file and
the key, rather than letting its metrics grow back. Floats are rounded to ``SIGNIFICANT``
digits (the details keep every digit), which also keeps round-off out of ``dvc metrics diff``.

The functions below build each stage's rows from its details (the dict the stage wrote as its
metrics before the split, so the details keep every key they had).
"""

from __future__ import annotations

import math
import numbers
import re
from pathlib import Path

from pdc.io import write_json

MAX_NUMBERS = 20  # numbers per metrics file
SIGNIFICANT = 4   # significant digits of a headline float

# the only keys a metrics file may hold: short, so that the pipeline's table fits a page
COLUMNS = {
    "kept": "what a data stage kept: motion clips, pre-grasp sequences, kitchen scenes",
    "succ": "success rate: imitation, clips tracked to the end; tabletop, Succ",
    "mpjpe": "E_mpjpe (mm): root-relative mean per-joint position error",
    "g_mpjpe": "E_g-mpjpe (mm): global mean per-joint position error",
    "acc": "E_acc (mm/frame^2): acceleration error",
    "vel": "E_vel (mm/frame): velocity error",
    "wrist": "authority: spread (std across rollouts) of a wrist's position after 1 s of "
             "latents in the task policy's action space, the smaller of the two wrists (m)",
    "upright": "authority: share of those rollouts still upright after 5 s (1 s of latents, "
               "then the prior's mean)",
    "held": "the wrist spread with one latent per rollout held for the 1 s (a command) (m)",
    "held_up": "share of those held-latent rollouts still upright after 5 s",
    "pick": "pick-up rate",
    "d_pre": "mean hand-to-pre-grasp distance at contact start (m)",
    "d_med": "its median (m)",
    "e_pos": "E_pos (mm): object to marker while carried",
    "search": "Succ_search: the target object in view",
    "grasp": "Succ_grasp: picked up with the hand(s) asked for",
    "traj": "Succ_traj: carried to the marker and released",
    "drawer": "Succ_drawer: drawer opened",
    "samples": "training samples (env steps) the model saw",
}

# details key -> column, per kind of row
IMITATION = {"success_rate": "succ", "mpjpe_mm": "mpjpe", "g_mpjpe_mm": "g_mpjpe",
             "acc_mm_per_frame2": "acc", "vel_mm_per_frame": "vel"}
TABLETOP = {"success_rate": "succ", "pick_rate": "pick", "pregrasp_distance_m": "d_pre",
            "pregrasp_distance_median_m": "d_med", "epos_mm": "e_pos"}
KITCHEN = {"succ_search": "search", "succ_grasp": "grasp", "succ_traj": "traj",
           "e_pos_mm": "e_pos", "succ_drawer": "drawer"}
SPLITS = ("train", "test")
KITCHEN_ROWS = tuple(f"{s}_{o}" for s in SPLITS for o in SPLITS)  # scenes_objects

# each stage's row files, as suffixes of its --metrics path ("" is that path itself); dvc.yaml
# declares exactly these (tests/test_metrics_headline.py)
ROW_FILES = {
    "retarget": ("",), "extract_pregrasps": ("",), "synth_kitchens": ("",), "plan_demos": ("",),
    "train_imitator": ("", "untrained"), "distill_prior": ("",),
    "train_oracle": ("", "untrained"), "train_tabletop": ("", "untrained"),
    "train_kitchen": KITCHEN_ROWS,
}

# words (between _ . / -) that make a key a timing or a seed, not a result
TIMING_WORDS = frozenset({"s", "sec", "secs", "second", "seconds", "ms", "minute", "minutes",
                          "hour", "hours", "time", "times", "timing", "duration", "elapsed",
                          "wall", "clock", "fps", "sps", "throughput"})
SEED_WORDS = frozenset({"seed", "seeds"})


def details_path(metrics: str | Path) -> Path:
    """The details file beside a metrics file: ``metrics/phc_x.json`` ->
    ``metrics/phc_x_details.json``."""
    metrics = Path(metrics)
    return metrics.with_name(f"{metrics.stem}_details{metrics.suffix or '.json'}")


def details_pattern(metrics: str) -> str:
    """``details_path`` of a ``{task}`` pattern: ``metrics/eval_{task}.json`` ->
    ``metrics/eval_{task}_details.json``."""
    return str(details_path(metrics))


def row_path(metrics: str | Path, row: str) -> Path:
    """The file of one row: ``row_path("metrics/phc_x.json", "untrained")`` ->
    ``metrics/phc_x_untrained.json``; row ``""`` is ``metrics`` itself."""
    metrics = Path(metrics)
    return metrics if not row else metrics.with_name(
        f"{metrics.stem}_{row}{metrics.suffix or '.json'}")


# -- the check ----------------------------------------------------------------------------------
def _words(key: str) -> set[str]:
    return {w for w in re.split(r"[_./\-\s]+", str(key).lower()) if w}


def key_problem(key: str) -> str | None:
    """Why ``key`` cannot be a headline key (a timing, a seed, not a column), or None."""
    words = _words(key)
    if words & TIMING_WORDS:
        return ("names a timing (wall-clock figures differ between runs of the same seed): "
                "move it to the details file")
    if words & SEED_WORDS:
        return "names a seed (a setting, not a result): move it to the details file"
    if key not in COLUMNS:
        return ("is not one of the shared columns (pdc.eval.headline.COLUMNS: "
                f"{', '.join(COLUMNS)}): use one of them, or move it to the details file")
    return None


def check_headline(headline: dict, path: str | Path = "<headline>",
                   limit: int = MAX_NUMBERS) -> dict:
    """``headline`` if it is a valid row (see the module's doc), else ValueError naming
    ``path`` and the offending key."""
    if not isinstance(headline, dict):
        raise ValueError(f"{path}: headline metrics must be a dict, not "
                         f"{type(headline).__name__}")
    for key, value in headline.items():
        if isinstance(value, dict):
            raise ValueError(f"{path}: headline metrics key '{key}' holds a nested dict; a "
                             "metrics file is one flat row: write each row to its own file "
                             "(pdc.eval.headline.row_path)")
        why = key_problem(str(key))
        if why:
            raise ValueError(f"{path}: headline metrics key '{key}' {why}")
        if isinstance(value, bool):
            raise ValueError(f"{path}: headline metrics key '{key}' holds a boolean "
                             f"({value!r}); write a rate or a count, or move it to the "
                             "details file")
        if value is not None and not isinstance(value, numbers.Real):
            kind = "a string" if isinstance(value, str) else f"a {type(value).__name__}"
            raise ValueError(f"{path}: headline metrics key '{key}' holds {kind} "
                             f"({value!r:.60}); a metrics file holds numbers only: move it to "
                             "the details file")
    if len(headline) > limit:
        raise ValueError(f"{path}: the file holds {len(headline)} headline numbers, more than "
                         f"pdc.eval.headline.MAX_NUMBERS = {limit}: keep the headline to the "
                         "stage's main results and move the rest to the details file")
    return headline


def rounded(obj):
    """``obj`` with every float rounded to ``SIGNIFICANT`` significant digits (numpy scalars
    made Python numbers, NaN None)."""
    if isinstance(obj, dict):
        return {k: rounded(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(rounded(v) for v in obj)
    if isinstance(obj, numbers.Integral) and not isinstance(obj, bool):
        return int(obj)
    if isinstance(obj, numbers.Real) and not isinstance(obj, bool):
        obj = float(obj)
        if not math.isfinite(obj):
            return None
        return float(f"{obj:.{SIGNIFICANT}g}") if obj != 0.0 else obj
    return obj


def write_headline(path: str | Path, headline: dict) -> Path:
    """Check one row (``check_headline``), round its floats and write it."""
    return write_json(path, rounded(check_headline(headline, path)))


def _checked(metrics: str | Path, rows: dict[str, dict]) -> list[tuple[Path, dict]]:
    """(file, row) of every row of ``rows`` (suffix -> row), each checked."""
    return [(path, check_headline(headline, path)) for path, headline in
            ((row_path(metrics, row), headline) for row, headline in rows.items())]


def _write(checked: list[tuple[Path, dict]]) -> list[Path]:
    return [write_json(path, rounded(headline)) for path, headline in checked]


def write_rows(metrics: str | Path, rows: dict[str, dict]) -> list[Path]:
    """Every row of ``rows`` (suffix -> row) at ``row_path(metrics, suffix)``, all checked
    before the first is written (so a bad row leaves the old files as they were)."""
    return _write(_checked(metrics, rows))


def write_metrics(metrics: str | Path, details: dict, rows: dict[str, dict],
                  details_file: str | Path | None = None) -> None:
    """A training stage's files: ``details`` (every figure) at ``details_file`` (default:
    ``details_path(metrics)``), then its rows, all checked before anything is written."""
    checked = _checked(metrics, rows)
    write_json(details_file or details_path(metrics), details)
    _write(checked)


# -- picking ------------------------------------------------------------------------------------
def pick(d: dict | None, names: dict[str, str]) -> dict:
    """``{column: d[key]}`` for each ``key -> column`` of ``names`` that ``d`` has."""
    d = d or {}
    return {col: d[key] for key, col in names.items() if key in d}


def samples(m: dict | None) -> dict:
    m = m or {}
    return {"samples": m["samples"]} if "samples" in m else {}


def _trained_untrained(m: dict, names: dict[str, str]) -> dict[str, dict]:
    return {"": {**pick(m, names), **samples(m)}, "untrained": pick(m.get("untrained"), names)}


def _authority(m: dict) -> dict:
    """The closed-loop authority in the task policy's action space (every scale and both
    wrists stay in the details): the smaller wrist spread and the upright share, in the
    residual basis at sigma 1 (a typical residual per direction) when it was measured there,
    else in the raw latent at the first scale (the raw task policy's sigma); with the latent
    held for the second too (``held``, ``held_up``) when that was measured."""
    authority = m.get("authority") or {}
    in_basis = authority.get("basis") or {}
    if _spread(in_basis.get("s1")):
        figures, scale = in_basis, "s1"
    else:
        scales = [k for k, v in authority.items() if _spread(v)]
        if not scales:
            return {}
        figures, scale = authority, scales[0]
    return {**_spread(figures[scale]),
            **_spread((figures.get("held") or {}).get(scale), held=True)}


def _spread(a: dict | None, held: bool = False) -> dict:
    if not isinstance(a, dict) or "wrist_spread_m" not in a:
        return {}
    wrist, upright = ("held", "held_up") if held else ("wrist", "upright")
    return {wrist: min(a["wrist_spread_m"].values()), upright: a.get("upright_frac")}


# -- the training and data stages ---------------------------------------------------------------
def imitator_headline(m: dict) -> dict[str, dict]:
    """``train_imitator``: PHC's five metrics and the samples; the untrained policy's row."""
    return _trained_untrained(m, IMITATION)


def prior_headline(m: dict) -> dict[str, dict]:
    """``distill_prior``: the student's imitation metrics (its gaps to the teacher are this
    row against ``phc_x``'s), its authority at the task policy's sigma, the samples."""
    return {"": {**pick(m, IMITATION), **_authority(m), **samples(m)}}


def tabletop_headline(m: dict) -> dict[str, dict]:
    """``train_oracle`` / ``train_tabletop``: Succ, the pick-up rate, the pre-grasp distance
    (mean and median), E_pos, the samples; the untrained policy's row."""
    return _trained_untrained(m, TABLETOP)


def _kitchen_rows(splits: dict, extra: dict) -> dict[str, dict]:
    """One row per ``<scenes>_<objects>`` split of a ``{scenes: {objects: summary}}`` dict
    (``pdc.train.kitchen.evaluate_splits``): Succ_search, Succ_grasp, Succ_traj, E_pos,
    Succ_drawer, then ``extra``; a combination skipped or missing gives an empty row."""
    out = {}
    for scenes in SPLITS:
        for objects in SPLITS:
            s = (splits.get(f"{scenes}_scenes") or {}).get(f"{objects}_objects")
            ok = isinstance(s, dict) and "skipped" not in s and s.get("status", "ok") == "ok"
            out[f"{scenes}_{objects}"] = {**pick(s, KITCHEN), **extra} if ok else {}
    return out


def kitchen_headline(m: dict) -> dict[str, dict]:
    """``train_kitchen``: the paper's Table 2 (Succ_search, Succ_grasp, Succ_traj, E_pos,
    Succ_drawer), one row per training / test kitchens x objects, each with the samples. The
    warm start's figures stay in the details (``warm_start``)."""
    return _kitchen_rows(m, samples(m))


def motions_headline(stats: dict) -> dict[str, dict]:
    """``retarget``: the clips kept (read, dropped, frames and the rest in ``stats.json``)."""
    return {"": pick(stats, {"clips_kept": "kept"})}


def pregrasps_headline(stats: dict) -> dict[str, dict]:
    """``extract_pregrasps``: the sequences kept (pre-grasps; the rest in ``stats.json``)."""
    return {"": pick(stats, {"sequences": "kept"})}


def demos_headline(summary: dict) -> dict[str, dict]:
    """``plan_demos``: the demonstrations kept, their lift (pick-up) and success rates and the
    hands' mean pre-grasp distance at contact start (costs and per object in ``stats.json``)."""
    return {"": pick(summary, {"demos": "kept", "lift_rate": "pick", "success_rate": "succ",
                               "pregrasp_distance_m": "d_pre"})}


def kitchens_headline(stats: dict) -> dict[str, dict]:
    """``synth_kitchens``: the scenes kept (drawers, doors and the rest in ``stats.json``)."""
    return {"": pick(stats, {"scenes": "kept"})}


# -- the evaluate stage -------------------------------------------------------------------------
def _compute(m: dict) -> dict:
    return samples(m.get("compute"))


def eval_imitation_rows(models: dict) -> dict[str, dict]:
    m = models.get("phc_x")
    return {"": {**pick(m.get("summary"), IMITATION), **_compute(m)}} if m else {}


def eval_prior_rows(models: dict) -> dict[str, dict]:
    m = models.get("pulse_x")
    # the student's imitation only: its standing check stays in the details (``standing``), as
    # ``upright`` is the authority's share (the training stage's row), not the standing check's
    return {"": {**pick(m.get("summary"), IMITATION), **_compute(m)}} if m else {}


def eval_tabletop_rows(models: dict) -> dict[str, dict]:
    """One row per model folder and object split: ``<modality>_<split>`` (the folder's name
    without ``tabletop_``), the tabletop columns and the samples."""
    out = {}
    for name, m in models.items():
        for split in SPLITS:
            s = (m.get("splits") or {}).get(split)
            ok = isinstance(s, dict) and s.get("status", "ok") == "ok"
            out[f"{name.removeprefix('tabletop_')}_{split}"] = \
                {**pick(s, TABLETOP), **_compute(m)} if ok else {}
    return out


def eval_kitchen_rows(models: dict) -> dict[str, dict]:
    m = models.get("kitchen")
    return _kitchen_rows(m.get("splits") or {}, _compute(m)) if m else {}


def generic_rows(models: dict) -> dict[str, dict]:
    """A task without its own rows: per model folder, its top-level numbers under a column
    name."""
    return {name: {k: v for k, v in m.items() if k in COLUMNS and isinstance(v, numbers.Real)
                   and not isinstance(v, bool)} for name, m in models.items()}


EVAL_ROWS = {"imitation": eval_imitation_rows, "prior": eval_prior_rows,
             "tabletop": eval_tabletop_rows, "kitchen": eval_kitchen_rows}


def eval_headline(task: dict) -> dict[str, dict]:
    """An ``evaluate`` task's rows from its details (``metrics/eval_<task>_details.json``):
    row suffix -> row; ``{"": {}}`` for a task not run (an empty file)."""
    if task.get("status") != "ok":
        return {"": {}}
    fn = EVAL_ROWS.get(task.get("task"), generic_rows)
    return fn(task.get("models") or {}) or {"": {}}


def write_eval_headline(path: str | Path, task: dict) -> list[Path]:
    """``eval_headline(task)``'s rows, checked and written beside ``path``."""
    return write_rows(path, eval_headline(task))
