"""Evaluation: MCAP logs read back (channels, schemas, counts), MP4 videos (frames, size), a
recorded tabletop episode on the mini inputs of test_tabletop, the report with missing kitchen
metrics, training compute, the params section, and `python -m pdc play`'s errors."""

from __future__ import annotations

import base64
import json
import os
import re
import subprocess
import sys

import cv2
import numpy as np
import pytest
from conftest import REPO
from test_objects import stage  # noqa: F401  (the shared extract_pregrasps run)
from test_tabletop import _env, inputs  # noqa: F401  (the mini tabletop inputs)

from pdc.config import from_dict, load_params
from pdc.eval.mcap_log import McapLogger, iter_messages, read_mcap
from pdc.eval.registry import EvalContext, EvaluateConfig
from pdc.eval.report import render_report
from pdc.eval.stage import evaluate_task, training_compute
from pdc.eval.video import Mp4Writer, side_by_side, video_info

os.environ.setdefault("MUJOCO_GL", "egl")


def test_mcap_log_reads_back_with_foxglove_schemas(tmp_path):
    path = tmp_path / "log.mcap"
    rgb = np.zeros((8, 12, 3), np.uint8)
    rgb[:, :6] = (255, 0, 0)
    with McapLogger(path, {"model": "m"}) as log:
        for step in range(3):
            t = step / 30
            log.image("/agent_view", t, rgb, "head_cam")
            log.poses(t, {"object": (np.array([1.0, 2.0, 3.0]), np.array([0.5, 0.5, 0.5, -0.5])),
                          "goal": (np.zeros(3), np.array([1.0, 0, 0, 0]))})
            log.joints(t, ["a", "b"], [0.1, 0.2], [0.0, 1.0])
            log.commands(t, 0, step, {"left": 1, "right": 0})
            log.reward(t + 1 / 30, 0, step, 0.5, {"approach": 0.25, "look_at": 0.25})
        log.episode_end(0.1, 0, 3, {"success": False, "epos_mm": float("nan")})
    info = read_mcap(path)
    ch = info["channels"]
    assert ch["/agent_view"]["schema"] == "foxglove.CompressedImage"
    assert ch["/tf"]["schema"] == "foxglove.FrameTransforms"
    assert ch["/pose/object"]["schema"] == "foxglove.PoseInFrame"
    assert ch["/joint_states"]["schema"] == "pdc.JointStates"
    assert {c["schema_encoding"] for c in ch.values()} == {"jsonschema"}
    assert {c["message_encoding"] for c in ch.values()} == {"json"}
    counts = {topic: c["messages"] for topic, c in ch.items()}
    assert counts == {"/agent_view": 3, "/tf": 3, "/pose/object": 3, "/pose/goal": 3,
                      "/joint_states": 3, "/commands": 3, "/reward": 3, "/episode": 1}
    assert info["metadata"]["pdc"]["model"] == "m"
    msgs = list(iter_messages(path))
    image = next(m for t, m in msgs if t == "/agent_view")
    decoded = cv2.imdecode(np.frombuffer(base64.b64decode(image["data"]), np.uint8),
                           cv2.IMREAD_COLOR)
    assert image["format"] == "jpeg" and decoded.shape == (8, 12, 3)
    assert decoded[4, 2, 2] > 200 and decoded[4, 2, 0] < 60  # red (BGR) on the left: RGB kept
    tf = next(m for t, m in msgs if t == "/tf")["transforms"][0]
    assert tf["child_frame_id"] == "object" and tf["parent_frame_id"] == "world"
    assert tf["rotation"] == {"x": 0.5, "y": 0.5, "z": -0.5, "w": 0.5}  # (w,x,y,z) -> x,y,z,w
    reward = next(m for t, m in msgs if t == "/reward")
    assert reward["terms"] == {"approach": 0.25, "look_at": 0.25}
    assert reward["timestamp"] == {"sec": 0, "nsec": 33333333}
    assert next(m for t, m in msgs if t == "/episode")["epos_mm"] is None


def test_mp4_has_the_frames_and_size(tmp_path):
    stereo = np.full((2, 16, 16, 3), 200, np.uint8)
    third = np.zeros((48, 64, 3), np.uint8)
    frame = side_by_side(stereo, third, gap=4)
    assert frame.shape == (48, 96 + 4 + 64, 3)  # the pair scaled 3x to 48 px
    with Mp4Writer(tmp_path / "v.mp4", 30) as video:
        for _ in range(7):
            video.write(frame)
    info = video_info(tmp_path / "v.mp4")
    assert (info["frames"], info["width"], info["height"]) == (7, 164, 48)


def test_a_recorded_tabletop_episode_matches_its_video_and_log(inputs, tmp_path):  # noqa: F811
    from pdc.eval.record import RecordConfig, Recording, record_episodes
    from pdc.eval.tabletop_recording import TabletopView
    from pdc.rl.config import MLPConfig
    from pdc.train.oracle import TrainOracleConfig, deterministic, make_policy
    env = _env(inputs, n=1, contact_start_s=0.2, carry_s=0.2, release_s=0.2)
    policy = make_policy(TrainOracleConfig(model=MLPConfig(actor_hidden=(16,),
                                                           critic_hidden=(16,))),
                         env.obs_dim, env.act_dim)
    rec = Recording(env, deterministic(policy), TabletopView(env, "stereo", 16), 1 / env.sim.dt,
                    name="tiny")
    line = record_episodes(rec, RecordConfig(episodes=2, seed=3, height=48),
                           tmp_path / "tiny.mp4", tmp_path / "tiny.mcap")
    env.close()
    env.sim.close()
    steps = line["steps"]
    assert line["episodes"] == 2 and 2 <= steps <= 2 * env.episode_steps
    assert line["frame_size"] == [32 * 3 + 4 + 64, 48]  # stereo 2 x 16 px at 48 px, gap, 64 px
    info = video_info(tmp_path / "tiny.mp4")
    assert (info["frames"], info["width"], info["height"]) == (steps, 164, 48)
    log = read_mcap(tmp_path / "tiny.mcap")["channels"]
    for topic in ("/agent_view", "/third_person", "/tf", "/joint_states", "/commands", "/reward",
                  "/pose/object", "/pose/goal", "/pose/pelvis", "/pose/wrist_L"):
        assert log[topic]["messages"] == steps, topic
    assert log["/episode"]["messages"] == 2
    msgs = list(iter_messages(tmp_path / "tiny.mcap", ["/joint_states", "/commands"]))
    joints = next(m for t, m in msgs if t == "/joint_states")
    assert len(joints["name"]) == len(joints["position"]) == 153
    cmd = next(m for t, m in msgs if t == "/commands")
    assert cmd["phase"] == "reach" and cmd["t"] == 0 and cmd["contact_start"] == 6


def _tabletop_eval() -> dict:
    split = {"status": "ok", "episodes": 4, "success_rate": 0.25, "epos_mm": 120.0,
             "success_left": 0.5, "episodes_left": 2, "success_right": 0.0, "episodes_right": 2,
             "success_both": None, "episodes_both": 0,
             "per_object": {"cubesmall": {"episodes": 4, "success_rate": 0.25, "epos_mm": 120.0}}}
    return {"task": "tabletop", "status": "ok", "seed": 1, "models": {
        "tabletop_stereo": {"kind": "visual", "modality": "stereo", "image_size": 80,
                            "splits": {"train": split,
                                       "test": {"status": "not run", "reason": "no test"}},
                            "compute": {"samples": 6144, "hours": 0.05},
                            "recording": {"episodes": 1, "steps": 75, "success_rate": 0.0,
                                          "video": "reports/videos/tabletop_stereo.mp4",
                                          "mcap": "reports/logs/tabletop_stereo.mcap"}}}}


def test_report_renders_with_missing_kitchen_metrics():
    figures = {"tabletop/stereo/train/succ": {"key": "tabletop/stereo/train/succ", "value": 96.4,
                                              "unit": "%", "what": "x", "source": "somewhere",
                                              "checked_against_paper": False}}
    text = render_report({"tabletop": _tabletop_eval(), "kitchen": None, "imitation": None,
                          "prior": {"task": "prior", "status": "not run", "reason": "no model"}},
                         figures)
    assert "| PDC stereo | stereo 80 px | 25.0 (4) | 96.4 † | 120 | n/a | not run |" in text
    kitchen = text[text.index("## Kitchens"):text.index("## Motion imitation")]
    assert "not run: metrics/eval_kitchen_details.json does not exist" in kitchen
    assert "| kitchen | test | test | not run |" in kitchen
    assert "not run: no model" in text
    assert "| PDC stereo | train | cubesmall | 4 | 25.0 | n/a | 120 |" in text
    assert "`tabletop/stereo/train/succ` = 96.4 %" in text and "somewhere" in text


def test_report_reads_the_kitchen_evaluators_nested_splits():
    summary = {"episodes": 6, "episodes_object": 4, "succ_search": 0.75, "succ_grasp": 0.5,
               "succ_traj": 0.25, "e_pos_mm": 210.0, "episodes_drawer": 2,
               "drawer_succ_search": 1.0, "succ_drawer": 0.5,
               "per_object": {"mug": {"episodes": 4, "succ_traj": 0.25}}}
    ev = {"task": "kitchen", "status": "ok", "seed": 1, "models": {"kitchen": {
        "splits": {"train_scenes": {"train_objects": summary,
                                    "test_objects": {"skipped": "no test pre-grasp"}}},
        "compute": {"samples": 100, "hours": 0.01}}}}
    text = render_report({"kitchen": ev}, {})
    assert "| kitchen | train | train | 4 | 75.0 | n/a | 50.0 | n/a | 25.0 | n/a | 210 | n/a |" \
        in text
    assert "| kitchen | train | test | not run |" in text
    assert "| kitchen | train | 2 | 100.0 | n/a | 50.0 | n/a |" in text  # drawers
    assert "| kitchen | train | train | mug | 4 | 25.0 | n/a |" in text


PAPER_RESULTS = REPO.parent / "shared" / "paper" / "results.md"
TABLE1_METHODS = {"Omnigrasp (state oracle)": "state", "PDC-RGB": "rgb", "PDC-RGBD": "rgbd",
                  "PDC-stereo": "stereo"}


def _md_tables(text: str) -> list[tuple[list[str], list[list[str]]]]:
    """Every markdown table of ``text``: (header cells, body rows of cells)."""
    tables, block = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            block.append([c.strip() for c in line.strip().strip("|").split("|")])
        elif block:
            rows = [r for r in block[1:] if not set("".join(r)) <= set("-: ")]
            tables.append((block[0], rows))
            block = []
    return tables


IMITATION_KEYS = {"Succ %": "succ", "E_g-mpjpe mm": "g_mpjpe_mm", "E_mpjpe mm": "mpjpe_mm",
                  "E_acc": "acc_mm_per_frame2", "E_vel": "vel_mm_per_frame"}


def _published() -> dict[str, set[float]]:
    """The paper's figures in ../shared/paper/results.md, under the report's keys: its tables,
    and the compute of its setup facts (hours from days)."""
    if not PAPER_RESULTS.is_file():
        pytest.skip(f"{PAPER_RESULTS} absent (../shared is not beside the checkout): nothing "
                    "to check the report's paper columns against")
    out: dict[str, set[float]] = {}

    def put(key, value):
        out.setdefault(key, set()).add(float(value))

    text = PAPER_RESULTS.read_text()
    for header, rows in _md_tables(text):
        if header[:2] == ["method", "vision"]:  # Table 1, tabletop: by objects, then by hand
            for r in rows:
                for j in range(2, len(header), 2):
                    h = header[j]
                    split = h.split()[0] if h.endswith(" Succ") else split
                    base = (f"tabletop/{TABLE1_METHODS[r[0]]}/{split}"
                            + ("" if h.endswith(" Succ") else f"/{h}"))
                    assert header[j + 1] == "E_pos", header
                    put(f"{base}/succ", r[j])
                    put(f"{base}/e_pos_mm", r[j + 1])
        elif header[0] == "split":  # Table 2, kitchen objects
            for r in rows:
                objects, scenes = re.fullmatch(r"GRAB-(\w+) objects, (\w+) scenes", r[0]).groups()
                for name, v in zip(header[1:], r[1:]):
                    put(f"kitchen/{scenes}_scenes/{objects}_objects/"
                        f"{'e_pos_mm' if name == 'E_pos' else name.lower()}", v)
        elif header[0] == "drawers":  # Table 2, drawers
            for r in rows:
                for name, v in zip(header[1:], r[1:]):
                    put(f"kitchen/drawers/{r[0].split()[0]}_scenes/{name.lower()}", v)
        elif header[:2] == ["method", "Succ %"]:  # imitation on AMASS, IsaacLab and IsaacGym
            for r in rows:
                model, sim = (x.strip() for x in r[0].split(","))
                prefix = {"IsaacLab": "", "IsaacGym": "isaacgym/"}[sim]
                for name, v in zip(header[1:], r[1:]):
                    put(f"imitation/{model.lower().replace('-', '_')}/{prefix}"
                        f"{IMITATION_KEYS[name]}", v)
        elif header == ["object", "tabletop", "kitchen"]:  # per object, PDC-stereo
            for r in rows:
                name = r[0].removesuffix(" (test)")
                put(f"tabletop/stereo/object/{name}/succ", r[1])
                put(f"kitchen/object/{name}/succ", r[2])
    days = re.search(r"tabletop about (\d+) days, kitchen\s+fine-tuning about (\d+) more days; "
                     r"about (\S+) samples in all", text)
    put("tabletop/stereo/compute/hours", 24 * int(days[1]))
    put("kitchen/compute/hours", 24 * int(days[2]))
    put("compute/all/hours", 24 * (int(days[1]) + int(days[2])))
    put("compute/all/samples", days[3])
    # 4 methods x (2 splits + 3 training and 2 test hands) x (Succ, E_pos); 3 x 4 kitchen; 2 x 2
    # drawers; 2 models x 2 simulators x 5 imitation metrics; 30 objects x (tabletop, kitchen);
    # 4 compute figures: a change of results.md's layout must not pass unnoticed
    assert len(out) == 56 + 12 + 4 + 20 + 60 + 4, sorted(out)
    assert all(len(v) == 1 for v in out.values()), {k: v for k, v in out.items() if len(v) > 1}
    assert out["tabletop/stereo/train/succ"] == {96.4} and out["imitation/phc_x/succ"] == {99.9}
    assert out["tabletop/stereo/train/left/e_pos_mm"] == {79.2}
    assert out["tabletop/stereo/compute/hours"] == {120.0}
    return out


def _full_evals(objects: dict[str, list[str]]) -> dict:
    """Metrics with every cell the report can fill: the four tabletop inputs, every kitchen
    split, PHC-X; per-object rows for ``objects`` (split -> names)."""
    def tabletop(split):
        return {"status": "ok", "episodes": 4, "success_rate": 0.5, "epos_mm": 100.0,
                "per_object": {o: {"episodes": 1, "success_rate": 0.5, "epos_mm": 100.0}
                               for o in objects[split]}}

    compute = {"samples": 1000, "hours": 1.0}
    models = {"tabletop_state": {"kind": "state"}}
    models.update({f"tabletop_{m}": {"kind": "visual", "modality": m, "image_size": 80}
                   for m in ("rgb", "rgbd", "stereo")})
    for m in models.values():
        m.update(splits={s: tabletop(s) for s in ("train", "test")}, compute=compute)
    kitchen = {f"{s}_scenes": {f"{o}_objects": {
        "episodes": 4, "episodes_object": 2, "succ_search": 0.5, "succ_grasp": 0.5,
        "succ_traj": 0.5, "e_pos_mm": 100.0, "episodes_drawer": 2, "drawer_succ_search": 0.5,
        "succ_drawer": 0.5, "per_object": {n: {"episodes": 1, "succ_traj": 0.5}
                                           for n in objects[o]}}
        for o in ("train", "test")} for s in ("train", "test")}
    imitation = {"summary": {"clips": 1, "success_rate": 1.0, "mpjpe_mm": 30.0,
                             "g_mpjpe_mm": 30.0, "acc_mm_per_frame2": 1.0,
                             "vel_mm_per_frame": 1.0}, "per_clip": {}, "compute": compute}
    standing = {"episodes": 1, "num_steps": 9, **{k: {"mean_steps": 9.0} for k in (
        "prior", "random_uniform", "random_normal", "hold_mean_pose")}}
    prior = {**imitation, "standing": standing}
    return {"tabletop": {"task": "tabletop", "status": "ok", "models": models},
            "kitchen": {"task": "kitchen", "status": "ok", "models": {"kitchen": {
                "splits": kitchen, "compute": compute, "warm_start": "stereo"}}},
            "imitation": {"task": "imitation", "status": "ok", "models": {"phc_x": imitation}},
            "prior": {"task": "prior", "status": "ok", "models": {"pulse_x": prior}}}


def _report_paper_cells(text: str) -> dict[str, str]:
    """key -> the text of each ``paper`` cell of the report, the key read from the table's
    own row and column labels (not from the report's code)."""
    def metric(h):
        return h.lower().removesuffix(" %").replace(" ", "_")

    imitation = {"succ": "succ", "e_g-mpjpe_mm": "g_mpjpe_mm", "e_mpjpe_mm": "mpjpe_mm",
                 "e_acc_mm/f²": "acc_mm_per_frame2", "e_vel_mm/f": "vel_mm_per_frame",
                 "samples": "compute/samples"}
    cells = {}
    for header, rows in _md_tables(text):
        if "paper" not in header:
            continue
        for r in rows:
            split = None
            for j, h in enumerate(header):
                split = h.split()[0] if h.endswith("objects: Succ %") else split
                if h != "paper":
                    continue
                m = metric(header[j - 1])
                mod = r[0][4:] if r[0].startswith("PDC ") else "state"
                if header[:2] == ["policy", "input"]:  # tabletop, Table 1
                    key = (f"tabletop/{mod}/compute/{m}" if m in ("samples", "hours") else
                           f"tabletop/{mod}/{split}/{'succ' if 'succ' in m else m}")
                elif header[:3] == ["policy", "objects", "left: Succ %"]:  # by hand
                    hand, what = m.split(":_")
                    key = f"tabletop/{mod}/{r[1]}/{hand}/{'succ' if 'succ' in what else what}"
                elif header[:4] == ["policy", "objects", "object", "episodes"]:
                    key = f"tabletop/{mod}/object/{r[2]}/succ"
                elif header[:4] == ["policy", "scenes", "objects", "episodes"]:
                    key = (f"kitchen/compute/{m}" if m in ("samples", "hours") else
                           f"kitchen/{r[1]}_scenes/{r[2]}_objects/{m}")
                elif header[:2] == ["policy", "training"]:  # compute in all
                    key = f"compute/all/{m}"
                elif header[:3] == ["policy", "scenes", "episodes"]:
                    key = f"kitchen/drawers/{r[1]}_scenes/{m}"
                elif header[:4] == ["policy", "scenes", "objects", "object"]:
                    key = f"kitchen/object/{r[3]}/succ"
                elif header[:2] == ["model", "paper's simulator"]:
                    prefix = {"IsaacLab": "", "IsaacGym": "isaacgym/"}[r[1]]
                    key = (f"imitation/{r[0]}/compute/samples" if m == "samples" else
                           f"imitation/{r[0]}/{prefix}{imitation[m]}")
                else:
                    raise AssertionError(f"a paper column in an unknown table: {header}")
                assert cells.get(key, r[j]) == r[j], (key, cells[key], r[j])  # one figure a key
                cells[key] = r[j]
    return cells


def _paper_cells() -> tuple[dict[str, set[float]], dict[str, str]]:
    published = _published()
    objects = {"train": [], "test": []}
    for line in PAPER_RESULTS.read_text().splitlines():
        if line.startswith("| ") and line.count("|") == 4 and line.split("|")[1].strip() \
                not in ("object", "split", "drawers", "train scenes", "test scenes"):
            name = line.split("|")[1].strip()
            objects["test" if name.endswith("(test)") else "train"].append(
                name.removesuffix(" (test)"))
    assert (len(objects["train"]), len(objects["test"])) == (25, 5), objects
    return published, _report_paper_cells(render_report(_full_evals(objects)))


def test_paper_figures_name_their_sources():
    """Every record names its source; each read from results.md names the line, and the text
    it was read from is on that line (a table cell is the figure itself)."""
    from pdc.eval.report import load_paper_figures
    figures = load_paper_figures()
    assert figures
    lines = PAPER_RESULTS.read_text().splitlines() if PAPER_RESULTS.is_file() else None
    for key, f in figures.items():
        assert f["source"] and isinstance(f["value"], (int, float)) and f["unit"], key
        assert isinstance(f["checked_against_paper"], bool), key
        if lines is not None and "results.md" in f["source"]:
            assert f"line {f['line']}" in f["source"], key
            assert f["published"] in lines[f["line"] - 1], (key, f["published"], f["line"])
            if f["unit"] in ("%", "mm") or f["unit"].startswith("mm/"):  # a table cell
                assert f["published"] in _md_tables(lines[f["line"] - 1])[0][0], key
                assert float(f["published"]) == f["value"], key


def test_the_reports_paper_columns_agree_with_the_papers_tables():
    """Every paper cell of the report that shows a figure shows the paper's, as
    ../shared/paper/results.md gives it, in the row and column the paper gives it for; a
    figure the paper's tables do not hold is marked † (not checked). The report has a paper
    cell for every figure of the paper's tables."""
    published, cells = _paper_cells()
    assert not set(published) - set(cells), set(published) - set(cells)
    compared = 0
    for key, cell in cells.items():
        if cell == "n/a":
            continue
        value = float(cell.removesuffix(" †").replace(",", ""))
        if key in published:
            assert value in published[key], (key, cell, published[key])
            compared += 1
        else:
            assert cell.endswith(" †"), (key, cell)
    assert compared


def test_the_reports_paper_columns_show_every_published_figure():
    """Of the 156 figures results.md gives, every one shows in the report (none n/a), and every
    figure of pdc/eval/paper_figures.json is shown; the tabletop's hours are results.md's
    days (about 5 = 120 h, the kitchen fine-tuning 5 more)."""
    from pdc.eval.report import load_paper_figures
    published, cells = _paper_cells()
    missing = sorted(k for k in published if cells.get(k, "n/a") == "n/a")
    days = re.search(r"tabletop about (\d+) days", PAPER_RESULTS.read_text())
    hours = cells["tabletop/stereo/compute/hours"]
    assert not missing, missing
    assert hours.removesuffix(" †") == f"{24 * int(days[1]):g}", hours
    assert not set(load_paper_figures()) - set(cells), set(load_paper_figures()) - set(cells)


def test_the_report_shows_every_paper_figure_when_nothing_ran():
    """No metrics at all: each table still has the paper's rows (Table 1's four inputs, both
    imitators, the paper's objects), every figure beside ``not run``; our compute columns stay
    beside the paper's."""
    published = _published()
    text = render_report({})
    cells = _report_paper_cells(text)
    missing = sorted(k for k in published if cells.get(k, "n/a") == "n/a")
    assert not missing, missing
    assert "| PDC stereo | not run | not run | 96.4 | not run | 51.9 |" in text
    assert "| PDC stereo | test | binoculars | not run | not run | 65.5 | not run |" in text
    assert "| pulse_x | IsaacLab | not run | not run | 99.6 | not run | 29.1 |" in text
    assert "| kitchen | tabletop_<warm start> + kitchen | not run | 5.0e+09 | not run | 240 |" \
        in text


def test_the_report_sums_the_compute_in_all():
    """The kitchen's training in all: its tabletop warm start's samples and hours plus its own,
    beside the paper's 5e9 samples and 240 h; PULSE-X's imitation from the prior's metrics."""
    evals = _full_evals({"train": [], "test": []})
    evals["prior"]["models"]["pulse_x"]["summary"] = {
        "clips": 2, "success_rate": 0.5, "mpjpe_mm": 40.0, "g_mpjpe_mm": 50.0,
        "acc_mm_per_frame2": 1.5, "vel_mm_per_frame": 2.5}
    text = render_report(evals)
    assert "| kitchen | tabletop_stereo + kitchen | 2,000 | 5.0e+09 | 2.0 | 240 |" in text
    assert ("| pulse_x | IsaacLab | 2 | 50.0 | 99.6 | 50 | 29.1 | 40 | 30.1 | 1.50 | 4.2 | 2.50 | "
            "5.1 | 1,000 | n/a | 1.0 |") in text
    del evals["kitchen"]["models"]["kitchen"]["warm_start"]  # unknown warm start: no sum
    assert "| kitchen | tabletop_<warm start> + kitchen | — | 5.0e+09 | — | 240 |" \
        in render_report(evals)


def test_training_compute_sums_the_curve(tmp_path):
    (tmp_path / "m_details.json").write_text(json.dumps({"samples": 512, "iterations": 2}))
    (tmp_path / "m_train.csv").write_text("iteration,samples,perf/collect_s,perf/update_s\n"
                                          "1,256,1000.0,800.0\n2,512,1000.0,800.0\n")
    assert training_compute("m", tmp_path) == {"samples": 512, "iterations": 2, "hours": 1.0}
    assert training_compute("none", tmp_path) == {"samples": None, "iterations": None,
                                                  "hours": None}


def test_unregistered_task_and_missing_models_are_not_run(tmp_path):
    ctx = EvalContext(models=tmp_path)
    assert evaluate_task("juggling", ctx, tmp_path)["status"] == "not run"
    out = evaluate_task("tabletop", ctx, tmp_path)
    assert out["status"] == "not run" and "train_oracle" in out["reason"]


@pytest.mark.parametrize("name", ["params.yaml", "params-paper.yaml"])
def test_evaluate_params_section_is_typed(name):
    params = load_params(REPO / name)
    cfg = from_dict(EvaluateConfig, params["evaluate"], f"{name}:evaluate")
    assert cfg.tasks and cfg.seed >= 0
    with pytest.raises(ValueError, match="unknown key"):
        from_dict(EvaluateConfig, {"episode": 3})


def test_play_names_a_missing_model_folder(tmp_path):
    missing = tmp_path / "models" / "tabletop_rgb"
    proc = subprocess.run([sys.executable, "-m", "pdc", "play", "--policy", str(missing),
                           "--task", "tabletop", "--out", str(tmp_path / "out")], cwd=REPO,
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.returncode == 2
    assert f"{missing}: no such model folder" in proc.stderr and "dvc repro" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_stage_writes_every_declared_metrics_file_and_the_report(tmp_path):
    from pdc.eval.registry import TASKS, EvalTask, register
    from pdc.eval.stage import EvaluatePaths, evaluate_all
    (tmp_path / "models" / "toy").mkdir(parents=True)
    register(EvalTask("toy", lambda models: [models / "toy"],
                      lambda folder, ctx: {"succ": 1.0, "seed": ctx.cfg.seed}))
    try:
        ctx = EvalContext(cfg=EvaluateConfig(tasks=("toy", "kitchen"), seed=5),
                          models=tmp_path / "models", train_metrics=tmp_path)
        out = evaluate_all(ctx, EvaluatePaths(str(tmp_path / "eval_{task}.json"),
                                              tmp_path / "reports"))
    finally:
        TASKS.pop("toy")
    toy = json.loads((tmp_path / "eval_toy_details.json").read_text())
    assert toy["status"] == "ok" and toy["models"]["toy"]["seed"] == 5
    assert toy["models"]["toy"]["compute"] == {"samples": None, "iterations": None, "hours": None}
    assert json.loads((tmp_path / "eval_kitchen_details.json").read_text())["status"] == "not run"
    # the DVC metrics: the headline numbers only (no seed, no timing), empty when not run
    assert json.loads((tmp_path / "eval_toy_toy.json").read_text()) == {"succ": 1.0}
    assert json.loads((tmp_path / "eval_kitchen.json").read_text()) == {}
    assert out["kitchen"]["status"] == "not run"
    assert set(out) == {"toy", "kitchen"}
    assert sorted(p.name for p in tmp_path.glob("eval_*.json")) == [
        "eval_kitchen.json", "eval_kitchen_details.json", "eval_toy_details.json",
        "eval_toy_toy.json"]
    # the report reads the metrics files back: the kitchen's reason, the tasks not evaluated
    # named by their missing file
    report = (tmp_path / "reports" / "report.md").read_text()
    kitchen = report[report.index("## Kitchens (the paper's Table 2)"):
                     report.index("## Motion imitation")]
    assert out["kitchen"]["reason"].startswith(f"no trained model under {tmp_path / 'models'}")
    assert f"not run: {out['kitchen']['reason']}" in kitchen
    assert "| kitchen | train | train | not run |" in kitchen
    for task in ("tabletop", "imitation", "prior"):
        assert f"not run: metrics/eval_{task}_details.json does not exist" in report, task


def test_model_folders_leave_out_the_long_runs(tmp_path):
    """A local ``pdc.tools.cpu_run`` folder (models/tabletop_state_cpu, or an experiment's
    models/tabletop_state_cpu_basis16) is not a pipeline output: ``evaluate`` must not pick it
    up beside models/tabletop_state."""
    from pdc.eval.registry import model_folders
    for name in ("tabletop_state", "tabletop_state_cpu", "tabletop_state_cpu_basis16",
                 "tabletop_stereo", "tabletop_empty"):
        (tmp_path / name).mkdir()
        if name != "tabletop_empty":
            (tmp_path / name / "policy.pt").write_bytes(b"")
    assert [p.name for p in model_folders(tmp_path, "tabletop_*")] == ["tabletop_state",
                                                                       "tabletop_stereo"]
