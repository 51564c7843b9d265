"""Training across processes with torch.distributed (started by torchrun): data-parallel PPO and
DAgger. Every rank runs the same loop on its own envs; this module is the little they share.

    with distributed.process_group(backend="auto"):  # init from torchrun's env vars, or nothing
        seed = distributed.rank_seed(cfg.seed)   # env / sampling RNGs: seed + rank
        ...                                      # model init: the same cfg.seed on every rank
        loss.backward(); distributed.all_reduce_grads(model.parameters()); clip; step

What is synchronised (docs/distributed.md), each call a no-op in one process (world size 1),
so a single-process run computes exactly what it did before this module existed:
  - gradients: averaged over ranks after ``backward`` and before clipping and the step
    (``all_reduce_grads``), so every rank takes the same Adam step from the same weights;
  - the approximate KL behind the adaptive learning rate (``mean_scalar``), so every rank keeps
    the same lr; advantage normalisation uses the global mean and std (``mean_std``);
  - observation-normaliser statistics: ``RunningNorm.update`` folds in the moments of every
    rank's batch (``moments``), so the statistics stay identical on all ranks;
  - the starting weights and buffers are broadcast from rank 0 (``broadcast_module``).
Rank 0 alone writes TensorBoard, the history CSV, the shared checkpoint, model folders and
metrics (``is_main``); every rank writes its own env / RNG state beside each checkpoint
(``pdc.rl.checkpoint.save_checkpoint``).

Backends: ``gloo`` on CPU, ``nccl`` on GPU; ``auto`` is ``gloo`` without CUDA and
``cpu:gloo,cuda:nccl`` with it (each collective picks the backend of its tensors' device, and
the learners here may keep their tensors on the CPU).
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import os
import shlex
import sys
import functools
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

import torch
import torch.distributed as dist

# Rank 0 evaluates and writes the model folder alone while the others wait in a collective (or
# have left); the default 30 min could cut a paper-scale evaluation short.
TIMEOUT = datetime.timedelta(hours=2)
BACKENDS = ("auto", "gloo", "nccl")


# -- who am I ---------------------------------------------------------------------------------
def launched() -> bool:
    """True inside a torchrun worker (it sets LOCAL_RANK and WORLD_SIZE)."""
    return "LOCAL_RANK" in os.environ and "WORLD_SIZE" in os.environ


def active() -> bool:
    """A process group of more than one rank is up."""
    return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


def world_size() -> int:
    return dist.get_world_size() if active() else 1


def rank() -> int:
    return dist.get_rank() if active() else 0


def local_rank() -> int:
    return int(os.environ.get("LOCAL_RANK", 0)) if active() else 0


def is_main() -> bool:
    return rank() == 0


def rank_seed(seed: int) -> int:
    """The seed of this rank's env, simulation and sampling RNGs: ``seed + rank`` (rank 0, and
    so a one-process run, keeps ``seed``). Model initialisation keeps ``seed`` on every rank."""
    return int(seed) + rank()


def sim_threads(num_threads: int) -> int | None:
    """Simulation threads of this rank: ``num_threads`` if set, else (0) None (the simulator's
    default, every CPU) in one process, and this node's CPUs shared out among its ranks under
    torchrun (8 ranks on a 64-core node: 8 threads each, not 64)."""
    if num_threads > 0 or not active():
        return num_threads or None
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cpus = os.cpu_count() or 1
    return max(1, cpus // int(os.environ.get("LOCAL_WORLD_SIZE", world_size())))


def sim_device(backend: str, device: str = "") -> str:
    """The simulation / render device of this rank: ``device`` when set; else, for the warp
    backend under torchrun on a CUDA machine, ``cuda:<local rank>`` (one GPU per rank); else
    empty (the backend's default)."""
    if device or backend != "warp":
        return device
    return f"cuda:{local_rank()}" if active() and torch.cuda.is_available() else ""


def rank_config(cfg):
    """A training stage's config as this rank builds its envs from it: ``seed`` + rank and the
    simulation threads shared out (``sim_threads``); the same ``cfg`` in one process. The
    model keeps being initialised from ``cfg.seed``."""
    if not active():
        return cfg
    return dataclasses.replace(cfg, seed=rank_seed(cfg.seed),
                               num_threads=sim_threads(cfg.num_threads) or 0)


# -- the process group ------------------------------------------------------------------------
def resolve_backend(name: str = "auto") -> str:
    if name not in BACKENDS:
        raise ValueError(f"dist_backend {name!r}: expected one of {', '.join(BACKENDS)}")
    if name == "auto":
        return "cpu:gloo,cuda:nccl" if torch.cuda.is_available() else "gloo"
    return name


@contextmanager
def process_group(backend: str = "auto") -> Iterator[None]:
    """Join the process group torchrun describes (RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR,
    MASTER_PORT), and leave it at the end; outside torchrun, or with one rank, do nothing."""
    backend = resolve_backend(backend)
    if not launched() or int(os.environ["WORLD_SIZE"]) <= 1 or dist.is_initialized():
        yield
        return
    if "nccl" in backend:
        torch.cuda.set_device(int(os.environ["LOCAL_RANK"]))
    dist.init_process_group(backend, timeout=TIMEOUT)
    try:
        yield
    finally:
        dist.destroy_process_group()


def training_process(fn):
    """Decorate a training stage's work ``fn(cfg, ...)``: run it inside ``process_group(cfg.
    dist_backend)`` with torch's global generator seeded ``rank_seed(cfg.seed)`` and, when
    ``cfg.torch_threads`` > 0, that many intra-op threads. One process: just those two."""
    @functools.wraps(fn)
    def run(cfg, *args, **kwargs):
        with process_group(cfg.dist_backend):
            torch.manual_seed(rank_seed(cfg.seed))
            if cfg.torch_threads > 0:
                torch.set_num_threads(cfg.torch_threads)
            return fn(cfg, *args, **kwargs)
    return run


def maybe_relaunch(nproc: int, script: str | Path, argv: list[str] | None = None) -> None:
    """Replace this process by ``torchrun --standalone --nproc-per-node=nproc script argv`` when
    ``nproc`` > 1 and it is not a torchrun worker already (so a stage asked for N processes by
    its params starts them itself; under a torchrun started by hand it just runs). Returns
    only when there is nothing to do. ``argv``: the script's arguments (default
    ``sys.argv[1:]``). The environment variable ``PDC_TORCHRUN_ARGS`` (e.g. ``--nnodes=2
    --node-rank=0 --master-addr=head --master-port=29500``) replaces ``--standalone``: several
    machines, each running the same stage command (docs/distributed.md)."""
    extra = shlex.split(os.environ.get("PDC_TORCHRUN_ARGS", ""))
    if (nproc <= 1 and not extra) or launched():
        return
    argv = sys.argv[1:] if argv is None else list(argv)
    cmd = [sys.executable, "-m", "torch.distributed.run", *(extra or ["--standalone"]),
           f"--nproc-per-node={max(int(nproc), 1)}", str(script), *argv]
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # torchrun's default, without its banner
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(sys.executable, cmd)


def assert_same(value, what: str) -> None:
    """Raise on every rank unless every rank holds the same (picklable) ``value``: e.g. the
    iteration each resumed from (a checkpoint folder that not every rank sees)."""
    if not active():
        return
    gathered: list = [None] * world_size()
    dist.all_gather_object(gathered, value)
    if any(v != gathered[0] for v in gathered):
        raise RuntimeError(f"ranks disagree on {what}: {gathered} (is the checkpoint folder on "
                           "a file system every node shares?)")


def barrier() -> None:
    if active():
        dist.barrier()


# -- collectives (every rank must call them, in the same order) -------------------------------
def broadcast_module(module: torch.nn.Module) -> None:
    """Rank 0's parameters and buffers on every rank (in place)."""
    if not active():
        return
    with torch.no_grad():
        for t in [*module.parameters(), *module.buffers()]:
            dist.broadcast(t.data, src=0)


def all_reduce_grads(params: Iterable[torch.nn.Parameter]) -> None:
    """Average the gradients over ranks, in one flat all-reduce (call after ``backward``,
    before clipping and ``optimizer.step``). Every rank has the same graph, so the same
    parameters carry a gradient."""
    if not active():
        return
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return
    flat = torch.cat([g.reshape(-1) for g in grads])
    dist.all_reduce(flat)
    flat /= world_size()
    offset = 0
    for g in grads:
        g.copy_(flat[offset:offset + g.numel()].view_as(g))
        offset += g.numel()


def mean_scalar(x: float) -> float:
    """The mean of ``x`` over ranks (float64)."""
    if not active():
        return x
    t = torch.tensor([x], dtype=torch.float64)
    dist.all_reduce(t)
    return float(t) / world_size()


def mean_std(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and (unbiased) std of every rank's ``x`` together, as 0-d tensors of x's dtype:
    what ``x.mean()``, ``x.std()`` give over the concatenation (exactly those in one
    process)."""
    if not active():
        return x.mean(), x.std()
    n, s = _sum_over_ranks(torch.stack([torch.tensor(float(x.numel()), dtype=torch.float64),
                                        x.double().sum().cpu()]))
    mean = s / n
    ss = _sum_over_ranks((x.double() - mean.to(x.device)).square().sum().cpu().reshape(1))[0]
    std = torch.sqrt(ss / max(float(n) - 1.0, 1.0))
    return mean.to(x), std.to(x)


def moments(x: torch.Tensor) -> tuple[float, torch.Tensor, torch.Tensor]:
    """(count, mean [D], population var [D]) of the rows ``x`` [n, D] of every rank together,
    float64, in two all-reduces (sums, then squared deviations about the global mean); in one
    process ``x.mean(0)`` and ``x.var(0, unbiased=False)``."""
    x = x.to(torch.float64)
    dim = x.shape[1]
    if not active():
        if x.shape[0] == 0:
            return 0.0, torch.zeros(dim, dtype=torch.float64), torch.zeros(dim, dtype=torch.float64)
        return float(x.shape[0]), x.mean(0), x.var(0, unbiased=False)
    head = torch.cat([torch.tensor([float(x.shape[0])], dtype=torch.float64),
                      x.sum(0).cpu()])
    head = _sum_over_ranks(head)
    n = float(head[0])
    if n == 0:
        return 0.0, torch.zeros(dim, dtype=torch.float64), torch.zeros(dim, dtype=torch.float64)
    mean = head[1:] / n
    m2 = _sum_over_ranks((x - mean.to(x.device)).square().sum(0).cpu())
    return n, mean.to(x.device), (m2 / n).to(x.device)


def sum_over_ranks(acc: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
    """Per key, (sum, count) added up over ranks (keys any rank has; for logging)."""
    if not active():
        return acc
    gathered: list = [None] * world_size()
    dist.all_gather_object(gathered, acc)
    out: dict[str, list[float]] = {}
    for part in gathered:
        for key, (s, c) in part.items():
            tot = out.setdefault(key, [0.0, 0.0])
            tot[0] += s
            tot[1] += c
    return {k: (s, c) for k, (s, c) in out.items()}


def mean_over_ranks(values: dict[str, float]) -> dict[str, float]:
    """Per key, the mean over ranks of the finite values (for logging losses)."""
    if not active():
        return values
    gathered: list = [None] * world_size()
    dist.all_gather_object(gathered, values)
    out = {}
    for key in gathered[0]:
        vals = [p[key] for p in gathered if key in p and not math.isnan(p[key])]
        out[key] = sum(vals) / len(vals) if vals else math.nan
    return out


def _sum_over_ranks(t: torch.Tensor) -> torch.Tensor:
    dist.all_reduce(t)
    return t


__all__ = ["active", "all_reduce_grads", "assert_same", "barrier", "broadcast_module",
           "is_main", "launched", "local_rank", "maybe_relaunch", "mean_over_ranks",
           "mean_scalar", "mean_std", "moments", "rank", "rank_config", "rank_seed",
           "process_group", "resolve_backend", "sim_device", "sim_threads", "sum_over_ranks",
           "training_process", "world_size"]
