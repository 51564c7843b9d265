"""Learning checks on the mini pipeline's own results (``dvc repro``, the seeds of
params.yaml): in ``make test`` they check the results in the checkout, and ``.ci/run`` runs them
again after its ``make run``, on the results it has just produced.

The state oracle approaches the pre-grasp better than its untrained policy. Acting in the prior's
residual basis on the 32 mini clips (upright starts, the commanded hand's shoulder in front of
its pre-grasp, the pregrasp term paying from 0.5 m, release only after a pick-up), 40
iterations at 64 envs gave 0.517, 0.537 and 0.553 of the untrained mean distance for seeds 0, 1
and 2, and 0.455, 0.511 and 0.539 of its median, both hands brought
(docs/experiments/table-reaches.md). The check asks for 0.8 of both.

The stereo policy, from pixels and proprioception, approaches better than its untrained policy.
In the same action space as the oracle (its exploration std annealed 1.0 -> 0.5), from the same
starts and reward, 30 iterations at 32 envs (30,720 samples) gave 0.766, 0.707 and 0.850 of the
untrained mean distance for seeds 0, 1 and 2, and 0.704, 0.674 and 0.906 of its median. The
check asks for 0.85 of both; seed 2's median misses: the policy learns one hand at this budget.

The imitator: the mini train_imitator run tracks the clips better than the same config
untrained, with healthy PPO updates (a KL near the usual 0.01-0.05, the clip rarely acting, the
lr constant as PHC's, gradients mostly under the clip, exploration of 0.02-0.05 rad on the PD
targets). Breaks if PPO freezes (the lr pinned at 1e-6: no change at all) or surviving stops
paying.

The distillation margin: the PULSE-X student tracks the 32 mini clips within 0.10 of its
teacher's success and 25 mm of its E_mpjpe. From the mini teacher (150 PPO iterations, success
0.281), 300 DAgger iterations with the lr annealed 5e-4 -> 5e-5 and the weights' moving average
exported (``dagger.ema: 0.95``) gave success gaps of 0.063, 0 and 0.063 and E_mpjpe gaps of 5.3,
5.2 and 4.7 mm for seeds 0, 1 and 2 (docs/experiments/student-moving-average.md).

The planner: ``plan_demos`` picks an object up in the mini pipeline, where the oracle's untrained
policy (the prior's mean action) picks up none (docs/experiments/planner-grasps.md).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
# trained / untrained pre-grasp distance at contact start, at most: mean, median; per stage
# (tabletop_state: the state oracle; tabletop_stereo: the visual policy)
MARGIN = {"tabletop_state": {"d_pre": 0.8, "d_med": 0.8},
          "tabletop_stereo": {"d_pre": 0.85, "d_med": 0.85}}

# the student against its teacher, at most: success gap, E_mpjpe gap in mm
PRIOR_MARGIN = {"success_gap": 0.10, "mpjpe_gap_mm": 25.0}


def _row(name: str) -> dict:
    path = ROOT / "metrics" / f"{name}.json"
    if not path.is_file():
        pytest.skip(f"{path.relative_to(ROOT)} not generated yet (dvc repro)")
    return json.loads(path.read_text())


@pytest.mark.parametrize("column", ["d_pre", "d_med"])
@pytest.mark.parametrize("stage", sorted(MARGIN))
def test_the_policy_approaches_better_than_untrained(stage, column):
    """The state oracle and the stereo policy (from pixels and proprioception) bring the
    commanded hand nearer its pre-grasp at contact start than their untrained policies."""
    trained, untrained = _row(stage), _row(f"{stage}_untrained")
    assert trained[column] <= MARGIN[stage][column] * untrained[column], (trained, untrained)


@pytest.mark.parametrize("figure", sorted(PRIOR_MARGIN))
def test_the_prior_tracks_within_the_margin_of_its_teacher(figure):
    """The distilled prior's student follows the mini clips nearly as well as the imitator it
    was distilled from (a float's rounding of room: 3 clips of 32 is 0.09375)."""
    details = _row("pulse_x_details")
    assert details[figure] <= PRIOR_MARGIN[figure] + 1e-9, {
        k: details[k] for k in ("success_rate", "mpjpe_mm", "success_gap", "mpjpe_gap_mm")}


def test_the_imitator_tracks_better_than_untrained_with_healthy_updates():
    details = _row("phc_x_details")
    u = details["untrained"]
    assert details["mpjpe_mm"] < u["mpjpe_mm"] - 2.0, (details["mpjpe_mm"], u["mpjpe_mm"])
    assert details["g_mpjpe_mm"] < u["g_mpjpe_mm"] - 2.0, (details["g_mpjpe_mm"],
                                                           u["g_mpjpe_mm"])
    assert details["success_rate"] > u["success_rate"], (details["success_rate"],
                                                         u["success_rate"])
    assert 0.02 < details["exploration_sigma_rad"]["median"] < 0.05  # rad on the PD targets
    path = ROOT / "metrics" / "phc_x_train.csv"
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == details["iterations"], (len(rows), details["iterations"])
    kl = sorted(float(r["loss/approx_kl"]) for r in rows)
    assert 0.005 < kl[len(kl) // 2] < 0.08, kl[len(kl) // 2]
    assert max(float(r["loss/clip_fraction"]) for r in rows[5:]) < 0.5
    lr = yaml.safe_load((ROOT / "params.yaml").read_text())["train_imitator"]["ppo"]["lr"]
    assert {float(r["loss/lr"]) for r in rows} == {lr}  # constant, as the mini params say
    assert sum(float(r["loss/grad_clipped"]) for r in rows) / len(rows) < 0.5


def test_the_planner_picks_up_what_the_prior_alone_does_not():
    """The planned demonstrations lift an object with the commanded hand (5 cm, held) in some
    episode, where the prior's mean action (the untrained oracle) lifts none."""
    planned, untrained = _row("plan_demos"), _row("tabletop_state_untrained")
    assert untrained["pick"] == 0.0, untrained
    assert planned["kept"] >= 4 and planned["pick"] > 0.0, planned
