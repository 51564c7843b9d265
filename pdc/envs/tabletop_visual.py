"""The tabletop task as a visual policy sees it: the agent's view and its own body, nothing else.

    env = VisualTabletopEnv(TabletopEnv(...), modality="stereo", size=80)
    obs = env.reset()       # {"image": uint8 [N, *view], "proprio": float32 [N, 868]}
    obs, reward, terminated, truncated, info = env.step(latents)

The image is ``TabletopEnv.render_view`` (``pdc.vision.view.agent_view``: the target's green
mask, the goal arrow, the hand squares drawn in): rgb [N, S, S, 3], rgbd [N, S, S, 4], stereo
[N, 2, S, S, 3], rendered once per step after the auto-reset, so a new episode's first image is
the new episode's. The privileged task state never reaches the actor; the critic reads it
(``get_critic_obs``: the oracle's observation, concat(proprio, privileged) [N, 1421]), an
asymmetric actor-critic (see ``pdc.models.visual``).

``info["final_obs"]`` holds the last proprioception of an ended episode with the image of the
step (the ended episode's last frame is not rendered: the critic, the only reader of final
observations, does not look at images); ``info["final_critic_obs"]`` is exact.
"""

from __future__ import annotations

import torch

from pdc.envs.tabletop import TabletopEnv
from pdc.envs.latent import PROPRIO_DIM
from pdc.vision.view import MODALITIES, default_size


class VisualTabletopEnv:
    """A ``TabletopEnv`` with dict observations {"image", "proprio"} (the VecEnv contract of
    ``pdc.rl.vecenv`` with the critic hook)."""

    def __init__(self, env: TabletopEnv, modality: str = "stereo", size: int | None = None):
        if modality not in MODALITIES:
            raise ValueError(f"unknown modality {modality!r}; choose one of {sorted(MODALITIES)}")
        self.env, self.modality = env, modality
        self.size = int(size or default_size[modality])
        self.num_envs, self.act_dim = env.num_envs, env.act_dim
        self.obs_dim = PROPRIO_DIM  # the vector part; the image rides beside it
        self.critic_obs_dim = env.obs_dim
        self._critic: torch.Tensor | None = None

    # the wrapped env's generator, tracker and clocks are this env's (checkpoints, evaluation)
    @property
    def rng(self):
        return self.env.rng

    @rng.setter
    def rng(self, value):
        self.env.rng = value

    @property
    def tracker(self):
        return self.env.tracker

    @property
    def scene(self):
        return self.env.scene

    @property
    def sim(self):
        return self.env.sim

    def image(self) -> torch.Tensor:
        """uint8 [N, *view] of the current state (every env)."""
        return torch.from_numpy(self.env.render_view(self.modality, self.size))

    def _obs(self, state_obs: torch.Tensor) -> dict[str, torch.Tensor]:
        self._critic = state_obs
        return {"image": self.image(), "proprio": state_obs[:, :PROPRIO_DIM].clone()}

    def reset(self) -> dict[str, torch.Tensor]:
        return self._obs(self.env.reset())

    def observe(self) -> dict[str, torch.Tensor]:
        return self._obs(self.env.observe())

    def get_critic_obs(self) -> torch.Tensor:
        if self._critic is None:
            self._critic = self.env.observe()
        return self._critic

    def step(self, actions):
        state_obs, reward, terminated, truncated, info = self.env.step(actions)
        obs = self._obs(state_obs)
        final_state = info["final_obs"]
        info["final_critic_obs"] = final_state
        info["final_obs"] = {"image": obs["image"], "proprio": final_state[:, :PROPRIO_DIM]}
        return obs, reward, terminated, truncated, info

    def state_dict(self) -> dict:
        return self.env.state_dict()

    def load_state_dict(self, d: dict) -> None:
        self.env.load_state_dict(d)
        self._critic = None

    def close(self) -> None:
        self.env.close()

