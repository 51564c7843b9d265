"""Recurrent PPO: the four verbs of pdc.rl.ppo for a policy with a hidden state (the CNN-GRU
image policy), updated by truncated BPTT over chunks of ``seq_len`` steps.

  for t in range(T):  a = ppo.act(obs, critic_obs)        # uses and advances ppo.hidden [N, H]
                      obs, r, term, trunc, info = env.step(a)
                      ppo.process_step(r, term, trunc, info["final_obs"], info["final_critic_obs"])
                                                          # zeroes hidden rows of ended episodes
  ppo.compute_returns(obs, critic_obs);  losses = ppo.update()

Hidden state. The learner owns the actor's hidden state [N, H] while acting: an env whose
episode ended at step t-1 starts step t from zeros. At each chunk start (t % seq_len == 0) the
hidden state used at collection time is kept, ``chunk_hidden [T / seq_len, N, H]``; the update
restarts each chunk from it and re-runs the GRU over the chunk, zeroing it where an episode
starts inside the chunk (``starts[t] = dones[t - 1]``), so with unchanged weights it reproduces
the collection-time actions' log-probs. Gradients flow within a chunk only (truncated BPTT).
The hidden state is part of ``state_dict``, so a resumed run acts on from where it stopped.

Minibatches: the T / seq_len * N (chunk, env) sequences are shuffled and split ``minibatches``
ways (``RolloutStorage.chunk_minibatches``). The losses are pdc.rl.ppo's (surrogate, value,
Gaussian log-prob, GAE, time-out bootstrapping), averaged over every step of a minibatch, so
with the GRU bypassed and one full-batch minibatch the update is the feed-forward one.

The critic is not recurrent (see pdc.models.visual): time-outs bootstrap with
``V(final_critic_obs)`` exactly as in feed-forward PPO.

Memory. Per sample the storage holds every obs field in its own dtype (images uint8), the
critic obs, actions, and five float32 scalars plus one bool (log_prob, value, reward, return,
advantage; done), plus the chunk-start hidden state H * 4 / seq_len bytes. For stereo 80x80
(2 x 80 x 80 x 3 uint8 = 38,400 B), proprio 868 (3,472 B), critic obs 1421 (5,684 B), act dim 48
(192 B), H = 128 and seq_len 16 (32 B) that is 47,801 B per sample (float32 images would make
it 163,001 B); the paper's 192 envs x horizon 32 = 6,144 samples take 293,689,344 B = 280.1 MiB
(``bytes_per_sample``; a minibatch's gathered copy and activations come on top).
"""

from __future__ import annotations

import torch

from pdc.rl.config import PPOConfig
from pdc.rl.ppo import PPO, gaussian_log_prob
from pdc.rl.storage import Obs

SCALAR_BYTES = 5 * 4 + 1  # log_probs, values, rewards, returns, advantages float32; dones bool


def bytes_per_sample(obs_example: Obs, critic_dim: int, act_dim: int, hidden_size: int = 0,
                     seq_len: int = 1) -> float:
    """Rollout-storage bytes per (step, env) sample: obs rows of ``obs_example`` (a tensor or a
    dict of tensors [N, ...], each in its own dtype), float32 critic obs [critic_dim] and
    actions [act_dim], the per-step scalars, and a float32 hidden state [hidden_size] per
    ``seq_len`` steps."""
    fields = obs_example.values() if isinstance(obs_example, dict) else [obs_example]
    obs_bytes = sum(v.element_size() * v[0].numel() for v in fields)
    return obs_bytes + 4 * (critic_dim + act_dim) + SCALAR_BYTES + 4 * hidden_size / seq_len


class RecurrentPPO(PPO):
    """PPO whose update runs over chunks of ``cfg.seq_len`` steps. ``model`` provides
    ``hidden_size``, ``initial_hidden(n)``, ``step(obs, hidden) -> (mean, hidden)``,
    ``sequence(obs [L, B], hidden [B, H], starts [L, B]) -> mean [L, B, A]``, ``value``,
    ``update_normalizer`` and ``action_std`` (pdc.models.visual.VisualActorCritic)."""

    sequence_update = True

    def __init__(self, model, cfg: PPOConfig, num_envs: int, generator: torch.Generator,
                 device: str | torch.device = "cpu"):
        if cfg.seq_len <= 0 or cfg.horizon % cfg.seq_len:
            raise ValueError(f"horizon {cfg.horizon} must be a multiple of seq_len {cfg.seq_len}")
        super().__init__(model, cfg, num_envs, generator, device)
        self.hidden = model.initial_hidden(num_envs).to(self.device)  # [N, H]
        self.chunk_hidden = self.hidden.new_zeros((cfg.horizon // cfg.seq_len,
                                                   *self.hidden.shape))  # [C, N, H]

    # -- the four verbs ------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, obs: Obs, critic_obs: torch.Tensor | None = None) -> torch.Tensor:
        """Sample a ~ N(mean(obs, hidden), sigma^2) [N, act_dim]; advance the hidden state."""
        t = self.storage.step
        if t % self.cfg.seq_len == 0:
            self.chunk_hidden[t // self.cfg.seq_len] = self.hidden
        mean, hidden = self.model.step(obs, self.hidden)
        actions = self._sample(obs, critic_obs, mean)
        self.hidden = hidden
        return actions

    @torch.no_grad()
    def act_inference(self, obs: Obs,
                      hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The deterministic action [N, act_dim] and the next hidden state [N, H], from the
        caller's ``hidden`` (zeros at an episode start); records nothing."""
        return self.model.step(obs, hidden)

    @torch.no_grad()
    def process_step(self, reward: torch.Tensor, terminated: torch.Tensor,
                     truncated: torch.Tensor, final_obs: Obs | None = None,
                     final_critic_obs: torch.Tensor | None = None) -> None:
        """As PPO.process_step; then the hidden state of every ended episode is zeroed."""
        done = (terminated.bool() | truncated.bool()).to(self.hidden.device)
        super().process_step(reward, terminated, truncated, final_obs, final_critic_obs)
        self.hidden = torch.where(done[:, None], torch.zeros_like(self.hidden), self.hidden)

    def reset_hidden(self) -> None:
        """Zero every env's hidden state (after ``env.reset()``: all episodes start anew)."""
        self.hidden = torch.zeros_like(self.hidden)

    # -- the sequence update (PPO.update calls these) ------------------------------------------
    def _minibatches(self):
        """Shuffled chunks: fields [seq_len, B, ...], ``hidden`` [B, H], ``starts`` [L, B]."""
        dones = self.storage["dones"]
        starts = torch.zeros_like(dones)
        starts[1:] = dones[:-1]
        return self.storage.chunk_minibatches(self.cfg.seq_len, self.cfg.minibatches,
                                              self.generator, steps={"starts": starts},
                                              chunks={"hidden": self.chunk_hidden})

    def _evaluate(self, mb: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """(log pi(actions), V) [L, B] of a chunk minibatch: the GRU re-run from the stored
        chunk-start hidden state, reset where episodes start."""
        mean = self.model.sequence(mb["obs"], mb["hidden"], mb["starts"])
        log_probs = gaussian_log_prob(mb["actions"], mean, self.model.action_std)
        return log_probs, self.model.value(mb["obs"], mb.get("critic_obs"))

    # -- checkpoint state ----------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {**super().state_dict(), "hidden": self.hidden.clone()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.hidden = state["hidden"].to(self.device).clone()


__all__ = ["RecurrentPPO", "bytes_per_sample"]
