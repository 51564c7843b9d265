"""The ``distill_prior`` params section and the stage's paths (``pdc.train.prior`` runs it)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pdc.eval.authority import AuthorityConfig
from pdc.eval.standing import StandingConfig
from pdc.models.pulse import PulseConfig
from pdc.rl.dagger import DaggerConfig


@dataclass(frozen=True)
class DistillLossConfig:
    kl_weight_start: float = 0.001  # beta at iteration 0 ...
    kl_weight_end: float = 0.01  # ... linearly to this at kl_anneal_iterations, then held
    kl_anneal_iterations: int = 20
    smooth_weight: float = 0.005  # alpha, temporal smoothness of the posterior mean (0: off)
    free_bits: float = 0.0  # nats per latent dim: KL below this is not penalised (0: off)
    prior_mean_dropout: float = 0.0  # share of samples decoded at the prior's mean mu_p
    # instead of z ~ q, so that D(s_p, mu_p) is the goal-free action (docs/prior.md)


@dataclass(frozen=True)
class ReferenceNoiseConfig:
    """Smooth random arm offsets on the references DAgger tracks (``pdc.envs.reference_noise``),
    redrawn every iteration; sd 0 turns it off."""

    sd: float = 0.0  # rad, std of the keyframe offsets of every shoulder, elbow, wrist hinge
    hold: int = 20  # frames between keyframes (2/3 s at 30 Hz)
    termination_distance: float = 0.6  # m, while distilling with perturbed references
    clip_fraction: float = 1.0  # share of the clips perturbed (drawn again every iteration);
    # the others keep the library's arms, so the prior also sees the motions left alone


@dataclass(frozen=True)
class DistillPriorConfig:
    """The ``distill_prior`` params section."""

    seed: int = 0
    num_envs: int = 16  # per process (nproc x num_envs in all)
    num_threads: int = 0  # simulation threads; 0 = every CPU of this process
    torch_threads: int = 0  # torch intra-op threads (0: torch's default); 1 on a shared CPU
    nproc: int = 1  # processes (torchrun --nproc-per-node); > 1: data-parallel DAgger
    dist_backend: str = "auto"  # auto (gloo; cpu:gloo,cuda:nccl with CUDA) | gloo | nccl
    sim_backend: str = "cpu"  # cpu (MuJoCo C, threads) | warp (MuJoCo Warp: docs/gpu_backend.md)
    sim_device: str = ""      # warp: "cuda:0", "cpu"; empty: per rank's GPU, else Warp's CPU
    # DAgger on the simulator's device: the env's step math (env.device_resident), the teacher
    # and the student there; the evaluation afterwards runs on the host (docs/gpu_backend.md)
    device_resident: bool = False
    init_mean_pose: bool = True  # decoder output bias = the library's mean-pose action
    init_normalizer_from_teacher: bool = True  # start the input statistics at the teacher's
    reset_pose_noise: float = 0.0  # rad: episodes start this far (std) off the reference pose,
    # so the goal tells the student something its proprioception does not (docs/prior.md)
    reference_noise: ReferenceNoiseConfig = field(default_factory=ReferenceNoiseConfig)
    model: PulseConfig = field(default_factory=PulseConfig)
    dagger: DaggerConfig = field(default_factory=DaggerConfig)
    loss: DistillLossConfig = field(default_factory=DistillLossConfig)
    standing: StandingConfig = field(default_factory=StandingConfig)
    authority: AuthorityConfig = field(default_factory=AuthorityConfig)


@dataclass(frozen=True)
class PriorPaths:
    teacher: Path  # the PHC-X model folder
    motions: Path
    checkpoints: Path  # persistent: checkpoints, TensorBoard events, history.csv
    model_dir: Path
    metrics: Path  # the headline (DVC metrics: pdc.eval.headline)
    plots: Path  # training curve CSV (DVC plots)
    details: Path | None = None  # every figure; default: beside metrics, <name>_details.json
