"""Typed configs of the PPO learner, the training runner and the MLP actor-critic.

Build each with ``pdc.config.from_dict(cls, params_section)``; unknown keys raise. Defaults are
mini-scale values; docs/rl.md lists the paper-scale values beside them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class PPOConfig:
    horizon: int = 32               # T: steps collected per env per iteration
    gamma: float = 0.99             # discount
    lam: float = 0.95               # GAE lambda
    clip: float = 0.2               # surrogate ratio clip epsilon
    clip_value: bool = False        # clip the value update to +-clip around the rollout value
                                    # (off, as PHC's rl_games config: returns of a few hundred
                                    # against a clip of 0.2 freeze the critic)
    lr: float = 3e-4                # Adam learning rate (paper PHC-X: 2e-5)
    epochs: int = 5                 # passes over the rollout per update
    minibatches: int = 4            # minibatches per epoch (over T * N samples)
    value_coef: float = 1.0         # weight of the value loss
    max_grad_norm: float = 50.0     # global gradient-norm clip (<= 0 disables); PHC's 50: a
                                    # guard against spikes, not a clip of every step
    grad_clip: str = "global"       # global: one norm over every weight; separate: the critic's
                                    # weights and the rest each clipped to max_grad_norm (a
                                    # value loss that grows with the returns then no longer
                                    # scales the policy's step down; docs/rl.md)
    action_sigma: float = 0.05      # fixed Gaussian action std (paper PHC-X: 0.05)
    action_sigma_final: float = 0.0  # 0: the std stays action_sigma; > 0: it goes linearly
                                    # from action_sigma at iteration 0 to this at the run's
                                    # last iteration (set before each rollout, so a resumed
                                    # run continues the schedule; docs/rl.md)
    noise_correlation: float = 0.0  # 0: white exploration noise (PPO's); beta in (0, 1): each
                                    # env's noise is AR(1), eps_t = beta eps_t-1 +
                                    # sqrt(1 - beta^2) xi_t (still N(0, 1) per step, the
                                    # log-probs unchanged; correlation time 1 / (1 - beta)
                                    # steps), restarted at every episode end (docs/rl.md)
    normalize_obs: bool = True      # running mean/var observation normaliser
    obs_clip: float = 5.0           # normalised observations are clipped to +-obs_clip
    normalize_advantage: bool = True  # zero-mean unit-std advantages over the whole rollout
    desired_kl: float = 0.0         # 0: a constant lr (PHC's); > 0: adapt lr after each epoch
                                    # to keep that epoch's mean KL near this (summed over action
                                    # dimensions: with a small fixed sigma in many dimensions a
                                    # target of 0.01 may be out of reach; the runner warns when
                                    # the lr sits at a bound, docs/rl.md)
    lr_min: float = 1e-6            # bounds of the adapted learning rate
    lr_max: float = 1e-2
    critic_lr: float = 0.0          # 0: the critic steps at the policy's lr (adapted with it);
                                    # > 0: the critic's weights (the model's ``critic``) are their
                                    # own Adam group at this constant lr, and the adapted lr
                                    # steps the policy alone (docs/rl.md)
    seq_len: int = 16               # recurrent policies: BPTT chunk length, divides horizon;
                                    # minibatches then split the horizon / seq_len * N chunks


@dataclass
class RunnerConfig:
    iterations: int = 50            # total PPO iterations (a resumed run continues up to this)
    save_every: int = 10            # checkpoint every K iterations (and always at the end)
    keep_checkpoints: int = 3       # newest checkpoints kept in the folder
    log_every: int = 1              # TensorBoard + history row every K iterations
    seed: int = 0                   # seeds the learner's generator (sampling, minibatches)
    progress: bool = True           # tqdm bar over iterations
    update_threads: int = 0         # torch intra-op threads for the update alone (0: as the
                                    # process has them); the simulator's threads idle meanwhile
    warn_after: int = 5             # warn when the lr sits at a bound of the adaptive schedule,
                                    # or the clip fraction stays above 0.5, this many iterations


@dataclass
class MLPConfig:
    actor_hidden: tuple[int, ...] = (256, 256)
    critic_hidden: tuple[int, ...] = (256, 256)
    activation: str = "silu"        # silu | elu | relu | tanh
