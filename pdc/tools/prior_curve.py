"""The PULSE-X student's imitation figures checkpoint by checkpoint (the prior's long run,
``python -m pdc.tools.cpu_run distill_prior``): every kept checkpoint's student (encoder mean,
as ``distill_prior`` evaluates it) runs every clip once from the reference, with the teacher's
termination; the teacher's figures come with the run's final metrics."""

from __future__ import annotations

from pathlib import Path

import torch
from tqdm import tqdm

from pdc.config import from_dict
from pdc.data.motionlib import MotionLibrary
from pdc.envs.latent import split_imitation_obs
from pdc.eval.imitation import evaluate_imitation
from pdc.models.pulse import Pulse, PulseConfig
from pdc.rl.checkpoint import list_checkpoints, load_checkpoint
from pdc.train.imitator import load_imitator, model_env
from pdc.train.prior import AbsoluteTeacher, imitation_gaps

CURVE_KEYS = ("success_rate", "mpjpe_mm", "g_mpjpe_mm")


def evaluate_checkpoints(checkpoints: Path, motions: Path) -> list[dict]:
    """[{iteration, samples, success_rate, mpjpe_mm, g_mpjpe_mm, success_gap, mpjpe_gap_mm}]
    of every kept checkpoint (the gaps to the teacher, evaluated once the same way)."""
    found = list_checkpoints(checkpoints)
    if not found:
        raise SystemExit(f"{checkpoints}: no checkpoints")
    config = load_checkpoint(found[0][1])["config"]
    env, tcfg = model_env(config["teacher"], MotionLibrary.load(motions), 16, absolute=True)
    p = config["pulse"]
    model = Pulse(p["proprio_dim"], p["goal_dim"], p["act_dim"],
                  from_dict(PulseConfig, p["config"], "pulse config"))
    policy, _ = load_imitator(Path(config["teacher"]))
    teacher_policy = AbsoluteTeacher(policy, env, tcfg.env.residual_actions)
    with torch.no_grad():
        t = evaluate_imitation(env, teacher_policy.action_mean)["summary"]
    rows = []
    try:
        for _, path in tqdm(found, desc="evaluate", unit="ckpt"):
            state = load_checkpoint(path)
            model.load_state_dict(state["model"])
            model.eval()
            with torch.no_grad():
                s = evaluate_imitation(env, lambda obs: model(*split_imitation_obs(obs)))
            rows.append({"iteration": state["iteration"], "samples": state["samples"],
                         **{k: s["summary"][k] for k in CURVE_KEYS},
                         **imitation_gaps(s["summary"], t)})
    finally:
        env.sim.close()
    return rows
