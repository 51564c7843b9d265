"""PPO with GAE, a clipped surrogate, an (optionally clipped) value loss and a fixed action std.

The learning rate is constant unless ``desired_kl`` > 0 (then adapted once per epoch); the
update reports the mean approx. KL, clip fraction, gradient norm and the share of steps whose
gradient was clipped (``grad_clipped``), and the lr used.

Four verbs, called by the runner in this order each iteration:

  for t in range(T):  a = ppo.act(obs);  obs, r, term, trunc, info = env.step(a)
                      ppo.process_step(r, term, trunc, info["final_obs"])
  ppo.compute_returns(obs);  losses = ppo.update()

Time-outs are not terminations: for an env truncated (and not terminated) at step t the stored
reward becomes ``r_t + gamma * V(final_obs_t)``, and the GAE chain is then cut like at a
termination; so a truncated episode is valued as if it went on, a terminated one as ending.

Observations are tensors [N, obs_dim] or dicts of tensors (the image policy's
``{"image", "proprio"}``; the storage keeps each key as its own field, images stay uint8).
Recurrent policies use the subclass ``pdc.rl.recurrent.RecurrentPPO``, which overrides the
minibatch order and the forward pass of the update (``_minibatches``, ``_evaluate``) and keeps
everything else, the losses included.

The observation normaliser is frozen while a rollout is collected and optimised (so the first
minibatch's ratio is exactly 1), and absorbs the rollout's observations at the end of update().

Data-parallel over torch.distributed ranks (``pdc.rl.distributed``; nothing changes in one
process): each rank owns its envs and storage; advantages are normalised with the mean and std
of every rank's rollout, gradients are averaged over ranks before clipping and the step, the
KL of the adaptive learning rate is averaged (so every rank keeps the same lr), the normaliser
absorbs every rank's observations, and the returned losses are means over ranks. With equal
minibatch sizes on every rank a step equals one process's step on the ranks' minibatches
together.
"""

from __future__ import annotations

import math

import torch

from pdc.rl import distributed
from pdc.rl.actor_critic import ActorCritic
from pdc.rl.config import PPOConfig
from pdc.rl.storage import Obs, RolloutStorage, map_obs

LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def gaussian_log_prob(actions: torch.Tensor, mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """log N(actions; mean, diag(std^2)) summed over the last axis: [B, A] -> [B]."""
    z = (actions - mean) / std
    return (-0.5 * z.square() - torch.log(std) - LOG_SQRT_2PI).sum(-1)


def bootstrap_timeouts(reward: torch.Tensor, terminated: torch.Tensor, truncated: torch.Tensor,
                       final_values: torch.Tensor, gamma: float) -> torch.Tensor:
    """[N] reward + gamma * V(final_obs) where truncated and not terminated."""
    timeout = truncated & ~terminated
    return reward + gamma * torch.where(timeout, final_values, torch.zeros_like(final_values))


def compute_gae(rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor,
                last_values: torch.Tensor, gamma: float,
                lam: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimation over [T, N]; returns (advantages, returns) [T, N].

    delta_t = r_t + gamma * (1 - done_t) * V_{t+1} - V_t     (V_T = last_values)
    A_t     = delta_t + gamma * lam * (1 - done_t) * A_{t+1}
    R_t     = A_t + V_t
    """
    horizon = rewards.shape[0]
    not_done = 1.0 - dones.float()
    advantages = torch.zeros_like(rewards)
    next_adv = torch.zeros_like(last_values)
    next_value = last_values
    for t in reversed(range(horizon)):
        delta = rewards[t] + gamma * not_done[t] * next_value - values[t]
        next_adv = delta + gamma * lam * not_done[t] * next_adv
        advantages[t] = next_adv
        next_value = values[t]
    return advantages, advantages + values


def surrogate_loss(log_probs: torch.Tensor, old_log_probs: torch.Tensor,
                   advantages: torch.Tensor, clip: float) -> torch.Tensor:
    """-mean(min(ratio * A, clip(ratio, 1 - clip, 1 + clip) * A)), ratio = pi / pi_old."""
    ratio = torch.exp(log_probs - old_log_probs)
    clipped = ratio.clamp(1.0 - clip, 1.0 + clip)
    return -torch.min(ratio * advantages, clipped * advantages).mean()


def value_loss(values: torch.Tensor, old_values: torch.Tensor, returns: torch.Tensor,
               clip: float | None) -> torch.Tensor:
    """mean((V - R)^2); with ``clip``: mean(max((V - R)^2, (V_old + clip(V - V_old) - R)^2))."""
    loss = (values - returns).square()
    if clip is not None:
        v_clipped = old_values + (values - old_values).clamp(-clip, clip)
        loss = torch.max(loss, (v_clipped - returns).square())
    return loss.mean()


def clip_groups(model, mode: str) -> list[list[torch.nn.Parameter]]:
    """The weight groups whose gradient norms are clipped one by one (``ppo.grad_clip``):
    ``global`` [every weight]; ``separate`` [all but the critic's, the critic's] (the model
    needs a ``critic`` module)."""
    params = [p for p in model.parameters() if p.requires_grad]
    if mode == "global":
        return [params]
    if mode != "separate":
        raise ValueError(f"ppo.grad_clip must be 'global' or 'separate', not {mode!r}")
    critic = getattr(model, "critic", None)
    if not isinstance(critic, torch.nn.Module):
        raise ValueError(f"ppo.grad_clip 'separate' needs a model with a critic module; "
                         f"{type(model).__name__} has none")
    ids = {id(p) for p in critic.parameters()}
    return [[p for p in params if id(p) not in ids], [p for p in params if id(p) in ids]]


def param_layout(model, split: bool) -> list[list[torch.nn.Parameter]]:
    """The weights of each Adam group, in order: [every weight]; ``split``, [the rest, the
    critic's] (the model needs a ``critic`` module)."""
    if not split:
        return [list(model.parameters())]
    rest, critic = clip_groups(model, "separate")
    return [rest + [p for p in model.parameters() if not p.requires_grad], critic]


def optimizer_groups(model, cfg) -> list[dict]:
    """Adam's parameter groups: one over every weight at ``cfg.lr``; with ``cfg.critic_lr`` > 0,
    [the rest at ``cfg.lr``, the critic's at ``cfg.critic_lr``]."""
    layout = param_layout(model, cfg.critic_lr > 0)
    return [{"params": layout[0]}] + [{"params": g, "lr": cfg.critic_lr} for g in layout[1:]]


def convert_optimizer_state(state: dict, optimizer: torch.optim.Optimizer,
                            saved_groups: list[list[torch.nn.Parameter]]) -> dict:
    """An Adam ``state`` saved with the parameter groups ``saved_groups`` (the parameters each
    held, in order), rewritten for ``optimizer``'s groups: each weight keeps its moments; each
    group takes the saved hyper-parameters of the group that held its first weight, and its
    own lr where the optimizer set one apart (the critic's, ``critic_lr``)."""
    old_index = {id(p): i for i, p in enumerate(q for g in saved_groups for q in g)}
    old_group = {id(p): k for k, g in enumerate(saved_groups) for p in g}
    new_state, groups, j = {}, [], 0
    for k, group in enumerate(optimizer.param_groups):
        params = group["params"]
        source = state["param_groups"][old_group[id(params[0])]] if params else {}
        hyper = {key: v for key, v in source.items() if key != "params"}
        if k > 0:  # a group set apart keeps its own lr
            hyper["lr"] = group["lr"]
        indices = []
        for p in params:
            i = old_index[id(p)]
            if i in state["state"]:
                new_state[j] = state["state"][i]
            indices.append(j)
            j += 1
        groups.append({**hyper, "params": indices})
    return {"state": new_state, "param_groups": groups}


class PPO:
    sequence_update = False  # True in RecurrentPPO: the update runs over [T, B] sequences

    def __init__(self, model: ActorCritic, cfg: PPOConfig, num_envs: int,
                 generator: torch.Generator, device: str | torch.device = "cpu"):
        if getattr(model, "is_recurrent", False) and not self.sequence_update:
            raise TypeError("a recurrent policy needs pdc.rl.recurrent.RecurrentPPO")
        self.model, self.cfg, self.generator = model, cfg, generator
        self.device = torch.device(device)
        if cfg.critic_lr < 0:
            raise ValueError(f"ppo.critic_lr must be >= 0, got {cfg.critic_lr}")
        self.optimizer = torch.optim.Adam(optimizer_groups(model, cfg), lr=cfg.lr)
        self.storage = RolloutStorage(cfg.horizon, num_envs, self.device)
        self._pending: dict[str, torch.Tensor] = {}
        if not 0.0 <= cfg.noise_correlation < 1.0:
            raise ValueError(f"ppo.noise_correlation must be in [0, 1), got "
                             f"{cfg.noise_correlation}")
        self._clip_groups = clip_groups(model, cfg.grad_clip)
        self._noise: torch.Tensor | None = None  # each env's last exploration noise (AR(1))
        # an extra loss term, ``aux_loss(model) -> scalar`` added to every minibatch's loss, with
        # ``end_update() -> dict`` called after each update (its figures join the losses); the
        # demonstrations' term of ``pdc.train.demo_learning``
        self.aux_loss = None

    # -- the four verbs ------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, obs: Obs, critic_obs: torch.Tensor | None = None) -> torch.Tensor:
        """Sample a ~ N(mean(obs), sigma^2) [N, act_dim] and record what the update needs."""
        return self._sample(obs, critic_obs, self.model.action_mean(obs))

    def _sample(self, obs: Obs, critic_obs: torch.Tensor | None,
                mean: torch.Tensor) -> torch.Tensor:
        """a = mean + sigma * noise [N, act_dim]; keeps obs, a, log pi(a), V(obs) for the step."""
        std = self.model.action_std
        noise = torch.randn(mean.shape, generator=self.generator, device=self.generator.device)
        beta = self.cfg.noise_correlation
        if beta > 0.0:  # temporally correlated exploration: the marginal stays N(0, 1)
            if self._noise is not None and self._noise.shape == noise.shape:
                noise = beta * self._noise + math.sqrt(1.0 - beta * beta) * noise
            self._noise = noise
        actions = mean + std * noise.to(mean.device)
        self._pending = {"obs": obs, "actions": actions,
                         "log_probs": gaussian_log_prob(actions, mean, std),
                         "values": self.model.value(obs, critic_obs)}
        if critic_obs is not None:
            self._pending["critic_obs"] = critic_obs
        return actions

    @torch.no_grad()
    def act_inference(self, obs: Obs) -> torch.Tensor:
        """The deterministic action (the mean), for evaluation; records nothing."""
        return self.model.action_mean(obs)

    @torch.no_grad()
    def process_step(self, reward: torch.Tensor, terminated: torch.Tensor,
                     truncated: torch.Tensor, final_obs: Obs | None = None,
                     final_critic_obs: torch.Tensor | None = None) -> None:
        """Record the env's answer to the last ``act``; bootstrap time-outs with V(final_obs)."""
        if not self._pending:
            raise RuntimeError("process_step() without a preceding act()")
        terminated, truncated = terminated.bool(), truncated.bool()
        reward = reward.to(torch.float32)
        timeout = truncated & ~terminated
        if timeout.any():
            if final_obs is None:
                raise ValueError("truncated envs need final_obs to bootstrap V(final_obs)")
            idx = timeout.nonzero().squeeze(-1)
            final_values = torch.zeros_like(reward)
            f_critic = final_critic_obs[idx] if final_critic_obs is not None else None
            final_values[idx] = self.model.value(map_obs(lambda x: x[idx], final_obs), f_critic)
            reward = bootstrap_timeouts(reward, terminated, truncated, final_values,
                                        self.cfg.gamma)
        dones = terminated | truncated
        self.storage.add({**self._pending, "rewards": reward, "dones": dones})
        self._pending = {}
        if self._noise is not None and dones.any():  # a new episode starts with fresh noise
            fresh = torch.randn(self._noise.shape, generator=self.generator,
                                device=self.generator.device)
            keep = (~dones).to(self._noise.device).unsqueeze(-1)
            self._noise = torch.where(keep, self._noise, fresh)

    @torch.no_grad()
    def compute_returns(self, last_obs: Obs,
                        last_critic_obs: torch.Tensor | None = None) -> None:
        """GAE over the full rollout, bootstrapped with V(last_obs) [N]."""
        st = self.storage
        if not st.full:
            raise RuntimeError(f"rollout has {st.step} of {st.horizon} steps")
        last_values = self.model.value(last_obs, last_critic_obs)
        adv, ret = compute_gae(st["rewards"], st["values"], st["dones"], last_values,
                               self.cfg.gamma, self.cfg.lam)
        st["returns"] = ret
        if self.cfg.normalize_advantage:
            mean, std = distributed.mean_std(adv)  # every rank's advantages together
            adv = (adv - mean) / (std + 1e-8)
        st["advantages"] = adv

    def update(self) -> dict[str, float]:
        """``epochs`` x ``minibatches`` Adam steps; returns mean losses and diagnostics."""
        cfg, st = self.cfg, self.storage
        if "advantages" not in st:
            raise RuntimeError("update() before compute_returns()")
        sums = {"surrogate": 0.0, "value": 0.0, "approx_kl": 0.0, "clip_fraction": 0.0,
                "grad_norm": 0.0, "grad_clipped": 0.0, "value_grad_norm": 0.0}
        n = 0
        max_norm = cfg.max_grad_norm if cfg.max_grad_norm > 0 else float("inf")
        for _ in range(cfg.epochs):
            kl_before, n_before = sums["approx_kl"], n
            for mb in self._minibatches():
                log_probs, values = self._evaluate(mb)
                surr = surrogate_loss(log_probs, mb["log_probs"], mb["advantages"], cfg.clip)
                v_loss = value_loss(values, mb["values"], mb["returns"],
                                    cfg.clip if cfg.clip_value else None)
                loss = surr + cfg.value_coef * v_loss
                if self.aux_loss is not None:
                    loss = loss + self.aux_loss(self.model)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                distributed.all_reduce_grads(self.model.parameters())
                norms = [torch.nn.utils.clip_grad_norm_(g, max_norm) for g in self._clip_groups]
                grad_norm = norms[0]  # global: every weight; separate: all but the critic's
                self.optimizer.step()
                with torch.no_grad():
                    log_ratio = log_probs - mb["log_probs"]
                    kl = float(((log_ratio.exp() - 1) - log_ratio).mean())
                    sums["approx_kl"] += kl
                    sums["clip_fraction"] += float(((log_ratio.exp() - 1).abs() > cfg.clip)
                                                   .float().mean())
                sums["surrogate"] += float(surr.detach())
                sums["value"] += float(v_loss.detach())
                sums["grad_norm"] += float(grad_norm)
                sums["grad_clipped"] += float(grad_norm > max_norm)
                sums["value_grad_norm"] += float(norms[-1])  # the critic's (global: all)
                n += 1
            if cfg.desired_kl > 0 and n > n_before:  # the epoch's mean KL over every rank:
                epoch_kl = (sums["approx_kl"] - kl_before) / (n - n_before)  # one lr on all
                self._adapt_lr(distributed.mean_scalar(epoch_kl))
        self.model.update_normalizer(st["obs"], st.data.get("critic_obs"))
        st.clear()
        for k in ("returns", "advantages"):
            st.data.pop(k, None)
        out = distributed.mean_over_ranks({k: v / max(n, 1) for k, v in sums.items()})
        out["lr"] = self.lr
        if self.aux_loss is not None:
            out.update(self.aux_loss.end_update())
        return out

    def _minibatches(self):
        """The update's minibatches: shuffled single samples, each field [B, ...]."""
        return self.storage.minibatches(self.cfg.minibatches, self.generator)

    def _evaluate(self, mb: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """(log pi(actions | obs), V) of a minibatch under the current weights, [B] each."""
        mean = self.model.action_mean(mb["obs"])
        log_probs = gaussian_log_prob(mb["actions"], mean, self.model.action_std)
        return log_probs, self.model.value(mb["obs"], mb.get("critic_obs"))

    @torch.no_grad()
    def set_sigma_progress(self, progress: float) -> float:
        """The exploration std at ``progress`` (iteration / iterations) of the run: fixed, or
        linear from ``action_sigma`` to ``action_sigma_final`` when that is > 0; returns it."""
        cfg = self.cfg
        if cfg.action_sigma_final <= 0:
            return float(self.model.action_std.mean())
        p = min(max(float(progress), 0.0), 1.0)
        sigma = cfg.action_sigma + (cfg.action_sigma_final - cfg.action_sigma) * p
        self.model.action_std.fill_(sigma)
        return sigma

    @property
    def lr(self) -> float:
        return float(self.optimizer.param_groups[0]["lr"])

    def _adapt_lr(self, kl: float) -> None:
        """rsl_rl's adaptive rule, once per epoch on the epoch's mean KL (per minibatch, the
        first minibatch's KL of exactly 0 raised the rate before every update): shrink the
        step when the policy moved too far from the one that collected the data, grow it when
        it barely moved."""
        cfg, lr = self.cfg, self.lr
        if kl > 2.0 * cfg.desired_kl:
            lr = max(cfg.lr_min, lr / 1.5)
        elif kl < 0.5 * cfg.desired_kl:
            lr = min(cfg.lr_max, lr * 1.5)
        groups = self.optimizer.param_groups
        for group in groups[:1] if self.cfg.critic_lr > 0 else groups:  # not the critic's
            group["lr"] = lr

    # -- checkpoint state ----------------------------------------------------------------------
    def state_dict(self) -> dict:
        state = {"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                 "generator": self.generator.get_state()}
        if self._noise is not None:  # the AR(1) exploration's state: a resume continues it
            state["noise"] = self._noise.clone()
        return state

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        saved = state["optimizer"]
        n = len(saved["param_groups"])
        if n != len(self.optimizer.param_groups):
            # saved with the critic's lr shared (one group) or apart (two): each weight keeps
            # its moments, the lr of the policy's group carries over (a resume with critic_lr
            # turned on or off)
            if n not in (1, 2):
                raise ValueError(f"a PPO optimizer state with {n} parameter groups: this one "
                                 f"has {len(self.optimizer.param_groups)}")
            saved = convert_optimizer_state(saved, self.optimizer,
                                            param_layout(self.model, split=n == 2))
        self.optimizer.load_state_dict(saved)
        self.generator.set_state(state["generator"])
        self._noise = state.get("noise")
