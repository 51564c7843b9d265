"""The two array kinds a task step computes in (docs/gpu_backend.md): NumPy on the
host (the C backend's fast path) or torch tensors on the simulator's device
(``device_resident``), with the same functions (the array API)."""

from __future__ import annotations

import numpy as np
import torch


def host(x) -> np.ndarray:
    """A NumPy array or a tensor (any device) as a NumPy array (the array itself on the
    host)."""
    return x.detach().cpu().numpy() if torch.is_tensor(x) else np.asarray(x)


def as_tensor(x, dtype=None) -> torch.Tensor:
    """A NumPy array (wrapped, as ``torch.from_numpy``) or a tensor (kept on its device), cast
    to the NumPy ``dtype`` when given."""
    if torch.is_tensor(x):
        return x if dtype is None else x.to(torch.from_numpy(np.zeros(0, dtype)).dtype)
    return torch.from_numpy(x if dtype is None else x.astype(dtype))


def to_task(x, resident: bool, sim):
    """A host array in the kind the step's math runs on: itself (NumPy) unless ``resident``,
    else a tensor on ``sim.torch_device`` (floats in ``sim.torch_dtype``)."""
    if not resident:
        return x
    t = torch.as_tensor(np.asarray(x), device=sim.torch_device)
    return t.to(sim.torch_dtype) if t.is_floating_point() else t


class DeviceArrays:
    """Where an env's step math runs (``device_resident``): the host (NumPy) or the
    simulator's device (torch). Needs ``self.sim``; sets ``device_resident`` and ``device``."""

    def _init_device(self, resident: bool) -> None:
        self.device_resident = bool(resident)
        self.device = self.sim.torch_device if self.device_resident else torch.device("cpu")

    def _to_task(self, x):
        """A host array in the kind the step's math runs on (``to_task``)."""
        return to_task(x, self.device_resident, self.sim)

    def _state(self):
        """The simulator's state in the task's array kind."""
        return self.sim.torch_state() if self.device_resident else self.sim.state()
