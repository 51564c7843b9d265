"""Pick a simulation backend by name (the ``sim_backend`` param): ``make_simulator``."""

from __future__ import annotations

import mujoco

from pdc.sim.base import Simulator

BACKENDS = ("cpu", "warp")


def make_simulator(backend: str, model: mujoco.MjModel, num_envs: int, substeps: int = 4,
                   num_threads: int | None = None, device: str | None = None,
                   sleep: bool | None = None, **kwargs) -> Simulator:
    """A ``Simulator`` of ``num_envs`` copies of ``model``.

    ``"cpu"``: ``CpuSimulator`` on ``num_threads`` native threads (None or 0: every CPU).
    ``"warp"``: ``WarpSimulator`` (MuJoCo Warp, the ``warp`` install extra) on ``device``
    (None: the first CUDA GPU, else Warp's CPU device); ``num_threads`` is not used.
    ``sleep``: MuJoCo's sleeping islands on or off (CPU only; None: as the model has it;
    docs/sim.md, "Sleeping").
    Other keyword arguments go to the backend (``max_qvel``; warp: ``nconmax``, ``njmax``).
    """
    if backend == "cpu":
        if device not in (None, "", "cpu"):
            raise ValueError(f"the cpu backend runs on the CPU only, got device {device!r}")
        from pdc.sim.cpu import CpuSimulator
        return CpuSimulator(model, num_envs, substeps=substeps, num_threads=num_threads or None,
                            sleep=sleep, **kwargs)
    if backend == "warp":
        if sleep:
            raise ValueError("sleep is a cpu-backend option: MuJoCo Warp has no sleeping "
                             "islands (set env.sleep: false with sim_backend: warp)")
        from pdc.sim.warp import WarpSimulator
        return WarpSimulator(model, num_envs, substeps=substeps, device=device or None, **kwargs)
    raise ValueError(f"unknown simulation backend {backend!r}; choose one of {list(BACKENDS)}")
