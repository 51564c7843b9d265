"""How far one update moves the policy at a given learning rate: the KL probe (docs/rl.md).

``kl_by_lr(ppo, lrs)`` takes a PPO whose storage holds a collected rollout (after
``compute_returns``) and runs the same update (``epochs`` x ``minibatches`` Adam steps, the
same minibatch order) once per learning rate from the same weights, optimiser state and
data, with the lr held fixed (no adaptation); it returns each update's mean approximate KL,
clip fraction and gradient norms, and leaves the PPO exactly as it found it (weights,
observation normaliser, optimiser, generator, storage). ``lr_for_kl(rows, kl)`` reads off the
rate whose update reaches a KL (log-log interpolation between the probed rates).

It answers the checklist's first question from a checkpoint instead of a guess: when the
adaptive rule holds the lr at its floor, is that because a step at the floor still moves the
policy too far (then the floor is the setup's fault), or because the KL does not respond to
the lr at all (then something other than the step moves the policy)?
"""

from __future__ import annotations

import copy
import dataclasses
import math


def kl_by_lr(ppo, lrs) -> list[dict[str, float]]:
    """One fixed-lr update per rate of ``lrs`` from the same state; their diagnostics."""
    if ppo.sequence_update:
        raise TypeError("kl_by_lr probes the feed-forward PPO; a recurrent policy's update "
                        "keeps hidden states beside the storage")
    if "advantages" not in ppo.storage:
        raise RuntimeError("kl_by_lr needs a collected rollout (compute_returns first)")
    lrs = [float(lr) for lr in lrs]
    if not lrs or any(lr < 0 or not math.isfinite(lr) for lr in lrs):
        raise ValueError(f"learning rates must be finite and >= 0, got {lrs}")
    st = ppo.storage
    saved = {"model": copy.deepcopy(ppo.model.state_dict()),
             "optimizer": copy.deepcopy(ppo.optimizer.state_dict()),
             "generator": ppo.generator.get_state(), "cfg": ppo.cfg,
             "data": {k: v.clone() for k, v in st.data.items()}, "step": st.step}

    def restore():
        ppo.model.load_state_dict(saved["model"])
        ppo.optimizer.load_state_dict(copy.deepcopy(saved["optimizer"]))
        ppo.generator.set_state(saved["generator"])
        ppo.cfg = saved["cfg"]
        st.data = {k: v.clone() for k, v in saved["data"].items()}
        st.step = saved["step"]

    rows = []
    try:
        for lr in lrs:
            restore()
            ppo.cfg = dataclasses.replace(saved["cfg"], desired_kl=0.0)
            for group in ppo.optimizer.param_groups:
                group["lr"] = lr
            out = ppo.update()
            rows.append({"lr": lr, "approx_kl": out["approx_kl"],
                         "clip_fraction": out["clip_fraction"], "grad_norm": out["grad_norm"],
                         "value_grad_norm": out["value_grad_norm"]})
    finally:
        restore()
    return rows


def explained_variance(ppo) -> float:
    """1 - Var(returns - values) / Var(returns) over the collected rollout in ``ppo``'s
    storage (after ``compute_returns``): the share of the returns' variance the critic's
    values account for (1: all of it; 0 or less: no better than their mean)."""
    st = ppo.storage.data
    if "returns" not in st:
        raise RuntimeError("explained_variance needs a collected rollout (compute_returns first)")
    ret, val = st["returns"].flatten().double(), st["values"].flatten().double()
    var = float(ret.var())
    return float("nan") if var == 0.0 else 1.0 - float((ret - val).var()) / var


def lr_for_kl(rows: list[dict[str, float]], kl: float) -> float | None:
    """The rate whose update reaches ``kl``: log-log between the two probed rates around it
    (rates > 0 with a KL > 0); None where no two probed rates bracket it."""
    pts = sorted((r["lr"], r["approx_kl"]) for r in rows if r["lr"] > 0 and r["approx_kl"] > 0)
    for (lr0, kl0), (lr1, kl1) in zip(pts, pts[1:]):
        if min(kl0, kl1) <= kl <= max(kl0, kl1) and kl0 != kl1:
            f = (math.log(kl) - math.log(kl0)) / (math.log(kl1) - math.log(kl0))
            return float(math.exp(math.log(lr0) + f * (math.log(lr1) - math.log(lr0))))
    return None
