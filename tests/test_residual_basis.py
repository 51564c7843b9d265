"""The residual basis (``pdc.envs.residual_basis``): a task policy acting in the directions and
sizes of the latent residuals the prior's encoder uses on the motion data."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from pdc.envs import residual_basis as RB
from pdc.envs.latent import IMITATION_GOAL_DIM, PROPRIO_DIM, LatentActions
from pdc.models.pulse import Pulse, PulseConfig, save_pulse

CFG = PulseConfig(latent_dim=8, encoder_hidden=(32,), decoder_hidden=(32, 16),
                  prior_hidden=(16,))


def test_the_basis_holds_the_residuals_principal_directions_and_sizes():
    rng = np.random.default_rng(0)
    # residuals along two known directions, sizes 3 and 1, plus a little noise elsewhere
    u = np.linalg.qr(rng.normal(size=(8, 8)))[0]
    deltas = (3.0 * rng.normal(size=(4000, 1)) * u[:, 0] + 1.0 * rng.normal(size=(4000, 1))
              * u[:, 1] + 0.05 * rng.normal(size=(4000, 8)))
    b = RB.basis_of(deltas)
    assert b["vectors"].shape == (8, 8) and b["scales"].shape == (8,)
    assert b["scales"][0] == pytest.approx(3.0, rel=0.05)
    assert b["scales"][1] == pytest.approx(1.0, rel=0.05)
    assert float(b["scales"][2]) < 0.07  # the rest is the noise
    assert abs(float(b["vectors"][0] @ torch.tensor(u[:, 0], dtype=torch.float32))) > 0.999
    assert float(b["explained"][1]) > 0.99 and float(b["explained"][-1]) == pytest.approx(1.0)
    # the rows are orthonormal, so the full basis reproduces the second moment
    m = (b["scales"][:, None] * b["vectors"]).double()
    np.testing.assert_allclose((m.T @ m).numpy(), deltas.T @ deltas / len(deltas), atol=1e-4)
    with pytest.raises(ValueError, match="need"):
        RB.basis_of(np.zeros((1, 8)))


def _folder(tmp_path, seed=0):
    m = Pulse(PROPRIO_DIM, IMITATION_GOAL_DIM, 153, CFG, torch.Generator().manual_seed(seed))
    with torch.no_grad():
        m.prior[-1].bias.uniform_(-1, 1, generator=torch.Generator().manual_seed(1))
    save_pulse(tmp_path, m, {"pulse": {"action_scale": 1.0}})
    return m


def test_latent_actions_in_the_basis_are_the_residual_along_it(tmp_path):
    m = _folder(tmp_path)
    rng = np.random.default_rng(1)
    deltas = rng.normal(size=(500, 8)) * np.array([4, 2, 1, 0.5, 0.2, 0.1, 0.1, 0.1])
    b = RB.basis_of(deltas)
    torch.save({**b, "steps": 500, "clips": 1,
                "pulse_sha256": RB._sha256(tmp_path / "pulse.pt")}, tmp_path / RB.FILE)
    latent = LatentActions.load(tmp_path, basis=3)
    assert latent.latent_dim == 3 and latent.basis.shape == (3, 8)
    raw = LatentActions.load(tmp_path)
    prop, a = torch.randn(5, PROPRIO_DIM), torch.randn(5, 3)
    z = a @ (b["scales"][:3, None] * b["vectors"][:3])
    torch.testing.assert_close(latent.actions(prop, a), raw.actions(prop, z))
    # a = 0 is still the prior's mean; the unit action is a typical residual in size
    torch.testing.assert_close(latent.actions(prop, torch.zeros(5, 3)),
                               raw.actions(prop, torch.zeros(5, 8)))
    assert float(latent.basis[0].norm()) == pytest.approx(float(b["scales"][0]), rel=1e-5)
    with pytest.raises(ValueError, match="latent 3"):
        latent.actions(prop, torch.zeros(5, 8))
    with pytest.raises(ValueError, match="must be 1..8"):
        LatentActions.load(tmp_path, basis=9)


def test_a_missing_or_stale_basis_is_refused_naming_the_file(tmp_path):
    _folder(tmp_path)
    with pytest.raises(ValueError, match=r"residual_basis\.pt: missing.*python -m "
                                         r"pdc\.envs\.residual_basis"):
        LatentActions.load(tmp_path, basis=4)
    b = RB.basis_of(np.random.default_rng(0).normal(size=(50, 8)))
    torch.save({**b, "pulse_sha256": RB._sha256(tmp_path / "pulse.pt")}, tmp_path / RB.FILE)
    LatentActions.load(tmp_path, basis=4)
    _folder(tmp_path, seed=5)  # a new prior in the same folder
    with pytest.raises(ValueError, match="another pulse.pt"):
        LatentActions.load(tmp_path, basis=4)
