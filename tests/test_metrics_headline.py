"""Headline metrics (``pdc.eval.headline``): every DVC ``metrics`` file holds only a stage's
headline numbers, so ``dvc metrics show`` / ``dvc exp show`` / ``dvc metrics diff`` stay
readable; the details go to a plain JSON output beside it.

The checker itself; each stage's headline built from details shaped as the stages write them
(small inputs, no training); dvc.yaml's layout (each metrics file with its details output);
and every metrics file dvc.yaml declares, as it lies in the checkout (skipped until its stage
has run).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml
from conftest import resolve_dvc_template

from pdc.eval import headline as H

ROOT = Path(__file__).resolve().parents[1]


# -- the checker --------------------------------------------------------------------------------
def test_a_good_headline_passes_and_is_counted():
    good = {"success_rate": 0.5, "mpjpe_mm": 31.2, "epos_mm": None, "samples": 1024,
            "untrained": {"success_rate": 0.1, "mpjpe_mm": 50.0}}
    assert H.check_headline(good, "m.json") is good
    assert H.count_numbers(good) == 6
    assert H.check_headline({}, "m.json") == {}


def test_too_many_numbers_fail_naming_the_file():
    big = {f"m{i}": float(i) for i in range(H.MAX_NUMBERS + 1)}
    with pytest.raises(ValueError, match=r"metrics/x\.json: the file holds 21 headline numbers"):
        H.check_headline(big, "metrics/x.json")
    H.check_headline({f"m{i}": 1 for i in range(H.MAX_NUMBERS)}, "metrics/x.json")  # at the limit
    nested = {"a": {f"m{i}": 1 for i in range(12)}, "b": {f"m{i}": 1 for i in range(12)}}
    with pytest.raises(ValueError, match="24 headline numbers"):
        H.check_headline(nested, "metrics/x.json")


def test_per_model_files_hold_the_limit_per_model():
    block = {f"m{i}": 1.0 for i in range(15)}
    H.check_headline({"tabletop_state": block, "tabletop_rgb": block}, "e.json", per_model=True)
    with pytest.raises(ValueError, match="model 'tabletop_rgb' holds 21"):
        H.check_headline({"tabletop_state": block, "tabletop_rgb": {**block, **{
            f"n{i}": 1.0 for i in range(6)}}}, "e.json", per_model=True)
    with pytest.raises(ValueError, match="should be a model's block"):
        H.check_headline({"score": 1.0}, "e.json", per_model=True)


@pytest.mark.parametrize("bad, key", [
    ({"success_rate": 0.5, "modality": "stereo"}, "modality"),            # a string
    ({"episodes": [1, 2]}, "episodes"),                                   # a list
    ({"untrained": {"frame_size": [536, 160]}}, "untrained.frame_size"),  # nested list
    ({"success": True}, "success"),                                       # a boolean
    ({"per_clip": {"clip": {"video": "reports/videos/x.mp4"}}}, "per_clip.clip.video"),
])
def test_strings_lists_and_booleans_fail_naming_the_key(bad, key):
    with pytest.raises(ValueError, match=re.escape(f"m.json: headline metrics key '{key}'")):
        H.check_headline(bad, "m.json")


@pytest.mark.parametrize("key", ["train_seconds_this_run", "seconds", "hours", "steps_per_s",
                                 "seconds_per_scene", "collect_s", "wall_time", "update_time",
                                 "duration", "fps"])
def test_a_key_that_looks_like_a_timing_fails(key):
    with pytest.raises(ValueError, match=f"key '(compute\\.)?{key}' names a timing"):
        H.check_headline({"compute": {key: 1.0}} if key == "hours" else {key: 1.0}, "m.json")


def test_a_seed_fails_and_result_words_pass():
    with pytest.raises(ValueError, match="key 'seed' names a seed"):
        H.check_headline({"seed": 1}, "m.json")
    # words that merely contain timing letters are results
    H.check_headline({"samples": 1, "mean_steps": 2.0, "succ_search": 0.1, "e_pos_mm": 1.0,
                      "min_pregrasp_distance_m": 0.3, "still_up_frac": 1.0, "drawers": 3,
                      "success_rate": 0.2, "acc_mm_per_frame2": 1.0}, "m.json")


def test_write_headline_checks_rounds_and_writes(tmp_path):
    path = H.write_headline(tmp_path / "m.json", {"mpjpe_mm": 36.163894233292986,
                                                  "success_gap": 0.35000000000000003,
                                                  "samples": 153600, "epos_mm": None})
    assert json.loads(path.read_text()) == {"mpjpe_mm": 36.16, "success_gap": 0.35,
                                            "samples": 153600, "epos_mm": None}
    with pytest.raises(ValueError, match="names a timing"):
        H.write_headline(tmp_path / "bad.json", {"train_seconds_this_run": 3.0})
    assert not (tmp_path / "bad.json").exists()
    import numpy as np  # numpy scalars are written as JSON numbers, NaN as null
    path = H.write_headline(tmp_path / "np.json", {"samples": np.int64(7),
                                                   "epos_mm": np.float64("nan"),
                                                   "success_rate": np.float32(0.25)})
    assert json.loads(path.read_text()) == {"samples": 7, "epos_mm": None, "success_rate": 0.25}


def test_details_paths_lie_beside_the_metrics():
    assert H.details_path("metrics/phc_x.json") == Path("metrics/phc_x_details.json")
    assert H.details_path(Path("models/phc_x_cpu/metrics.json")) == \
        Path("models/phc_x_cpu/metrics_details.json")
    assert H.details_pattern("metrics/eval_{task}.json") == "metrics/eval_{task}_details.json"


# -- each stage's headline, from details as the stages write them -------------------------------
IMITATION = {"success_rate": 0.4, "mpjpe_mm": 36.1638942, "g_mpjpe_mm": 73.9596,
             "acc_mm_per_frame2": 1.0501, "vel_mm_per_frame": 5.6122, "clips": 20}


def _tabletop_summary(episodes: int = 16) -> dict:
    return {"episodes": episodes, "episodes_both": 0, "episodes_left": 12, "episodes_right": 4,
            "epos_mm": None, "min_pregrasp_distance_m": 0.56, "pick_rate": 0.0,
            "pregrasp_distance_m": 0.65, "success_both": None, "success_left": 0.0,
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
            "mpjpe_gap_mm": 28.97, "standing": STANDING, **TRAIN_EXTRA}),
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
def test_each_stages_headline_is_valid_and_keeps_the_details_meaning(stage, tmp_path):
    fn, details = _stage_details()[stage]
    headline = fn(details)
    H.write_headline(tmp_path / "m.json", headline)  # raises if it is not a valid headline
    written = json.loads((tmp_path / "m.json").read_text())
    assert 3 <= H.count_numbers(written) <= H.MAX_NUMBERS

    def same(h, d, where=""):  # every headline number is the details' number of that key
        for k, v in h.items():
            if isinstance(v, dict):
                same(v, d[k], f"{where}{k}.")
            elif k == "succ_drawer" and k not in d:  # a kitchen split's, from its first summary
                assert v == d["train_objects"][k], where
            else:
                assert v == d[k], where + k
    same(headline, details)


def test_the_training_headlines_hold_the_papers_metrics_and_the_untrained_ones():
    d = _stage_details()
    im = d["train_imitator"][0](d["train_imitator"][1])
    assert set(im) == {*H.IMITATION, "untrained", "samples", "iterations"}
    assert set(im["untrained"]) == set(H.IMITATION)
    tab = d["train_tabletop"][0](d["train_tabletop"][1])
    assert {"success_rate", "epos_mm", "samples"} <= set(tab) and "modality" not in tab
    assert "train_seconds_this_run" not in tab and "per_object" not in tab
    kit = d["train_kitchen"][0](d["train_kitchen"][1])
    for scenes in ("train_scenes", "test_scenes"):
        assert set(kit[scenes]) == {"train_objects", "test_objects", "succ_drawer"}
        for objects in ("train_objects", "test_objects"):
            assert set(kit[scenes][objects]) == set(H.KITCHEN)
    assert H.count_numbers(kit) == H.MAX_NUMBERS  # the paper's Table 2 and the compute
    skipped = {"train_scenes": {"train_objects": _kitchen_summary(),
                                "test_objects": {"skipped": "no test pre-grasp"}},
               "samples": 10, "iterations": 1}
    assert set(H.kitchen_headline(skipped)["train_scenes"]) == {"train_objects", "succ_drawer"}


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
def test_each_evaluate_headline_is_valid(task, tmp_path):
    details = _eval_details()[task]
    path = H.write_eval_headline(tmp_path / f"eval_{task}.json", details)
    written = json.loads(path.read_text())
    H.check_headline(written, path, per_model=H.eval_per_model(task))
    if task == "juggling":
        assert written == {}
    elif task == "tabletop":  # one block per model folder: Succ and E_pos per split, samples
        assert set(written) == set(details["models"])
        assert written["tabletop_stereo"] == {"train": {"success_rate": 0.0, "epos_mm": None},
                                              "test": {"success_rate": 0.0, "epos_mm": None},
                                              "samples": 153600}
    else:  # one model: its headline under the training stage's keys, not nested by name
        m = next(iter(details["models"].values()))
        assert written["samples"] == m["compute"]["samples"]
        assert "hours" not in json.dumps(written) and "seed" not in json.dumps(written)
    if task == "kitchen":
        train = H.kitchen_headline({**_kitchen_splits(), "samples": 1, "iterations": 1})
        assert {k: v for k, v in written.items() if k != "samples"} == \
            H.rounded({k: v for k, v in train.items() if k not in ("samples", "iterations")})


def test_the_evaluate_stage_writes_headline_and_details(tmp_path):
    """The stage's own writer, with a toy task (no model to evaluate)."""
    from pdc.eval.registry import TASKS, EvalContext, EvalTask, EvaluateConfig, register
    from pdc.eval.stage import EvaluatePaths, evaluate_all
    (tmp_path / "models" / "toy").mkdir(parents=True)
    register(EvalTask("toy", lambda models: [models / "toy"],
                      lambda folder, ctx: {"score": 0.123456, "seed": ctx.cfg.seed,
                                           "label": "x", "per_item": [1, 2]}))
    try:
        ctx = EvalContext(cfg=EvaluateConfig(tasks=("toy", "prior"), seed=3),
                          models=tmp_path / "models", train_metrics=tmp_path)
        evaluate_all(ctx, EvaluatePaths(str(tmp_path / "eval_{task}.json"), tmp_path / "rep"))
    finally:
        TASKS.pop("toy")
    assert json.loads((tmp_path / "eval_toy.json").read_text()) == {"toy": {"score": 0.1235}}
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


def test_every_metrics_file_has_its_details_output_beside_it():
    """Each stage declares its details as a plain output (not a metric) and passes its path;
    the data stages' details are the ``stats.json`` of their output folder."""
    params = _params()
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    data_details = {"retarget": "data/processed/motions/stats.json",
                    "extract_pregrasps": "data/processed/pregrasps/stats.json",
                    "synth_kitchens": "data/processed/kitchens"}
    assert len(declared_metrics()) >= 12
    assert not [p for _, p in declared_metrics() if p.endswith("_details.json")]
    for name, path in declared_metrics():
        stage = stages[name]
        outs = _entries(stage, "outs", params)
        assert path.startswith("metrics/"), (name, path)
        details = data_details.get(name) or str(H.details_path(path))
        assert details in outs, f"dvc.yaml: stage {name} does not declare {details} in outs"
        if name not in data_details:
            assert details.removeprefix("metrics/") in resolve_dvc_template(stage["cmd"], params).replace(
                "{task}", re.search(r"eval_(\w+)", path)[1] if name == "evaluate" else ""), name


@pytest.mark.parametrize("stage, path", declared_metrics(),
                         ids=[p for _, p in declared_metrics()])
def test_declared_metrics_files_in_the_checkout_are_headlines(stage, path):
    file = ROOT / path
    if not file.is_file():
        pytest.skip(f"{path} not generated yet (dvc repro {stage})")
    per_model = stage == "evaluate" and H.eval_per_model(Path(path).stem.removeprefix("eval_"))
    try:
        H.check_headline(json.loads(file.read_text()), path, per_model=per_model)
    except ValueError as exc:
        pytest.fail(f"{exc}\n(a file written before the headline split holds every figure: "
                    f"`dvc repro {stage}` rewrites it as headline + details)", pytrace=False)


STAGE_HEADLINES = {"retarget": H.motions_headline, "extract_pregrasps": H.pregrasps_headline,
                   "synth_kitchens": H.kitchens_headline, "train_imitator": H.imitator_headline,
                   "distill_prior": H.prior_headline, "train_oracle": H.tabletop_headline,
                   "train_tabletop": H.tabletop_headline, "train_kitchen": H.kitchen_headline}
DATA_DETAILS = {"retarget": "data/processed/motions/stats.json",
                "extract_pregrasps": "data/processed/pregrasps/stats.json",
                "synth_kitchens": "data/processed/kitchens/stats.json"}


@pytest.mark.parametrize("stage, path", declared_metrics(),
                         ids=[p for _, p in declared_metrics()])
def test_the_checkouts_results_make_valid_headlines(stage, path):
    """The headline each stage would write from the results in the checkout: its details file,
    or a metrics file written before the headline split (which holds every figure)."""
    source = ROOT / (DATA_DETAILS.get(stage) or H.details_path(path))
    if not source.is_file():
        legacy = ROOT / path
        if not legacy.is_file():
            pytest.skip(f"neither {source.relative_to(ROOT)} nor {path} exists yet")
        try:
            H.check_headline(json.loads(legacy.read_text()), path,
                             per_model=stage == "evaluate" and H.eval_per_model(
                                 Path(path).stem.removeprefix("eval_")))
            pytest.skip(f"{path} is a headline already and its details are missing")
        except ValueError:
            source = legacy  # the pre-split format: the details
    details = json.loads(source.read_text())
    if stage == "evaluate":
        headline = H.eval_headline(details)
        assert headline or details.get("status") != "ok", path
        H.check_headline(headline, path, per_model=H.eval_per_model(details["task"]))
    else:
        headline = STAGE_HEADLINES[stage](details)
        assert H.count_numbers(H.check_headline(headline, path)) >= 3, path
