"""The visual tabletop env (dict observations, privileged critic input) and the train_tabletop
stage (smoke, resume after a real kill, the model folder loads back) on the mini inputs of
test_tabletop, at tiny image sizes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import kill_after_checkpoint, start_stage
from test_objects import stage  # noqa: F401  (the shared extract_pregrasps run)
from test_tabletop import (_env, check_tabletop_summary, inputs,  # noqa: F401  (mini inputs)
                           link_mini_inputs)

from pdc.envs.latent import PROPRIO_DIM
from pdc.envs.tabletop_visual import VisualTabletopEnv


@pytest.mark.parametrize("modality,shape", [("stereo", (2, 16, 16, 3)), ("rgbd", (16, 16, 4)),
                                            ("rgb", (16, 16, 3))])
def test_visual_env_contract(inputs, modality, shape):  # noqa: F811
    env = VisualTabletopEnv(_env(inputs, n=2), modality, 16)
    obs = env.reset()
    assert set(obs) == {"image", "proprio"}
    assert obs["image"].dtype == torch.uint8 and tuple(obs["image"].shape) == (2, *shape)
    assert obs["proprio"].shape == (2, PROPRIO_DIM)
    critic = env.get_critic_obs()
    assert critic.shape == (2, env.critic_obs_dim) and env.critic_obs_dim == PROPRIO_DIM + 553
    torch.testing.assert_close(critic[:, :PROPRIO_DIM], obs["proprio"])
    obs, reward, term, trunc, info = env.step(torch.zeros(2, 48))
    assert tuple(obs["image"].shape) == (2, *shape) and torch.isfinite(reward).all()
    assert info["final_critic_obs"].shape == critic.shape
    assert info["final_obs"]["proprio"].shape == (2, PROPRIO_DIM)
    # the agent's squares are in the image: the right camera's top-right corner is white or
    # purple (a hand to get ready)
    corner = obs["image"][0, -1, 0, -1, :3] if modality == "stereo" else obs["image"][0, 0, -1, :3]
    assert corner.tolist() in ([255, 255, 255], [160, 32, 240])
    env.close()


def test_visual_env_rejects_an_unknown_modality(inputs):  # noqa: F811
    with pytest.raises(ValueError, match="unknown modality 'mono'"):
        VisualTabletopEnv(_env(inputs, n=1), "mono")


def _tiny_params(path: Path, iterations: int, modality: str = "stereo") -> Path:
    import yaml
    params = {"train_tabletop": {
        "num_envs": 2, "num_threads": 1, "eval_rounds": 1, "log_frames": 2,
        "model": {"modality": modality, "image_size": 16, "cnn_channels": [8, 8],
                  "cnn_kernels": [3, 3], "cnn_features": 16, "gru_hidden": 16,
                  "mlp_hidden": [16], "critic_hidden": [16]},
        "ppo": {"horizon": 4, "seq_len": 2, "minibatches": 2, "epochs": 1},
        "runner": {"iterations": iterations, "save_every": 1, "keep_checkpoints": 10,
                   "progress": False}}}
    path.write_text(yaml.safe_dump(params))
    return path


def _flags(inputs, root: Path, params: Path) -> dict:  # noqa: F811
    return dict(scene=inputs.scene, objects=inputs.objects, pregrasps=inputs.pregrasps,
                motions=inputs.motions, prior=inputs.prior, checkpoints=root / "ck",
                out=root / "model", metrics=root / "m.json", plots=root / "p.csv", params=params)


def test_stage_trains_resumes_after_a_kill_and_loads_back(inputs, tmp_path):  # noqa: F811
    params = _tiny_params(tmp_path / "params.yaml", 40)
    flags = _flags(inputs, tmp_path, params)
    proc = start_stage("train_tabletop.py", tmp_path, **flags)
    left = kill_after_checkpoint(proc, tmp_path / "ck", iteration=2, timeout=240)
    assert left >= 2 and not (tmp_path / "m.json").exists()
    _tiny_params(params, left + 2)
    proc = start_stage("train_tabletop.py", tmp_path, **flags)
    out, _ = proc.communicate(timeout=240)
    assert proc.returncode == 0, out
    assert json.loads((tmp_path / "m.json").read_text())["samples"] == (left + 2) * 2 * 4
    m = json.loads((tmp_path / "m_details.json").read_text())  # every figure
    assert m["iterations"] == left + 2 and m["modality"] == "stereo" and m["image_size"] == 16
    assert m["samples"] == (left + 2) * 2 * 4  # iterations x 2 envs x horizon 4
    from pdc.train.tabletop import load_tabletop_policy
    policy, resolved = load_tabletop_policy(tmp_path / "model")
    check_tabletop_summary(m, 2, resolved["objects"])  # eval: 1 round x 2 envs
    check_tabletop_summary(m["untrained"], 2, resolved["objects"])
    assert policy.is_recurrent and resolved["critic_obs_dim"] == PROPRIO_DIM + 553
    image = torch.zeros((1, 2, 16, 16, 3), dtype=torch.uint8)
    mean, hidden = policy.step({"image": image, "proprio": torch.zeros(1, PROPRIO_DIM)},
                               policy.initial_hidden(1))
    assert mean.shape == (1, 48) and hidden.shape == (1, 16)
    header = (tmp_path / "p.csv").read_text().splitlines()[0]
    assert "reward/approach" in header and "episode/success" in header
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    events = EventAccumulator(str(tmp_path / "ck" / "tensorboard"), size_guidance={"images": 0})
    events.Reload()
    assert "agent_view/episode_start" in events.Tags()["images"]


def test_stage_starts_a_changed_modality_fresh_beside_the_old_run(inputs, tmp_path):  # noqa: F811
    params = _tiny_params(tmp_path / "params.yaml", 1)
    flags = _flags(inputs, tmp_path, params)
    proc = start_stage("train_tabletop.py", tmp_path, **flags)
    out, _ = proc.communicate(timeout=240)
    assert proc.returncode == 0, out
    _tiny_params(params, 2, modality="rgb")
    proc = start_stage("train_tabletop.py", tmp_path, **flags)
    out, _ = proc.communicate(timeout=240)
    assert proc.returncode == 0 and "model.modality" in out, out  # named in the warning
    kept = list((tmp_path / "ck" / "runs").iterdir())  # the stereo run, kept aside
    assert len(kept) == 1 and list(kept[0].glob("ckpt_*.pt"))
    assert "resumed from" not in out
    assert np.isfinite(json.loads((tmp_path / "m.json").read_text())["d_pre"])


def test_cpu_run_visual_writes_result_splits_and_curve(inputs, tmp_path):  # noqa: F811
    """``python -m pdc.tools.cpu_run train_tabletop`` at a tiny size: the visual policy trains
    in its own folders under the root (through the prior's long run), every kept checkpoint is
    evaluated with its hidden state carried, and the result holds both object splits and the
    target: the median at most half the untrained policy's."""
    import yaml
    from pdc.tools.cpu_run import run
    root = tmp_path / "repo"
    link_mini_inputs(inputs, root)
    params, overrides = _tiny_params(tmp_path / "params.yaml", 2), tmp_path / "over.yaml"
    overrides.write_text(yaml.safe_dump({"train_tabletop": {"runner": {
        "iterations": 2, "save_every": 1, "keep_checkpoints": 5}}}))
    out = dict(results_dir=root / "docs/results", img_dir=root / "docs/img", root=root)
    with pytest.raises(SystemExit, match="cpu_run distill_prior"):  # the prior's long run first
        run("train_tabletop", params, overrides, **out)
    (root / "models").mkdir(parents=True, exist_ok=True)
    (root / "models/pulse_x_cpu").symlink_to(Path(inputs.prior).resolve())
    r = run("train_tabletop", params, overrides, **out)
    assert (root / "models/tabletop_stereo_cpu/policy.pt").exists()
    assert [c["samples"] for c in r["curve"]] == [1 * 2 * 4, 2 * 2 * 4]
    half = 0.5 * r["untrained"]["pregrasp_distance_median_m"]
    assert r["target"] == {"pregrasp_distance_median_m": f"<= {round(half, 4):g}"}
    assert r["curve"][-1]["pregrasp_distance_median_m"] == pytest.approx(
        r["metrics"]["pregrasp_distance_median_m"])  # the final checkpoint is the final policy
    saved = json.loads((root / "docs/results/tabletop_stereo_cpu.json").read_text())
    splits = saved["metrics"]["splits"]
    config = json.loads((root / "models/tabletop_stereo_cpu/config.json").read_text())
    check_tabletop_summary(splits["train"], 2, config["objects"])
    assert splits["test"]["episodes"] == 2
    assert set(splits["train"]["per_object"]).isdisjoint(splits["test"]["per_object"])
    assert (root / "docs/img/tabletop_stereo_cpu_run.png").stat().st_size > 5000
