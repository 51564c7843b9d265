"""Warnings for a PPO run that has stopped learning for a reason the losses show.

Two signs, each over ``warn_after`` consecutive iterations:

- the learning rate sits at a bound of the adaptive schedule (``lr_min`` or ``lr_max``): the KL
  target cannot be met, so the rate has frozen (with a fixed sigma of 0.05 in 153 dimensions a
  target of 0.01 is out of reach, and the rate pins at ``lr_min``);
- the clip fraction stays above 0.5: most samples leave the trust region in every update, the
  steps are too large for the action noise.

``HealthMonitor.check(losses)`` returns the warnings due this iteration (each once per streak)
and ``flags`` 0/1 per sign, which the runner logs as ``health/<sign>`` scalars and CSV columns.
"""

from __future__ import annotations

from pdc.rl.config import PPOConfig

CLIP_FRACTION_LIMIT = 0.5


class HealthMonitor:
    def __init__(self, ppo_cfg: PPOConfig, warn_after: int):
        self.cfg, self.warn_after = ppo_cfg, max(int(warn_after), 1)
        self.streak = {"lr_at_bound": 0, "clip_fraction_high": 0}

    def signs(self, losses: dict[str, float]) -> dict[str, bool]:
        """Which signs this update's losses show."""
        cfg, lr = self.cfg, losses.get("lr", self.cfg.lr)
        at_bound = cfg.desired_kl > 0 and (lr <= cfg.lr_min * (1 + 1e-6)
                                           or lr >= cfg.lr_max * (1 - 1e-6))
        return {"lr_at_bound": bool(at_bound),
                "clip_fraction_high": losses.get("clip_fraction", 0.0) > CLIP_FRACTION_LIMIT}

    def check(self, losses: dict[str, float]) -> tuple[list[str], dict[str, float]]:
        """(warnings due now, {"health/<sign>": 0 or 1}) after one update."""
        warnings = []
        signs = self.signs(losses)
        for name, on in signs.items():
            self.streak[name] = self.streak[name] + 1 if on else 0
            if self.streak[name] == self.warn_after:
                warnings.append(self._message(name, losses))
        return warnings, {f"health/{k}": float(v) for k, v in signs.items()}

    def _message(self, name: str, losses: dict[str, float]) -> str:
        n = self.warn_after
        if name == "lr_at_bound":
            return (f"the learning rate has sat at a bound of the adaptive schedule "
                    f"({losses.get('lr'):.3g}; lr_min {self.cfg.lr_min:g}, lr_max "
                    f"{self.cfg.lr_max:g}) for {n} iterations: approx. KL "
                    f"{losses.get('approx_kl', float('nan')):.3g} against desired_kl "
                    f"{self.cfg.desired_kl:g}. Use a constant lr (desired_kl: 0) or a target "
                    "the action noise can reach (docs/rl.md)")
        return (f"the clip fraction has stayed above {CLIP_FRACTION_LIMIT} for {n} iterations "
                f"({losses.get('clip_fraction', float('nan')):.2f} now, approx. KL "
                f"{losses.get('approx_kl', float('nan')):.3g}): the updates move the policy far "
                "past the clip; lower the lr or raise action_sigma (docs/rl.md)")
