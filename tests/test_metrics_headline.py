"""Headline metrics (``pdc.eval.headline``): every DVC ``metrics`` file holds only a stage's
headline numbers, so ``dvc metrics show`` / ``dvc exp show`` / ``dvc metrics diff`` stay
readable; the details go to a plain JSON output beside it.

The checker itself; each stage's headline built from details shaped as the stages write them
(small inputs, no training); dvc.yaml's layout (each metrics file with its details output);
and every metrics file dvc.yaml declares, as it lies in the checkout (skipped until its stage
has run).
"""

from __future__ import annotations

import copy
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import resolve_dvc_template

from pdc.eval import headline as H

ROOT = Path(__file__).resolve().parents[1]
PAGE = {"width": 200, "lines": 40}  # a terminal page: what `dvc metrics show` must fit


# -- the checker --------------------------------------------------------------------------------
def test_a_good_row_passes():
    good = {"succ": 0.5, "mpjpe": 31.2, "e_pos": None, "samples": 1024}
    assert H.check_headline(good, "m.json") is good
    assert H.check_headline({}, "m.json") == {}


def test_the_vocabulary_is_small_and_short():
    """19 short column names: the whole pipeline's ``dvc metrics show`` stays a page wide."""
    assert len(H.COLUMNS) <= H.MAX_NUMBERS
    assert all(len(k) <= 9 and re.fullmatch(r"[a-z_]+", k) for k in H.COLUMNS), H.COLUMNS
    named = {*H.IMITATION.values(), *H.TABLETOP.values(), *H.KITCHEN.values()}
    assert named <= set(H.COLUMNS)


def test_too_many_numbers_fail_naming_the_file():
    with pytest.raises(ValueError, match=r"metrics/x\.json: the file holds 3 headline numbers"):
        H.check_headline({"succ": 1, "mpjpe": 2, "vel": 3}, "metrics/x.json", limit=2)


def test_nesting_and_unknown_keys_fail_naming_the_key():
    with pytest.raises(ValueError, match="key 'untrained' holds a nested dict.*own file"):
        H.check_headline({"succ": 0.5, "untrained": {"succ": 0.1}}, "m.json")
    with pytest.raises(ValueError, match="key 'success_rate' is not one of the shared columns"):
        H.check_headline({"success_rate": 0.5}, "m.json")


@pytest.mark.parametrize("bad, key", [
    ({"succ": "0.5"}, "succ"),          # a string
    ({"samples": [1, 2]}, "samples"),   # a list
    ({"succ": True}, "succ"),           # a boolean
])
def test_strings_lists_and_booleans_fail_naming_the_key(bad, key):
    with pytest.raises(ValueError, match=re.escape(f"m.json: headline metrics key '{key}'")):
        H.check_headline(bad, "m.json")


@pytest.mark.parametrize("key", ["train_seconds_this_run", "seconds", "hours", "steps_per_s",
                                 "seconds_per_scene", "collect_s", "wall_time", "update_time",
                                 "duration", "fps"])
def test_a_key_that_looks_like_a_timing_fails(key):
    with pytest.raises(ValueError, match=f"key '{key}' names a timing"):
        H.check_headline({key: 1.0}, "m.json")


def test_a_seed_fails():
    with pytest.raises(ValueError, match="key 'seed' names a seed"):
        H.check_headline({"seed": 1}, "m.json")


def test_write_headline_checks_rounds_and_writes(tmp_path):
    path = H.write_headline(tmp_path / "m.json", {"mpjpe": 36.163894233292986,
                                                  "succ": 0.35000000000000003,
                                                  "samples": 153600, "e_pos": None})
    assert json.loads(path.read_text()) == {"mpjpe": 36.16, "succ": 0.35, "samples": 153600,
                                            "e_pos": None}
    with pytest.raises(ValueError, match="names a timing"):
        H.write_headline(tmp_path / "bad.json", {"train_seconds_this_run": 3.0})
    assert not (tmp_path / "bad.json").exists()
    import numpy as np  # numpy scalars are written as JSON numbers, NaN as null
    path = H.write_headline(tmp_path / "np.json", {"samples": np.int64(7),
                                                   "e_pos": np.float64("nan"),
                                                   "succ": np.float32(0.25)})
    assert json.loads(path.read_text()) == {"samples": 7, "e_pos": None, "succ": 0.25}


def test_write_rows_writes_one_file_per_row_or_none(tmp_path):
    m = tmp_path / "phc_x.json"
    paths = H.write_rows(m, {"": {"succ": 0.5}, "untrained": {"succ": 0.1}})
    assert paths == [m, tmp_path / "phc_x_untrained.json"]
    assert json.loads(paths[1].read_text()) == {"succ": 0.1}
    with pytest.raises(ValueError, match="phc_x_untrained.json: headline metrics key 'x'"):
        H.write_rows(m, {"": {"succ": 0.9}, "untrained": {"x": 1}})
    assert json.loads(m.read_text()) == {"succ": 0.5}  # nothing written: the old files stay


def test_details_and_row_paths_lie_beside_the_metrics():
    assert H.details_path("metrics/phc_x.json") == Path("metrics/phc_x_details.json")
    assert H.row_path("metrics/phc_x.json", "") == Path("metrics/phc_x.json")
    assert H.row_path("metrics/kitchen.json", "test_train") == Path("metrics/kitchen_test_train.json")
    assert H.details_path(Path("models/phc_x_cpu/metrics.json")) == \
        Path("models/phc_x_cpu/metrics_details.json")
    assert H.details_pattern("metrics/eval_{task}.json") == "metrics/eval_{task}_details.json"


# -- each stage's headline, from details as the stages write them -------------------------------
IMITATION = {"success_rate": 0.4, "mpjpe_mm": 36.1638942, "g_mpjpe_mm": 73.9596,
             "acc_mm_per_frame2": 1.0501, "vel_mm_per_frame": 5.6122, "clips": 20}


def _tabletop_summary(episodes: int = 16) -> dict:
    return {"episodes": episodes, "episodes_both": 0, "episodes_left": 12, "episodes_right": 4,
            "epos_mm": None, "min_pregrasp_distance_m": 0.56, "pick_rate": 0.0,
            "pregrasp_distance_m": 0.65, "pregrasp_distance_median_m": 0.6512, "success_both": None, "success_left": 0.0,
            "success_rate": 0.0, "success_right": 0.0,
            "per_object": {o: {"episodes": 4, "epos_mm": None, "success_rate": 0.0}
                           for o in ("cubesmall", "cylindermedium", "torusmedium", "mug")}}


def _kitchen_summary() -> dict:
    return {"drawer_open": 0.1, "drawer_succ_search": 0.2, "e_pos_mm": 180.0, "episodes": 10,
            "episodes_drawer": 5, "episodes_object": 5, "succ_drawer": 0.2, "succ_grasp": 0.2,
            "succ_search": 0.4, "succ_traj": 0.0, "succ_traj_both": None, "succ_traj_left": 0.0,
            "succ_traj_right": 0.0,
            "per_object": {"mug": {"e_pos_mm": None, "episodes": 5, "succ_grasp": 0.0,
                                   "succ_search": 0.4, "succ_traj": 0.0}},
            "per_scene": {f"kitchen_{k}_000": {"episodes": 2, "succ_drawer": 0.0,
                                               "succ_search": 0.5, "succ_traj": 0.0}
                          for k in ("galley", "island", "l_shaped", "peninsula", "u_shaped")}}


def _kitchen_splits() -> dict:
    return {f"{s}_scenes": {f"{o}_objects": _kitchen_summary() for o in ("train", "test")}
            for s in ("train", "test")}


RECORDING = {"episodes": 1, "frame_size": [536, 160], "mcap": "reports/logs/x.mcap",
             "mean_return": 1.5, "model": "x", "seconds": 7.4, "seed": 1, "steps": 75,
             "success_rate": 0.0, "video": "reports/videos/x.mp4"}
COMPUTE = {"hours": 0.0552, "iterations": 150, "samples": 153600}
STANDING = {"episodes": 16, "fall_head_height": 0.9, "num_steps": 150,
            "hold_mean_pose": {"mean_steps": 150.0, "still_up_frac": 1.0},
            "prior": {"mean_steps": 145.8125, "still_up_frac": 0.9375},
            "prior_over_uniform": 7.0912, "random_sigma": 0.3,
            "random_normal": {"mean_steps": 32.6, "still_up_frac": 0.0},
            "random_uniform": {"mean_steps": 20.6, "still_up_frac": 0.0}}
AUTHORITY = {"explore_s": 1.0, "rollouts": 8, "starts": 2, "total_s": 5.0,
             "s0.36": {"action_change_per_z": 0.0069, "upright_frac": 1.0,
                       "wrist_spread_m": {"L": 0.004154, "R": 0.002209}},
             "s1": {"action_change_per_z": 0.007, "upright_frac": 0.5,
                    "wrist_spread_m": {"L": 0.05167, "R": 0.02915}}}
TRAIN_EXTRA = {"iterations": 150, "samples": 153600, "train_seconds_this_run": 199.9,
               "unstable_resets": 0}


def _stage_details() -> dict:
    """name -> (headline function, details as the stage writes them)."""
    return {
        "train_imitator": (H.imitator_headline, {
            **IMITATION, "untrained": dict(IMITATION), **TRAIN_EXTRA,
            "exploration_sigma_rad": {"max": 0.0314, "median": 0.022, "min": 0.007}}),
        "distill_prior": (H.prior_headline, {
            **IMITATION, "teacher": dict(IMITATION), "success_gap": 0.35000000000000003,
            "mpjpe_gap_mm": 28.97, "standing": STANDING, "authority": AUTHORITY,
            **TRAIN_EXTRA}),
        "train_oracle": (H.tabletop_headline, {
            **_tabletop_summary(32), "untrained": _tabletop_summary(32), **TRAIN_EXTRA}),
        "train_tabletop": (H.tabletop_headline, {
            **_tabletop_summary(), "untrained": _tabletop_summary(), "modality": "stereo",
            "image_size": 80, **TRAIN_EXTRA}),
        "train_kitchen": (H.kitchen_headline, {
            **_kitchen_splits(), "warm_start": {"train_scenes": {
                "train_objects": _kitchen_summary()}},
            "modality": "stereo", "image_size": 80, **TRAIN_EXTRA}),
        "retarget": (H.motions_headline, {
            "clips_kept": 20, "clips_read": 21, "dropped": {"too_short": 1},
            "dropped_clips": [{"clip": "a", "reason": "too_short", "detail": "0.5 s"}],
            "finger_clipped_fraction": 0.0, "formats": {"smplh": 3, "smplx": 17}, "fps": 30.0,
            "frames": 3210, "hand_clips_available": 5, "hands": {"grab": 5, "own": 15},
            "hours": 0.029722}),
        "plan_demos": (H.demos_headline, {
            "demos": 4, "lift_rate": 0.25, "success_rate": 0.0, "pregrasp_distance_m": 0.364,
            "env_steps_per_demo": 13776.0, "seconds_per_demo": 31.6, "steps": 458,
            "per_object": {"torusmedium": {"demos": 1, "lift_rate": 1.0}}}),
        "extract_pregrasps": (H.pregrasps_headline, {
            "sequences": 5, "sequences_read": 5, "objects": 5, "dropped": {},
            "dropped_sequences": [], "objects_by_split": {"test": ["spheremedium"]},
            "sequences_by_split": {"test": 1, "train": 4},
            "pregrasp_joint_distance_m": {"max": 0.015, "mean": 0.0103},
            "pregrasp_offset_frames": [12], "read_warnings": [],
            "run": {"seconds": 3.2, "objects": {}}}),
        "synth_kitchens": (H.kitchens_headline, {
            "doors": 121, "drawers": 26, "failed_configurations": [],
            "per_layout": {"kitchen_galley": 1}, "placements_found": 384, "retries": [],
            "scenes": 6, "seconds_per_scene": 10.77, "seconds_total": 36.07, "test": 1,
            "train": 5, "config": {"seed": 0, "layouts": ["kitchen_galley"]}}),
    }


@pytest.mark.parametrize("stage", sorted(_stage_details()))
def test_each_stages_rows_are_valid_and_named_as_dvc_yaml_declares(stage, tmp_path):
    fn, details = _stage_details()[stage]
    rows = fn(details)
    assert tuple(rows) == H.ROW_FILES[stage]
    written = H.write_rows(tmp_path / "m.json", rows)  # raises if a row is not valid
    assert [p.name for p in written] == [H.row_path("m.json", r).name for r in rows]
    assert sum(len(json.loads(p.read_text())) for p in written) >= 1


def test_each_row_holds_the_details_figures_under_their_column():
    d = {k: fn(v) for k, (fn, v) in _stage_details().items()}
    assert d["train_imitator"] == {
        "": {"succ": 0.4, "mpjpe": 36.1638942, "g_mpjpe": 73.9596, "acc": 1.0501,
             "vel": 5.6122, "samples": 153600},
        "untrained": {"succ": 0.4, "mpjpe": 36.1638942, "g_mpjpe": 73.9596, "acc": 1.0501,
                      "vel": 5.6122}}
    # the prior: the student's imitation, its authority at the task policy's sigma (the first)
    assert d["distill_prior"][""] == {**d["train_imitator"][""], "wrist": 0.002209,
                                      "upright": 1.0}
    # measured in the residual basis too: the basis' figures at sigma 1 (the oracle's actions)
    fn, details = _stage_details()["distill_prior"]
    details = copy.deepcopy(details)  # the module's AUTHORITY stays as it is
    details["authority"]["basis"] = {"dims": 8, "s0.36": AUTHORITY["s0.36"], "s1": {
        "upright_frac": 0.9375, "wrist_spread_m": {"L": 0.047, "R": 0.045}}}
    assert (fn(details)[""]["wrist"], fn(details)[""]["upright"]) == (0.045, 0.9375)
    assert "held" not in fn(details)[""]
    # with the latent held for the second: those figures beside, from the same action space
    details["authority"]["basis"]["held"] = {"s1": {
        "upright_frac": 0.875, "wrist_spread_m": {"L": 0.12, "R": 0.11}}}
    row = fn(details)[""]
    assert (row["held"], row["held_up"], row["wrist"]) == (0.11, 0.875, 0.045)
    details["authority"].pop("basis")
    details["authority"]["held"] = {"s0.36": {"upright_frac": 0.5,
                                              "wrist_spread_m": {"L": 0.03, "R": 0.02}}}
    assert (fn(details)[""]["held"], fn(details)[""]["held_up"]) == (0.02, 0.5)
    assert d["train_oracle"][""] == {"succ": 0.0, "pick": 0.0, "d_pre": 0.65, "d_med": 0.6512,
                                     "e_pos": None, "samples": 153600}
    assert set(d["train_oracle"]["untrained"]) == {"succ", "pick", "d_pre", "d_med", "e_pos"}
    for split in H.KITCHEN_ROWS:  # the paper's Table 2, one row per scenes x objects split
        assert d["train_kitchen"][split] == {"search": 0.4, "grasp": 0.2, "traj": 0.0,
                                             "e_pos": 180.0, "drawer": 0.2, "samples": 153600}
    assert d["retarget"] == {"": {"kept": 20}}
    assert d["extract_pregrasps"] == {"": {"kept": 5}}
    assert d["synth_kitchens"] == {"": {"kept": 6}}
    skipped = {"train_scenes": {"train_objects": _kitchen_summary(),
                                "test_objects": {"skipped": "no test pre-grasp"}},
               "samples": 10, "iterations": 1}
    rows = H.kitchen_headline(skipped)  # every declared file exists; a skipped split is empty
    assert tuple(rows) == H.KITCHEN_ROWS and rows["train_test"] == rows["test_test"] == {}
    assert rows["train_train"]["samples"] == 10


def _eval_details() -> dict:
    """task -> the details the evaluate stage writes (``evaluate_task``'s result)."""
    def model(**m):
        return {**m, "compute": dict(COMPUTE), "recording": dict(RECORDING), "seconds": 14.4}

    tabletop = {name: model(kind=kind, modality=mod, image_size=size, action_space="latent",
                            splits={"train": {"status": "ok", **_tabletop_summary()},
                                    "test": {"status": "ok", **_tabletop_summary(4)}})
                for name, kind, mod, size in [("tabletop_state", "state", "state", None),
                                              ("tabletop_stereo", "visual", "stereo", 80),
                                              ("tabletop_rgb", "visual", "rgb", 80),
                                              ("tabletop_rgbd", "visual", "rgbd", 80)]}
    per_clip = {f"clip{i}": {"frames": 150, "g_mpjpe_mm": 30.0, "mpjpe_mm": 20.0,
                             "success": True} for i in range(20)}
    return {
        "imitation": {"task": "imitation", "status": "ok", "seed": 1, "models": {
            "phc_x": model(summary=dict(IMITATION), per_clip=per_clip)}},
        "prior": {"task": "prior", "status": "ok", "seed": 1, "models": {
            "pulse_x": model(standing=STANDING)}},
        "tabletop": {"task": "tabletop", "status": "ok", "seed": 1, "models": tabletop},
        "kitchen": {"task": "kitchen", "status": "ok", "seed": 1, "models": {
            "kitchen": model(splits=_kitchen_splits())}},
        "juggling": {"task": "juggling", "status": "not run", "reason": "no evaluator"},
    }


@pytest.mark.parametrize("task", ["imitation", "prior", "tabletop", "kitchen", "juggling"])
def test_each_evaluate_task_writes_its_rows(task, tmp_path):
    details = _eval_details()[task]
    paths = H.write_eval_headline(tmp_path / f"eval_{task}.json", details)
    rows = {p.name: json.loads(p.read_text()) for p in paths}
    if task == "juggling":  # not run: one empty file
        assert rows == {"eval_juggling.json": {}}
    elif task == "tabletop":  # one row per model folder and object split
        assert set(rows) == {f"eval_tabletop_{m}_{s}.json" for m in
                             ("state", "stereo", "rgb", "rgbd") for s in ("train", "test")}
        assert rows["eval_tabletop_stereo_test.json"] == {
            "succ": 0.0, "pick": 0.0, "d_pre": 0.65, "d_med": 0.6512, "e_pos": None,
            "samples": 153600}
    elif task == "kitchen":  # the training stage's rows, from the evaluation
        assert set(rows) == {f"eval_kitchen_{r}.json" for r in H.KITCHEN_ROWS}
        train = H.kitchen_headline({**_kitchen_splits(), "samples": 153600})
        assert rows == {f"eval_kitchen_{r}.json": H.rounded(v) for r, v in train.items()}
    else:
        (row,) = rows.values()
        assert row["samples"] == 153600 and "hours" not in row
        # ``upright`` is the authority's share, in the prior's training row only: the evaluated
        # prior's standing check stays in its details
        assert "upright" not in row


def test_the_evaluate_stage_writes_headline_and_details(tmp_path):
    """The stage's own writer, with a toy task (no model to evaluate)."""
    from pdc.eval.registry import TASKS, EvalContext, EvalTask, EvaluateConfig, register
    from pdc.eval.stage import EvaluatePaths, evaluate_all
    (tmp_path / "models" / "toy").mkdir(parents=True)
    register(EvalTask("toy", lambda models: [models / "toy"],
                      lambda folder, ctx: {"succ": 0.123456, "seed": ctx.cfg.seed,
                                           "label": "x", "per_item": [1, 2]}))
    try:
        ctx = EvalContext(cfg=EvaluateConfig(tasks=("toy", "prior"), seed=3),
                          models=tmp_path / "models", train_metrics=tmp_path)
        evaluate_all(ctx, EvaluatePaths(str(tmp_path / "eval_{task}.json"), tmp_path / "rep"))
    finally:
        TASKS.pop("toy")
    assert json.loads((tmp_path / "eval_toy_toy.json").read_text()) == {"succ": 0.1235}
    details = json.loads((tmp_path / "eval_toy_details.json").read_text())
    assert details["models"]["toy"]["label"] == "x" and "seconds" in details["models"]["toy"]
    assert json.loads((tmp_path / "eval_prior.json").read_text()) == {}  # not run: no model


# -- dvc.yaml and the files in the checkout -----------------------------------------------------
def _params() -> dict:
    return yaml.safe_load((ROOT / "params.yaml").read_text())


def _entries(stage: dict, key: str, params: dict) -> list[str]:
    out = []
    for entry in stage.get(key, []):
        for path in (entry if isinstance(entry, dict) else {entry: None}):
            out.append(resolve_dvc_template(path, params))
    return out


def declared_metrics() -> list[tuple[str, str]]:
    """(stage, path) of every ``metrics`` file of dvc.yaml, templates filled."""
    params = _params()
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    return [(name, path) for name, stage in stages.items()
            for path in _entries(stage, "metrics", params)]


def _metrics_arg(stage: dict, params: dict) -> str:
    return re.search(r"--metrics (\S+)", resolve_dvc_template(stage["cmd"], params))[1]


def expected_rows(name: str, stage: dict, params: dict) -> list[str]:
    """The row files a stage writes (``pdc.eval.headline``), from its ``--metrics`` path."""
    base = _metrics_arg(stage, params)
    if name != "evaluate":
        return [str(H.row_path(base, r)) for r in H.ROW_FILES[name]]
    modality = params["train_tabletop"]["model"]["modality"]
    rows = {"imitation": [""], "prior": [""], "kitchen": list(H.KITCHEN_ROWS),
            "tabletop": [f"{m}_{s}" for m in ("state", modality) for s in H.SPLITS]}
    return [str(H.row_path(base.format(task=task), r)) for task in params["evaluate"]["tasks"]
            for r in rows[task]]


def test_dvc_yaml_declares_every_row_file_and_the_details_beside_them():
    """Each stage declares exactly the row files it writes as metrics, and its details as a
    plain output (not a metric) whose path it passes; the data stages' details are the
    ``stats.json`` of their output folder."""
    params = _params()
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    data_details = {"retarget": "data/processed/motions/stats.json",
                    "extract_pregrasps": "data/processed/pregrasps/stats.json",
                    "synth_kitchens": "data/processed/kitchens",
                    "plan_demos": "data/processed/demos/stats.json"}
    assert not [p for _, p in declared_metrics() if p.endswith("_details.json")]
    with_metrics = [name for name, stage in stages.items() if stage.get("metrics")]
    assert set(with_metrics) == {*H.ROW_FILES, "evaluate"}
    for name in with_metrics:
        stage = stages[name]
        assert _entries(stage, "metrics", params) == expected_rows(name, stage, params), name
        outs = _entries(stage, "outs", params)
        base = _metrics_arg(stage, params)
        tasks = params["evaluate"]["tasks"] if name == "evaluate" else [""]
        for task in tasks:
            details = data_details.get(name) or str(H.details_path(base.format(task=task)))
            assert details in outs, f"dvc.yaml: stage {name} does not declare {details} in outs"


@pytest.mark.parametrize("stage, path", declared_metrics(),
                         ids=[p for _, p in declared_metrics()])
def test_declared_metrics_files_in_the_checkout_are_rows(stage, path):
    file = ROOT / path
    if not file.is_file():
        pytest.skip(f"{path} not generated yet (dvc repro {stage})")
    try:
        H.check_headline(json.loads(file.read_text()), path)
    except ValueError as exc:
        pytest.fail(f"{exc}\n(a file written before the shared columns: `dvc repro {stage}` "
                    "rewrites it)", pytrace=False)


STAGE_HEADLINES = {"retarget": H.motions_headline, "extract_pregrasps": H.pregrasps_headline,
                   "synth_kitchens": H.kitchens_headline, "train_imitator": H.imitator_headline,
                   "distill_prior": H.prior_headline, "train_oracle": H.tabletop_headline,
                   "train_tabletop": H.tabletop_headline, "train_kitchen": H.kitchen_headline,
                   "plan_demos": H.demos_headline}
DATA_DETAILS = {"retarget": "data/processed/motions/stats.json",
                "plan_demos": "data/processed/demos/stats.json",
                "extract_pregrasps": "data/processed/pregrasps/stats.json",
                "synth_kitchens": "data/processed/kitchens/stats.json"}


@pytest.mark.parametrize("stage", sorted(STAGE_HEADLINES))
def test_the_checkouts_details_make_valid_rows(stage):
    """The rows each stage would write from the details in the checkout."""
    params = _params()
    spec = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"][stage]
    source = ROOT / (DATA_DETAILS.get(stage) or H.details_path(_metrics_arg(spec, params)))
    if not source.is_file():
        pytest.skip(f"{source.relative_to(ROOT)} not generated yet (dvc repro {stage})")
    rows = STAGE_HEADLINES[stage](json.loads(source.read_text()))
    for row, headline in rows.items():
        H.check_headline(headline, row)
    assert sum(map(len, rows.values())) >= 1


def _dvc() -> str:
    exe = Path(sys.executable).with_name("dvc")
    if not exe.is_file():
        pytest.skip("no dvc beside this python")
    return str(exe)


def test_the_whole_pipelines_dvc_metrics_show_fits_a_page(tmp_path):
    """Every row file dvc.yaml declares, written from details shaped as the stages write them,
    shown by ``dvc metrics show`` itself: at most ``PAGE`` characters wide and lines long."""
    params = _params()
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    details = {k: v for k, (_, v) in _stage_details().items()}
    written = {}
    for name, stage in stages.items():
        if name in STAGE_HEADLINES:
            rows = STAGE_HEADLINES[name](details[name])
            base = _metrics_arg(stage, params)
            written.update({str(H.row_path(base, r)): v for r, v in rows.items()})
    evals = _eval_details()
    evals["tabletop"]["models"] = {k: evals["tabletop"]["models"][k] for k in
                                   ("tabletop_state", "tabletop_stereo")}
    for task in params["evaluate"]["tasks"]:
        for row, v in H.eval_headline(evals[task]).items():
            written[str(H.row_path(f"metrics/eval_{task}.json", row))] = v
    declared = [p for _, p in declared_metrics()]
    assert set(written) == set(declared)
    for path, row in written.items():
        H.write_headline(tmp_path / path, row)
    subprocess.run([_dvc(), "init", "--no-scm", "-q"], cwd=tmp_path, check=True)
    out = subprocess.run([_dvc(), "metrics", "show", *declared], cwd=tmp_path, check=True,
                         capture_output=True, text=True, env={**os.environ, "COLUMNS": "1000"}
                         ).stdout
    lines = out.rstrip("\n").splitlines()
    assert len(lines) == len(declared) + 1, out
    width = max(map(len, (line.rstrip() for line in lines)))
    assert width <= PAGE["width"] and len(lines) <= PAGE["lines"], (width, len(lines), out)
