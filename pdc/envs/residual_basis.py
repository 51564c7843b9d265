"""The residual basis: the directions and sizes of the latent residuals PULSE-X's own encoder
uses to track the motion data, as a task policy's action space.

    python -m pdc.envs.residual_basis models/pulse_x [--motions data/processed/motions/motions.npz]

A task policy acts through the prior as ``z = mu_p(s) + z_task`` (``pdc.envs.latent``). The
student tracks a clip with ``z = mu_q(s, g)``, so the residual it needs is
``Delta = mu_q - mu_p``. On the long-run prior those residuals are far from isotropic: 8 of the
48 directions hold 97 % of their second moment, the largest per-dimension RMS is 2.8 and the
smallest 0.16, while a task policy explores every dimension alike at sigma 0.36 (docs/prior.md).
So the basis rolls the student out on every clip (deterministic, from the reference, with the
teacher's termination), collects ``Delta`` at every step, and stores the eigenvectors ``U`` and
the square roots ``s`` of the eigenvalues of its uncentred second moment ``E[Delta Delta^T]``
(largest first). With ``latent_basis: k`` a task policy's action ``a`` [k] becomes
``z_task = a @ (diag(s_k) U_k^T)``: unit actions are typical residuals, along the directions the
decoder answers to, and ``a = 0`` is still the prior's mean.

File: ``<prior>/residual_basis.pt``: ``{"vectors" [48, 48] (rows: U^T), "scales" [48],
"explained" [48] (cumulative share of the second moment), "steps", "clips", "pulse_sha256"}``
(the hash of the ``pulse.pt`` it was measured on: a basis never outlives its prior).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
from pathlib import Path

import numpy as np
import torch

log = logging.getLogger(__name__)

FILE = "residual_basis.pt"


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def basis_of(deltas: np.ndarray) -> dict:
    """``vectors`` [D, D] (rows: eigenvectors of the uncentred second moment of ``deltas``
    [T, D], largest first), ``scales`` [D] (square roots of their eigenvalues), ``explained``
    [D] (cumulative share)."""
    deltas = np.asarray(deltas, dtype=np.float64)
    if deltas.ndim != 2 or len(deltas) < 2:
        raise ValueError(f"residuals of shape {deltas.shape}: need [T >= 2, latent_dim]")
    moment = deltas.T @ deltas / len(deltas)
    values, vectors = np.linalg.eigh(moment)
    order = np.argsort(values)[::-1]
    values = np.clip(values[order], 0.0, None)
    return {"vectors": torch.tensor(vectors[:, order].T, dtype=torch.float32),
            "scales": torch.tensor(np.sqrt(values), dtype=torch.float32),
            "explained": torch.tensor(np.cumsum(values) / max(values.sum(), 1e-12),
                                      dtype=torch.float32)}


class ResidualRecorder:
    """An imitation policy, the student's deterministic action ``D(s_p, mu_q)``, that records
    ``Delta = mu_q - mu_p`` at every call (``evaluate_imitation(env, recorder)``)."""

    def __init__(self, model):
        self.model, self.steps = model, []

    @torch.no_grad()
    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        from pdc.envs.latent import split_imitation_obs
        proprio, goal = split_imitation_obs(obs)
        prior = self.model.prior_dist(proprio)
        q = self.model.encode(proprio, goal, prior)
        self.steps.append((q.mean - prior.mean).double())  # on the model's device
        return self.model.decode(proprio, q.mean)

    def deltas(self) -> np.ndarray:
        """[steps x N, latent_dim] float64 on the host (one copy for the whole rollout)."""
        return torch.cat(self.steps).cpu().numpy()


def save(prior: Path, deltas: np.ndarray, clips: int) -> dict:
    """The basis of ``deltas`` written to ``<prior>/residual_basis.pt`` (beside its
    ``pulse.pt``, whose hash it keeps); returns it."""
    prior = Path(prior)
    out = {**basis_of(deltas), "steps": len(deltas), "clips": int(clips),
           "pulse_sha256": _sha256(prior / "pulse.pt")}
    torch.save(out, prior / FILE)
    e = out["explained"]
    k = [min(i, len(e)) - 1 for i in (4, 8, 16)]
    log.info("%s: %d residuals over %d clips; scales %.2f .. %.2f; %d / %d / %d directions "
             "hold %.3f / %.3f / %.3f", prior / FILE, len(deltas), clips,
             float(out["scales"][0]), float(out["scales"][-1]), *(i + 1 for i in k),
             *(float(e[i]) for i in k))
    return out


def measure(prior: Path, motions: Path, teacher: Path | None = None,
            num_envs: int = 16) -> dict:
    """The residual basis of the prior in folder ``prior``: its student rolled out on every
    clip of ``motions`` in its teacher's imitation env (the teacher from the prior's config
    unless ``teacher``; absolute actions, no reset noise), written to
    ``<prior>/residual_basis.pt``; returns it. ``distill_prior`` writes the same at the end of
    its evaluation."""
    from pdc.data.motionlib import MotionLibrary
    from pdc.eval.imitation import evaluate_imitation
    from pdc.models.pulse import load_pulse
    from pdc.train.imitator import model_env

    prior = Path(prior)
    model, resolved = load_pulse(prior)
    teacher = Path(teacher or resolved.get("teacher") or "")
    if not (teacher / "config.json").is_file():
        raise FileNotFoundError(f"{teacher / 'config.json'}: the prior's teacher is missing "
                                "(pass --teacher)")
    env, _ = model_env(teacher, MotionLibrary.load(motions), num_envs, absolute=True)
    recorder = ResidualRecorder(model)
    try:
        summary = evaluate_imitation(env, recorder)["summary"]
    finally:
        env.sim.close()
    return save(prior, recorder.deltas(), summary["clips"])


def load(prior: Path, dims: int) -> torch.Tensor:
    """The ``dims`` x latent_dim matrix ``diag(s_k) U_k^T`` of ``<prior>/residual_basis.pt``;
    ValueError naming the file if it is missing, stale (another ``pulse.pt``) or too small."""
    path = Path(prior) / FILE
    if not path.is_file():
        raise ValueError(f"{path}: missing; latent_basis {dims} needs the prior's residual basis "
                         f"(python -m pdc.envs.residual_basis {prior})")
    b = torch.load(path, map_location="cpu", weights_only=True)
    if b.get("pulse_sha256") != _sha256(Path(prior) / "pulse.pt"):
        raise ValueError(f"{path}: measured on another pulse.pt than {Path(prior) / 'pulse.pt'}; "
                         f"measure it again (python -m pdc.envs.residual_basis {prior})")
    if not 0 < dims <= len(b["scales"]):
        raise ValueError(f"latent_basis {dims}: must be 1..{len(b['scales'])} ({path})")
    return (b["scales"][:dims, None] * b["vectors"][:dims]).contiguous()


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("prior", type=Path)
    p.add_argument("--motions", type=Path, default=Path("data/processed/motions/motions.npz"))
    p.add_argument("--teacher", type=Path, help="default: the prior's teacher (config.json)")
    p.add_argument("--envs", type=int, default=16)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    out = measure(args.prior, args.motions, args.teacher, args.envs)
    print(json.dumps({"file": str(args.prior / FILE), "steps": out["steps"],
                      "clips": out["clips"],
                      "scales": [round(float(x), 3) for x in out["scales"][:8]],
                      "explained": [round(float(x), 3) for x in out["explained"][:8]]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
