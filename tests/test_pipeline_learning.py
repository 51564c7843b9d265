"""Learning checks on the mini pipeline's own results (``dvc repro``, the seeds of
params.yaml): in ``make test`` they check the results in the checkout, and ``.ci/run`` runs them
again after its ``make run``, on the results it has just produced.

Issue 7's remaining check: the state oracle approaches the pre-grasp better than its untrained
policy. Acting in the prior's residual basis on the 32 mini clips (upright starts, the
commanded hand's shoulder in front of its pre-grasp, the pregrasp term paying from 0.5 m,
release only after a pick-up), 40 iterations at 64 envs (the mini params) gave, through the
mini prior, 0.517, 0.537 and 0.553 of the untrained mean distance for seeds 0, 1 and 2, and
0.455, 0.511 and 0.539 of its median, both hands brought (docs/prior.md, "Issue 18,
eighteenth session"); through the eleventh session's prior 0.798, 0.753 and 0.733 (seeds 0-2),
medians 0.800, 0.668 and 0.732. The check asks for issue 18's 0.8 of both (0.85 until the
eighteenth session). (The tenth session's params, spawned anywhere in the region: 0.75, 0.83,
0.82 and 0.84, 0.86, 0.90.)

Issue 8's learning check (issue 19): the stereo policy, from pixels and proprioception, approaches
better than its untrained policy. In the same action space as the oracle (the residual basis, its
exploration std annealed 1.0 -> 0.5), from the same starts and reward, 30 iterations at 32 envs
(30,720 samples) through the mini prior (300 DAgger iterations, the weights' moving average)
gave 0.766, 0.707 and 0.850 of the untrained mean distance for seeds 0, 1 and 2, and 0.704,
0.674 and 0.906 of its median (docs/prior.md, "Issue 18, eighteenth session"). The check asks
for 0.85 of both; seed 2's median misses: the policy learns one hand at this budget. (At a fixed
std of 1.0 through the same prior: 0.885. The old mini run, in the raw latent at sigma 0.36 from
the region's spawn, 6,144 samples: 0.98 and 1.00; it did not learn.)

The imitator (issue 17): the mini train_imitator run tracks the clips better than the same
config untrained, with healthy PPO updates (a KL near the usual 0.01-0.05, the clip rarely
acting, the lr constant as PHC's, gradients mostly under the clip, exploration of 0.02-0.05 rad
on the PD targets). Breaks if PPO freezes again (the lr pinned at 1e-6: no change at all) or
surviving stops paying. (Until the seventeenth session a 60-iteration training inside
``make test`` checked the same; 154 s of it, on the test fixture's clips.)

Issue 18's distillation margin: the PULSE-X student tracks the 32 mini clips within 0.10 of its
teacher's success and 25 mm of its E_mpjpe. From the mini teacher (150 PPO iterations, success
0.281), 300 DAgger iterations with the lr annealed 5e-4 -> 5e-5 and the weights' moving average
exported (``dagger.ema: 0.95``) gave success gaps of 0.063, 0 and 0.063 and E_mpjpe gaps of 5.3,
5.2 and 4.7 mm for seeds 0, 1 and 2 (docs/prior.md, "Issue 18, seventeenth session"); without
the average one seed in three missed (0.125), as did 200 iterations (0.125 at seed 0).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
# trained / untrained pre-grasp distance at contact start, at most: mean, median; per stage
# (tabletop_state: the state oracle, issue 7; tabletop_stereo: the visual policy, issue 8)
MARGIN = {"tabletop_state": {"d_pre": 0.8, "d_med": 0.8},  # issue 18's CI figure
          "tabletop_stereo": {"d_pre": 0.85, "d_med": 0.85}}

# the student against its teacher, at most (issue 18): success gap, E_mpjpe gap in mm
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
