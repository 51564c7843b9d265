"""PULSE-X: a conditional VAE over humanoid actions with a learned prior conditioned on the
proprioception.

    encoder  q(z | s_p, s_g) = N(mu_q, sigma_q)   mu_q = mu_p + mu_e with ``residual_encoder``
    prior    p(z | s_p)      = N(mu_p, sigma_p)
    decoder  a = D(s_p, z)                         the imitation env's action (PD targets =
                                                   scale * a, ``ImitationEnv.actions_to_targets``)

``s_p`` is the proprioception (``pdc.envs.observations.proprioception``, [B, 868]), ``s_g`` the
imitation goal ([B, 1248]), ``z`` the latent ([B, latent_dim]); every function accepts any
leading batch shape ([T, N, ...] too). Inputs are normalised inside the model with running
statistics (``RunningNorm``: one for s_p shared by the three networks, one for s_g), so a saved
model is complete. Diagonal Gaussians are returned as ``Gaussian(mean, log_sigma)``, log-sigma
clamped to [log_sigma_min, log_sigma_max].

After distillation the encoder is dropped; the prior and decoder form the action space of the
downstream tasks (``pdc.envs.latent.LatentActions``).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import NamedTuple

import torch
from torch import nn

from pdc.config import from_dict
from pdc.io import write_json
from pdc.models.mlp import mlp
from pdc.rl.normalizer import RunningNorm

WEIGHTS = "pulse.pt"  # in a model folder, beside config.json (see ``save_pulse``)


@dataclass(frozen=True)
class PulseConfig:
    """Sizes of PULSE-X (the ``distill_prior.model`` params). Paper scale: docs/prior.md."""

    latent_dim: int = 48  # PDC's latent size (PULSE: 32)
    encoder_hidden: tuple[int, ...] = (512, 256)
    decoder_hidden: tuple[int, ...] = (512, 256)
    prior_hidden: tuple[int, ...] = (512, 256)
    activation: str = "silu"
    residual_encoder: bool = True  # mu_q = mu_p + encoder output (PULSE's residual encoder)
    log_sigma_min: float = -5.0
    log_sigma_max: float = 1.0  # sigma <= e, variance <= e^2 (PULSE clamps the variance)
    obs_clip: float = 5.0  # normalised inputs are clipped to +-obs_clip
    encoder_log_sigma_init: float = 0.0  # the encoder's first log-sigma (-3: sigma 0.05, so
    # its mean is heard over the sampling noise from the start; 0: sigma 1)


class Gaussian(NamedTuple):
    """A diagonal Gaussian: mean and log-sigma, [..., latent_dim] each."""

    mean: torch.Tensor
    log_sigma: torch.Tensor

    def sample(self, noise: torch.Tensor) -> torch.Tensor:
        """mean + sigma * noise (the reparameterisation; noise ~ N(0, I) passed in)."""
        return self.mean + self.log_sigma.exp() * noise


def kl_per_dim(q: Gaussian, p: Gaussian) -> torch.Tensor:
    """KL(q || p) of two diagonal Gaussians per latent dimension: [..., latent_dim]

    log(sigma_p / sigma_q) + (sigma_q^2 + (mu_q - mu_p)^2) / (2 sigma_p^2) - 1/2
    """
    var_ratio = (2.0 * (q.log_sigma - p.log_sigma)).exp()
    mahal = (q.mean - p.mean).square() * (-2.0 * p.log_sigma).exp()
    return p.log_sigma - q.log_sigma + 0.5 * (var_ratio + mahal) - 0.5


def kl_diag_gaussians(q: Gaussian, p: Gaussian) -> torch.Tensor:
    """KL(q || p) summed over the last axis: [...] (``kl_per_dim`` summed)."""
    return kl_per_dim(q, p).sum(-1)


class Pulse(nn.Module):
    """Encoder, prior and decoder of PULSE-X (see the module docstring)."""

    def __init__(self, proprio_dim: int, goal_dim: int, act_dim: int, cfg: PulseConfig,
                 generator: torch.Generator | None = None):
        super().__init__()
        self.cfg = cfg
        self.proprio_dim, self.goal_dim, self.act_dim = proprio_dim, goal_dim, act_dim
        self.latent_dim = cfg.latent_dim
        lat, act = cfg.latent_dim, cfg.activation
        # small output gains: the first posteriors and priors are N(~0, ~1), the first actions
        # near the output bias (``set_action_bias``)
        self.encoder = mlp(proprio_dim + goal_dim, tuple(cfg.encoder_hidden), 2 * lat, act,
                           0.01, generator)
        self.prior = mlp(proprio_dim, tuple(cfg.prior_hidden), 2 * lat, act, 0.01, generator)
        self.decoder = mlp(proprio_dim + lat, tuple(cfg.decoder_hidden), act_dim, act, 0.01,
                           generator)
        with torch.no_grad():
            self.encoder[-1].bias[lat:] = cfg.encoder_log_sigma_init
        self.proprio_norm = RunningNorm(proprio_dim, cfg.obs_clip)
        self.goal_norm = RunningNorm(goal_dim, cfg.obs_clip)

    def _gaussian(self, out: torch.Tensor) -> Gaussian:
        mean, log_sigma = out.chunk(2, dim=-1)
        return Gaussian(mean, log_sigma.clamp(self.cfg.log_sigma_min, self.cfg.log_sigma_max))

    def prior_dist(self, proprio: torch.Tensor) -> Gaussian:
        """p(z | s_p): proprio [..., P] -> Gaussian [..., latent_dim]."""
        return self._gaussian(self.prior(self.proprio_norm(proprio)))

    def encode(self, proprio: torch.Tensor, goal: torch.Tensor,
               prior: Gaussian | None = None) -> Gaussian:
        """q(z | s_p, s_g): proprio [..., P], goal [..., G] -> Gaussian [..., latent_dim].
        ``prior``: p(z | s_p) if already computed (the residual encoder adds its mean)."""
        x = torch.cat([self.proprio_norm(proprio), self.goal_norm(goal)], dim=-1)
        q = self._gaussian(self.encoder(x))
        if self.cfg.residual_encoder:
            prior = prior if prior is not None else self.prior_dist(proprio)
            q = Gaussian(prior.mean + q.mean, q.log_sigma)
        return q

    def decode(self, proprio: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """D(s_p, z): proprio [..., P], z [..., latent_dim] -> actions [..., act_dim]."""
        return self.decoder(torch.cat([self.proprio_norm(proprio), z], dim=-1))

    def forward(self, proprio: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """The student's deterministic imitation action: D(s_p, mu_q(s_p, s_g))."""
        return self.decode(proprio, self.encode(proprio, goal).mean)

    @torch.no_grad()
    def update_normalizer(self, proprio: torch.Tensor, goal: torch.Tensor) -> None:
        self.proprio_norm.update(proprio)
        self.goal_norm.update(goal)

    @torch.no_grad()
    def set_action_bias(self, bias: torch.Tensor) -> None:
        """The decoder's output bias [act_dim]: its action before any training."""
        self.decoder[-1].bias.copy_(bias)


def save_pulse(folder: str | Path, model: Pulse, resolved: dict) -> None:
    """Write ``pulse.pt`` (state dict, normalisers included) and ``config.json`` (``resolved``
    plus a ``pulse`` block: the model config, sizes, ``action_scale`` if given) atomically."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{WEIGHTS}.tmp"
    torch.save(model.state_dict(), tmp)
    tmp.replace(folder / WEIGHTS)
    block = {"config": asdict(model.cfg), "proprio_dim": model.proprio_dim,
             "goal_dim": model.goal_dim, "act_dim": model.act_dim,
             **resolved.get("pulse", {})}
    write_json(folder / "config.json", {**resolved, "pulse": block})


def load_pulse(folder: str | Path, device: str | torch.device = "cpu") -> tuple[Pulse, dict]:
    """The PULSE-X model (eval mode) and its resolved config from a model folder."""
    folder = Path(folder)
    if not (folder / WEIGHTS).is_file():
        raise FileNotFoundError(f"{folder}: no {WEIGHTS} (run `dvc repro distill_prior`)")
    resolved = json.loads((folder / "config.json").read_text())
    block = resolved["pulse"]
    cfg = from_dict(PulseConfig, block["config"], f"{folder}/config.json:pulse.config")
    model = Pulse(block["proprio_dim"], block["goal_dim"], block["act_dim"], cfg)
    model.load_state_dict(torch.load(folder / WEIGHTS, map_location=device, weights_only=True))
    return model.to(device).eval(), resolved
