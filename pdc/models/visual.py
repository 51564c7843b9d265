"""The image policy: CNN (Siamese for stereo) + proprioception -> GRU -> MLP actor, and an
asymmetric MLP critic.

actor (the deployed policy):
  image uint8 --float / 255 - 0.5--> CNN: conv(k, stride 2, pad k // 2) + act per layer
        (``cnn_channels`` 32, 32, 32; kernels 5, 3, 3) -> flatten -> Linear -> act: 128 features
    rgb    [N, S, S, 3]     one CNN over 3 channels                         -> [N, 128]
    rgbd   [N, S, S, 4]     one CNN over 4 channels (channel 3 = depth)     -> [N, 128]
    stereo [N, 2, S, S, 3]  ONE CNN (one set of weights, Siamese) on each eye,
                            features concatenated (left, right)            -> [N, 256]
  proprio float32 [N, P] --RunningNorm--> concatenated after the image features
  --> GRU (1 layer, ``gru_hidden`` 128) --> MLP(``mlp_hidden``, SiLU) --> mean [N, act_dim]
  (``recurrent=False`` bypasses the GRU: the features go straight to the MLP)
  the std is fixed: the ``action_std`` buffer (``action_sigma``, paper 0.36)

critic (training only): an MLP over the env's privileged ``critic_obs`` [N, C] (normalised);
  with ``critic_obs_dim=None`` it reads the normalised proprio instead.
  Why asymmetric and not recurrent: the critic is thrown away at deployment, so it may read the
  simulator's state; it needs no hidden state, so the value of any state, a time-out's final
  one included, is one call ``V(final_critic_obs)`` (no hidden state to carry into the
  bootstrap); and the update runs no second CNN.

The GRU's weights are an ``nn.GRUCell``'s; its step is written out (``gru_step``, the same
equations) so that a chunk's input projection W_ih x runs as one matmul over all T*B steps and
only the recurrent part loops over time (one W_ih weight gradient per chunk, not one per step).

Images are preprocessed inside the model, so rollouts, storage and minibatches move uint8.
The hidden state [N, gru_hidden] belongs to the caller (``RecurrentPPO`` while training, the
evaluator at test time); zeros start an episode. Inputs may carry extra leading dims
([T, B, ...] in ``sequence`` and ``value``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from pdc.models.mlp import ACTIVATIONS, mlp
from pdc.rl.config import PPOConfig
from pdc.rl.normalizer import RunningNorm
from pdc.vision.view import default_size

Obs = dict[str, torch.Tensor]  # {"image": uint8 [..., image_shape], "proprio": float [..., P]}
CHANNELS = {"rgb": 3, "rgbd": 4, "stereo": 3}  # input channels of the CNN (per eye)


@dataclass(frozen=True)
class VisualPolicyConfig:
    modality: str = "stereo"                  # rgb | rgbd | stereo (pdc.vision.view layouts)
    image_size: int | None = None             # square side; None: view.default_size[modality]
    cnn_channels: tuple[int, ...] = (32, 32, 32)
    cnn_kernels: tuple[int, ...] = (5, 3, 3)  # one per conv layer, each stride 2
    cnn_features: int = 128                   # per eye
    gru_hidden: int = 128
    mlp_hidden: tuple[int, ...] = (256, 256)  # paper: 2048, 2048, 1024, 1024, 512, 512
    critic_hidden: tuple[int, ...] = (256, 256)
    activation: str = "silu"
    recurrent: bool = True                    # False: no GRU (ablation, equivalence test)

    @property
    def size(self) -> int:
        return self.image_size or default_size[self.modality]

    def image_shape(self) -> tuple[int, ...]:
        """The per-sample image shape of ``agent_view``: (S, S, 3), (S, S, 4), (2, S, S, 3)."""
        s = self.size
        return (2, s, s, 3) if self.modality == "stereo" else (s, s, CHANNELS[self.modality])


def preprocess(image: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """uint8 [B, S, S, C] -> float [B, C, S, S] in [-0.5, 0.5]: x / 255 - 0.5."""
    if image.dtype != torch.uint8:
        raise TypeError(f"images must stay uint8 until the model, got {image.dtype}")
    return image.to(dtype).mul_(1.0 / 255.0).sub_(0.5).permute(0, 3, 1, 2)


class ConvEncoder(nn.Module):
    """float [B, C, S, S] -> [B, features]: stride-2 convs, flatten, Linear, activation."""

    def __init__(self, in_channels: int, size: int, channels: tuple[int, ...],
                 kernels: tuple[int, ...], features: int, activation: str,
                 generator: torch.Generator | None):
        super().__init__()
        if len(channels) != len(kernels):
            raise ValueError(f"cnn_channels {channels} and cnn_kernels {kernels} differ in length")
        layers: list[nn.Module] = []
        c_in, s = in_channels, size
        for c_out, k in zip(channels, kernels):
            conv = nn.Conv2d(c_in, c_out, k, stride=2, padding=k // 2)
            nn.init.orthogonal_(conv.weight, gain=math.sqrt(2.0), generator=generator)
            nn.init.zeros_(conv.bias)
            layers += [conv, ACTIVATIONS[activation]()]
            c_in, s = c_out, (s + 2 * (k // 2) - k) // 2 + 1
        self.convs = nn.Sequential(*layers)
        self.head = mlp(c_in * s * s, (), features, activation, math.sqrt(2.0), generator)
        self.act = ACTIVATIONS[activation]()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.head(self.convs(x).flatten(1)))


class VisualActorCritic(nn.Module):
    def __init__(self, proprio_dim: int, act_dim: int, cfg: VisualPolicyConfig,
                 action_sigma: float, normalize_obs: bool = True, obs_clip: float = 5.0,
                 critic_obs_dim: int | None = None, generator: torch.Generator | None = None):
        super().__init__()
        if cfg.modality not in CHANNELS:
            raise ValueError(f"modality {cfg.modality!r}: expected one of {sorted(CHANNELS)}")
        if cfg.activation not in ACTIVATIONS:
            raise ValueError(f"activation {cfg.activation!r}: expected one of "
                             f"{sorted(ACTIVATIONS)}")
        self.cfg, self.proprio_dim, self.act_dim = cfg, proprio_dim, act_dim
        self.critic_obs_dim = critic_obs_dim
        self.is_recurrent = cfg.recurrent
        self.hidden_size = cfg.gru_hidden if cfg.recurrent else 0
        self.cnn = ConvEncoder(CHANNELS[cfg.modality], cfg.size, tuple(cfg.cnn_channels),
                               tuple(cfg.cnn_kernels), cfg.cnn_features, cfg.activation,
                               generator)
        eyes = 2 if cfg.modality == "stereo" else 1
        self.feature_dim = eyes * cfg.cnn_features + proprio_dim
        self.gru = nn.GRUCell(self.feature_dim, cfg.gru_hidden) if cfg.recurrent else None
        if self.gru is not None:  # PyTorch's own init, U(-1/sqrt(H), 1/sqrt(H)), seeded
            bound = 1.0 / math.sqrt(cfg.gru_hidden)
            for p in self.gru.parameters():
                nn.init.uniform_(p, -bound, bound, generator=generator)
        actor_in = cfg.gru_hidden if cfg.recurrent else self.feature_dim
        self.actor = mlp(actor_in, tuple(cfg.mlp_hidden), act_dim, cfg.activation, 0.01,
                         generator)
        self.critic = mlp(critic_obs_dim or proprio_dim, tuple(cfg.critic_hidden), 1,
                          cfg.activation, 1.0, generator)
        self.proprio_norm = RunningNorm(proprio_dim, obs_clip) if normalize_obs else nn.Identity()
        self.critic_norm = (RunningNorm(critic_obs_dim, obs_clip)
                            if normalize_obs and critic_obs_dim else nn.Identity())
        self.register_buffer("action_std", torch.full((act_dim,), float(action_sigma)))

    @classmethod
    def from_configs(cls, proprio_dim: int, act_dim: int, cfg: VisualPolicyConfig,
                     ppo_cfg: PPOConfig, critic_obs_dim: int | None = None,
                     generator: torch.Generator | None = None) -> "VisualActorCritic":
        return cls(proprio_dim, act_dim, cfg, ppo_cfg.action_sigma, ppo_cfg.normalize_obs,
                   ppo_cfg.obs_clip, critic_obs_dim, generator)

    # -- the actor -----------------------------------------------------------------------------
    def image_features(self, image: torch.Tensor) -> torch.Tensor:
        """uint8 [B, *image_shape] -> [B, eyes * cnn_features] (stereo: left, then right)."""
        dtype = self.action_std.dtype
        if self.cfg.modality == "stereo":
            b = image.shape[0]
            feats = self.cnn(preprocess(image.reshape(b * 2, *image.shape[2:]), dtype))
            return feats.reshape(b, 2 * self.cfg.cnn_features)
        return self.cnn(preprocess(image, dtype))

    def features(self, obs: Obs) -> torch.Tensor:
        """[..., image], [..., P] -> [..., feature_dim]: image features, normalised proprio."""
        lead = obs["proprio"].shape[:-1]
        shape = self.cfg.image_shape()
        image = obs["image"]
        if tuple(image.shape[len(lead):]) != shape:
            raise ValueError(f"image {tuple(image.shape)}: expected [..., {shape}] "
                             f"for {self.cfg.modality} at size {self.cfg.size}")
        img = self.image_features(image.reshape(-1, *shape)).reshape(*lead, -1)
        proprio = self.proprio_norm(obs["proprio"].to(img.dtype))
        return torch.cat([img, proprio], dim=-1)

    def initial_hidden(self, n: int) -> torch.Tensor:
        """Zeros [n, hidden_size]: the state an episode starts from (hidden_size 0: no GRU)."""
        return self.action_std.new_zeros((n, self.hidden_size))

    def gru_step(self, gi: torch.Tensor, hidden: torch.Tensor) -> torch.Tensor:
        """nn.GRUCell's update from the input projection gi = W_ih x + b_ih [B, 3H] and h [B, H]:
        r = sig(gi_r + W_hr h + b_hr), z = sig(gi_z + W_hz h + b_hz),
        n = tanh(gi_n + r (W_hn h + b_hn)), h' = (1 - z) n + z h."""
        gh = F.linear(hidden, self.gru.weight_hh, self.gru.bias_hh)
        i_r, i_z, i_n = gi.chunk(3, -1)
        h_r, h_z, h_n = gh.chunk(3, -1)
        r, z = torch.sigmoid(i_r + h_r), torch.sigmoid(i_z + h_z)
        n = torch.tanh(i_n + r * h_n)
        return n + z * (hidden - n)

    def step(self, obs: Obs, hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One step: obs [N, ...], hidden [N, H] -> (mean [N, act_dim], next hidden [N, H])."""
        x = self.features(obs)
        if self.gru is not None:
            hidden = self.gru_step(F.linear(x, self.gru.weight_ih, self.gru.bias_ih), hidden)
            x = hidden
        return self.actor(x), hidden

    def sequence(self, obs: Obs, hidden: torch.Tensor,
                 starts: torch.Tensor | None = None) -> torch.Tensor:
        """Truncated-BPTT forward over a chunk: obs [T, B, ...], hidden [B, H] at step 0,
        starts bool [T, B] (an episode starts at step t: the hidden is zeroed before it)
        -> mean [T, B, act_dim]. The CNN and W_ih run once over all T*B steps."""
        x = self.features(obs)
        if self.gru is None:
            return self.actor(x)
        gi = F.linear(x, self.gru.weight_ih, self.gru.bias_ih)  # [T, B, 3H]
        outs = []
        for t in range(x.shape[0]):
            if starts is not None:
                hidden = torch.where(starts[t, :, None], torch.zeros_like(hidden), hidden)
            hidden = self.gru_step(gi[t], hidden)
            outs.append(hidden)
        return self.actor(torch.stack(outs))

    def action_mean(self, obs: Obs) -> torch.Tensor:
        """The feed-forward protocol (pdc.rl.actor_critic), for ``recurrent=False`` only."""
        if self.gru is not None:
            raise TypeError("a recurrent policy acts with step(obs, hidden)")
        return self.actor(self.features(obs))

    def forward(self, obs: Obs, hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The deterministic action and the next hidden state (for export and evaluation)."""
        return self.step(obs, hidden)

    @torch.no_grad()
    def set_action_bias(self, bias: torch.Tensor) -> None:
        """Set the actor's output bias [act_dim]: the mean action before any training."""
        self.actor[-1].bias.copy_(bias)

    # -- the critic ----------------------------------------------------------------------------
    def value(self, obs: Obs, critic_obs: torch.Tensor | None = None) -> torch.Tensor:
        """[..., C] privileged critic obs (or obs["proprio"] without one) -> [...] value."""
        if self.critic_obs_dim:
            if critic_obs is None:
                raise ValueError("this critic reads privileged critic_obs; none was given")
            x = self.critic_norm(critic_obs.to(self.action_std.dtype))
        else:
            x = self.proprio_norm(obs["proprio"].to(self.action_std.dtype))
        return self.critic(x).squeeze(-1)

    @torch.no_grad()
    def update_normalizer(self, obs: Obs, critic_obs: torch.Tensor | None = None) -> None:
        """Fold a rollout's proprio (and critic obs) [..., dim] into the running statistics."""
        if isinstance(self.proprio_norm, RunningNorm):
            self.proprio_norm.update(obs["proprio"])
        if isinstance(self.critic_norm, RunningNorm) and critic_obs is not None:
            self.critic_norm.update(critic_obs)
