"""The ``distill_prior`` stage's work: PULSE-X distilled from the PHC-X imitator by online DAgger.

The student (PULSE-X's encoder -> decoder, ``pdc.models.pulse``) drives the imitation env with
latents sampled from its encoder; every visited state is labelled with the teacher's
deterministic action; the student is trained on PULSE's eq. 3,

    L = ||a_teacher - D(s_p, z)||^2 + beta KL(q(z | s_p, s_g) || p(z | s_p))
        + alpha ||mu_q,t - mu_q,t-1||^2

(z ~ q reparameterised, beta annealed linearly, alpha over consecutive steps of one episode).
Resumable like the imitator: checkpoints in a persistent folder hold the student, Adam, every
generator and the env's state, so a killed run continues from its last checkpoint (identical up
to the simulator's solver warm start, which the env's state does not hold). Then it evaluates
the student (encoder mean -> decoder) and the teacher with the imitation metrics, checks that the
prior is a useful action space (``standing_comparison``) and writes the model folder and metrics.

With ``nproc`` > 1 (or under torchrun) every rank distils on its own ``num_envs`` envs (seeds
``seed + rank``), gradients averaged over ranks (``pdc.rl.distributed``); rank 0 logs, writes
the shared checkpoint, evaluates and writes the outputs; every rank resumes (its own env state).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import logging
import math
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from pdc.config import from_dict
from pdc.data.motionlib import MotionLibrary
from pdc.envs.reference_noise import (ReferenceFK, arm_dofs, perturbed_reference,
                                      smooth_offsets)
from pdc.envs.arrays import as_tensor
from pdc.envs.latent import LatentActions, split_imitation_obs
from pdc.envs import residual_basis
from pdc.eval.authority import rollout_authority, scale_key
from pdc.eval.headline import prior_headline, write_metrics
from pdc.eval.imitation import evaluate_imitation
from pdc.eval.standing import standing_comparison, standing_starts, steps_until_fall  # noqa: F401
from pdc.humanoid import skeleton as sk
from pdc.humanoid.builder import HumanoidConfig, build_model
from pdc.io import write_json
from pdc.models.pulse import Pulse, kl_per_dim, save_pulse
from pdc.rl import checkpoint as ckpt
from pdc.rl import distributed
from pdc.rl.dagger import DaggerCollector, LabelledRollout, env_minibatches, linear_schedule
from pdc.rl.history import History
from pdc.rl.normalizer import RunningNorm
from pdc.rl.progress import progress_interval
from pdc.rl.runner import intra_op_threads
from pdc.train.imitator import (CheckpointMismatch, TrainImitatorConfig, load_imitator,
                                make_env)
from pdc.train.prior_config import (DistillLossConfig, DistillPriorConfig,  # noqa: F401
                                    PriorPaths, ReferenceNoiseConfig)
from pdc.train.provenance import git_revision
from pdc.train.resume import changed_inputs, check_resumable, input_fingerprints

log = logging.getLogger(__name__)


def clip_mask(lib, chosen: np.ndarray) -> np.ndarray:
    """[frames] 1.0 on the frames of the clips ``chosen`` [num_clips] bool, else 0.0."""
    return np.repeat(np.asarray(chosen, np.float64), lib.clip_length)


# -- the loss -----------------------------------------------------------------------------------
def distill_loss(model: Pulse, proprio: torch.Tensor, goal: torch.Tensor, labels: torch.Tensor,
                 first: torch.Tensor, noise: torch.Tensor, cfg: DistillLossConfig,
                 kl_weight: float, drop: torch.Tensor | None = None
                 ) -> tuple[torch.Tensor, dict[str, float]]:
    """Total loss and its parts on a [T, B] block of consecutive steps: proprio [T, B, P],
    goal [T, B, G], labels [T, B, A] (teacher actions), first [T, B] (episode starts), noise
    [T, B, latent] ~ N(0, I); drop [T, B] bool: the samples decoded at the prior's mean
    (``prior_mean_dropout``; None: none). Action and KL terms are means over samples of sums
    over numbers."""
    prior = model.prior_dist(proprio)
    q = model.encode(proprio, goal, prior)
    z = q.sample(noise)
    if drop is not None:
        z = torch.where(drop.unsqueeze(-1), prior.mean, z)
    actions = model.decode(proprio, z)
    action = (actions - labels).square().sum(-1).mean()
    kl_dims = kl_per_dim(q, prior).reshape(-1, q.mean.shape[-1]).mean(0)  # [latent]
    kl = kl_dims.sum()
    penalised = kl_dims.clamp(min=cfg.free_bits).sum() if cfg.free_bits > 0 else kl
    pairs = (~first[1:]).float()  # step t-1 and t belong to one episode
    diff = (q.mean[1:] - q.mean[:-1]).square().sum(-1)
    smooth = (diff * pairs).sum() / pairs.sum().clamp(min=1.0)
    total = action + kl_weight * penalised + cfg.smooth_weight * smooth
    parts = {"loss/action": action.item(), "loss/kl": kl.item(), "loss/smooth": smooth.item(),
             "loss/total": total.item()}
    parts["loss/action_mse"] = parts["loss/action"] / labels.shape[-1]
    return total, parts


class AbsoluteTeacher(torch.nn.Module):
    """The teacher's deterministic action in the absolute convention, whichever it was trained
    with: a residual teacher's action plus ``env.reference_action()`` (the env's current
    reference, so call it on the env's current observation, as DAgger and evaluation do). The
    student and every downstream task act in absolute PD targets (the decoder sees no
    reference)."""

    def __init__(self, policy: torch.nn.Module, env, residual: bool):
        super().__init__()
        self.policy, self.env, self.residual = policy, env, residual
        self.obs_norm = getattr(policy, "obs_norm", None)

    def action_mean(self, obs: torch.Tensor) -> torch.Tensor:
        actions = self.policy.action_mean(obs)
        if self.residual:
            actions = actions + as_tensor(self.env.reference_action()).to(actions)
        return actions


# -- the DAgger loop ----------------------------------------------------------------------------
class PriorTrainer:
    """Student, optimiser, collector and counters; ``learn`` runs to ``cfg.dagger.iterations``
    and resumes from the newest checkpoint in ``checkpoint_dir`` on construction."""

    def __init__(self, cfg: DistillPriorConfig, env, teacher: torch.nn.Module, model: Pulse,
                 checkpoint_dir: Path, config: dict):
        self.cfg, self.env, self.teacher, self.model = cfg, env, teacher, model
        self.checkpoint_dir = Path(checkpoint_dir)
        self.config = config
        self.optimizer = torch.optim.Adam(model.parameters(), lr=cfg.dagger.lr)
        self.generator = torch.Generator().manual_seed(distributed.rank_seed(cfg.dagger.seed))
        self.collector = DaggerCollector(env)
        self.iteration = self.samples = 0
        if not 0.0 <= cfg.dagger.ema < 1.0:
            raise ValueError(f"distill_prior.dagger.ema must be in [0, 1), got {cfg.dagger.ema}")
        # the weights' moving average (dagger.ema): what is exported; DAgger acts with the live
        # student, whose own mistakes are what the teacher labels
        self.ema = copy.deepcopy(model).requires_grad_(False) if cfg.dagger.ema > 0 else None
        self.reference = None
        if cfg.reference_noise.sd > 0:
            if not 0.0 < cfg.reference_noise.clip_fraction <= 1.0:
                raise ValueError("distill_prior.reference_noise.clip_fraction must be in (0, 1], "
                                 f"got {cfg.reference_noise.clip_fraction}")
            self.reference = dict(env._ref)  # the library's, restored for evaluation
            self.fk = ReferenceFK(build_model(HumanoidConfig()), env.sim.layout)
            self.fk_base = self.fk(env._ref, env._ref["dof_pos"], env._ref["dof_vel"])
            self.arm = arm_dofs(sk.DOF_NAMES)
        self.resumed_from = self.resume()
        distributed.assert_same(self.iteration, "the iteration resumed from")
        distributed.broadcast_module(model)
        if self.ema is not None and not self.resumed_from:
            self.ema.load_state_dict(model.state_dict())  # after the broadcast: every rank's

    @torch.no_grad()
    def update_ema(self) -> None:
        """ema <- decay * ema + (1 - decay) * weights; buffers (the normalisers' statistics)
        copied as they are."""
        decay = self.cfg.dagger.ema
        for e, p in zip(self.ema.parameters(), self.model.parameters()):
            e.mul_(decay).add_(p, alpha=1.0 - decay)
        for e, b in zip(self.ema.buffers(), self.model.buffers()):
            e.copy_(b)

    def exported(self) -> Pulse:
        """The student the stage evaluates and saves: the moving average, or the weights."""
        return self.ema if self.ema is not None else self.model

    def perturb_reference(self) -> None:
        """Redraw the arm offsets of the references (from the seed and the iteration, so a
        resumed run draws the same) and restart every episode on them."""
        rn, env = self.cfg.reference_noise, self.env
        rng = np.random.default_rng([self.cfg.seed, 17, self.iteration])
        offsets = smooth_offsets(rng, len(self.reference["dof_pos"]), len(self.arm), rn.sd,
                                 rn.hold)
        if rn.clip_fraction < 1.0:
            offsets *= clip_mask(env.lib, rng.random(env.lib.num_clips) < rn.clip_fraction
                                 )[:, None]
        env._ref = perturbed_reference(self.fk, self.fk_base, self.reference, self.arm, offsets,
                                       env.lib.fps, env.ctrl_lo, env.ctrl_hi)
        self.collector.obs = None  # the reference jumped: every env restarts

    def restore_reference(self) -> None:
        if self.reference is not None:
            self.env._ref = self.reference

    def student_act(self, obs: torch.Tensor) -> torch.Tensor:
        """The rollout action: D(s_p, z), z ~ q(z | s_p, s_g) (sampled, for exploration)."""
        proprio, goal = split_imitation_obs(obs)
        q = self.model.encode(proprio, goal)
        noise = torch.randn(q.mean.shape, generator=self.generator).to(q.mean.device)
        return self.model.decode(proprio, q.sample(noise))

    def teacher_act(self, obs: torch.Tensor) -> torch.Tensor:
        return self.teacher.action_mean(obs)


    def update(self, rollout: LabelledRollout, kl_weight: float) -> dict[str, float]:
        d = self.cfg.dagger
        proprio, goal = split_imitation_obs(rollout.obs)
        self.model.update_normalizer(proprio, goal)
        sums: dict[str, float] = {}
        steps = 0
        for _ in range(d.epochs):
            for idx in env_minibatches(rollout.obs.shape[1], d.minibatches, self.generator):
                noise = torch.randn((proprio.shape[0], len(idx), self.model.latent_dim),
                                    generator=self.generator).to(proprio.device)
                drop = None
                if self.cfg.loss.prior_mean_dropout > 0:
                    drop = (torch.rand((proprio.shape[0], len(idx)), generator=self.generator
                                       ) < self.cfg.loss.prior_mean_dropout).to(proprio.device)
                total, parts = distill_loss(self.model, proprio[:, idx], goal[:, idx],
                                            rollout.labels[:, idx], rollout.first[:, idx],
                                            noise, self.cfg.loss, kl_weight, drop)
                self.optimizer.zero_grad()
                total.backward()
                distributed.all_reduce_grads(self.model.parameters())
                params = list(self.model.parameters())
                norm = torch.nn.utils.clip_grad_norm_(
                    params, d.max_grad_norm if d.max_grad_norm > 0 else math.inf)
                self.optimizer.step()
                parts["loss/grad_norm"] = float(norm)
                for k, v in parts.items():
                    sums[k] = sums.get(k, 0.0) + v
                steps += 1
        return distributed.mean_over_ranks({k: v / max(steps, 1) for k, v in sums.items()})

    def learn(self, log_dir: Path | None, history_path: Path | None) -> dict:
        d = self.cfg.dagger
        main = distributed.is_main()  # rank 0 alone logs
        writer = (SummaryWriter(str(log_dir), purge_step=self.iteration + 1 if self.iteration
                                else None) if log_dir is not None and main else None)
        history = (History(history_path, self.iteration) if history_path is not None and main
                   else None)
        row: dict = {"iteration": self.iteration, "samples": self.samples}
        bar = tqdm(total=d.iterations, initial=self.iteration, desc="dagger", unit="it",
                   mininterval=progress_interval(),
                   disable=not d.progress or not main)
        try:
            while self.iteration < d.iterations:
                lc = self.cfg.loss
                kl_weight = linear_schedule(lc.kl_weight_start, lc.kl_weight_end,
                                            lc.kl_anneal_iterations, self.iteration)
                if d.lr_final > 0:  # annealed: set from the iteration (a resume continues it)
                    for group in self.optimizer.param_groups:
                        group["lr"] = linear_schedule(d.lr, d.lr_final, d.iterations,
                                                      self.iteration)
                t0 = time.perf_counter()
                if self.reference is not None:
                    self.perturb_reference()
                rollout, stats = self.collector.collect(d.horizon, self.student_act,
                                                        self.teacher_act)
                t1 = time.perf_counter()
                with intra_op_threads(d.update_threads):
                    losses = self.update(rollout, kl_weight)
                    if self.ema is not None:
                        self.update_ema()
                t2 = time.perf_counter()
                steps = d.horizon * self.env.num_envs * distributed.world_size()
                self.iteration += 1
                self.samples += steps
                row = {"iteration": self.iteration, "samples": self.samples, **stats, **losses,
                       "loss/kl_weight": kl_weight, "perf/steps_per_s": steps / (t2 - t0),
                       "perf/collect_s": t1 - t0, "perf/update_s": t2 - t1}
                if d.lr_final > 0:  # the column only where the lr moves
                    row["loss/lr"] = self.optimizer.param_groups[0]["lr"]
                _log_row(writer, history, row, self.iteration)
                bar.set_postfix(mse=f"{row['dagger/action_mse']:.3g}",
                                len=f"{row['episode/length']:.3g}")
                bar.update(1)
                if self.iteration % d.save_every == 0 or self.iteration == d.iterations:
                    self.save()
        finally:
            bar.close()
            if writer is not None:
                writer.close()
        return row

    # -- checkpoints ----------------------------------------------------------------------------
    def state(self) -> dict:
        env = self.env
        return {"iteration": self.iteration, "samples": self.samples, "config": self.config,
                "model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                **({"ema": self.ema.state_dict()} if self.ema is not None else {}),
                "generator": self.generator.get_state(),
                "rng": {"torch": torch.get_rng_state(), "numpy": ckpt.numpy_global_state(),
                        "env": ckpt.generator_state(env.rng)},
                "env": env.state_dict(), "collector": self.collector.state_dict()}

    def save(self) -> Path:
        return ckpt.save_checkpoint(self.checkpoint_dir, self.iteration, self.state(),
                                    self.cfg.dagger.keep_checkpoints, SHARED)

    def resume(self) -> Path | None:
        path = ckpt.latest_checkpoint(self.checkpoint_dir)
        if path is None:
            return None
        s = ckpt.load_resume_state(path, shared=SHARED)
        for key in ("pulse", "teacher_sha256"):
            if s["config"].get(key) != self.config.get(key):
                raise CheckpointMismatch(
                    f"{self.checkpoint_dir}: its checkpoints were written with another "
                    f"{'model' if key == 'pulse' else 'teacher'} ({key} differs); delete the "
                    "folder to distill from scratch")
        changed = changed_inputs(s["config"].get("input_sha256"),
                                  self.config.get("input_sha256"))
        if changed:
            raise CheckpointMismatch(
                f"{self.checkpoint_dir}: its checkpoints were distilled from other inputs "
                f"({', '.join(changed)}); delete the folder to distill from scratch")
        self.model.load_state_dict(s["model"])
        if self.ema is not None:
            if "ema" not in s:
                raise CheckpointMismatch(
                    f"{path}: written without dagger.ema (no moving average to continue); "
                    "delete the folder to distill from scratch")
            self.ema.load_state_dict(s["ema"])
        self.optimizer.load_state_dict(s["optimizer"])
        for group in self.optimizer.param_groups:  # a changed lr applies from here on
            group["lr"] = self.cfg.dagger.lr
        self.generator.set_state(s["generator"])
        torch.set_rng_state(s["rng"]["torch"])
        ckpt.set_numpy_global_state(s["rng"]["numpy"])
        ckpt.set_generator_state(self.env.rng, s["rng"]["env"])
        self.env.load_state_dict(s["env"])
        self.collector.load_state_dict(s["collector"])
        self.iteration, self.samples = int(s["iteration"]), int(s["samples"])
        return path


# What rank 0's checkpoint alone holds: the learner every rank shares.
SHARED = (("model",), ("optimizer",), ("config",))


def _log_row(writer: SummaryWriter | None, history: History | None, row: dict, step: int):
    if writer is not None:
        for key, value in row.items():
            if key != "iteration" and not (isinstance(value, float) and math.isnan(value)):
                writer.add_scalar(key, value, step)
        writer.flush()
    if history is not None:
        history.append(row)


# -- the stage ----------------------------------------------------------------------------------
def init_normalizers(model: Pulse, teacher: torch.nn.Module) -> None:
    """Start the student's input statistics at the teacher's (its obs = concat(s_p, s_g))."""
    norm = getattr(teacher, "obs_norm", None)
    if not isinstance(norm, RunningNorm):
        return
    p = model.proprio_dim
    for dst, part in ((model.proprio_norm, slice(0, p)), (model.goal_norm, slice(p, None))):
        dst.mean.copy_(norm.mean[part])
        dst.var.copy_(norm.var[part])
        dst.count.copy_(norm.count)


def build_trainer(cfg: DistillPriorConfig, paths: PriorPaths
                  ) -> tuple[PriorTrainer, MotionLibrary]:
    """Load the teacher and motions, build the env (the teacher's task config, this section's
    envs and seed) and the student; the trainer resumes from ``paths.checkpoints`` if it can."""
    policy, teacher_resolved = load_imitator(paths.teacher)
    policy.requires_grad_(False)
    teacher_cfg = from_dict(TrainImitatorConfig, teacher_resolved["train_imitator"])
    library = MotionLibrary.load(paths.motions)
    env_cfg = dataclasses.replace(teacher_cfg.env, residual_actions=False,  # students: absolute
                                  reset_pose_noise=cfg.reset_pose_noise,
                                  device_resident=cfg.device_resident)
    if cfg.reference_noise.sd > 0:  # perturbed references: let the teacher pull the arms back
        env_cfg = dataclasses.replace(env_cfg,
                                      termination_distance=cfg.reference_noise.termination_distance)
    env = make_env(distributed.rank_config(dataclasses.replace(
        teacher_cfg, env=env_cfg, num_envs=cfg.num_envs, seed=cfg.seed,
        num_threads=cfg.num_threads, sim_backend=cfg.sim_backend,
        sim_device=cfg.sim_device)), library)
    teacher = AbsoluteTeacher(policy, env, teacher_cfg.env.residual_actions)
    proprio, goal = split_imitation_obs(env.observe())
    model = Pulse(proprio.shape[1], goal.shape[1], env.act_dim, cfg.model,
                  generator=torch.Generator().manual_seed(cfg.seed))
    if cfg.init_mean_pose:
        model.set_action_bias(torch.from_numpy(env.mean_pose_action()).float())
    if cfg.init_normalizer_from_teacher:
        init_normalizers(model, teacher)
    model.to(env.device)  # cfg.device_resident: DAgger beside the simulation (a GPU)
    policy.to(env.device)
    resolved = {"distill_prior": dataclasses.asdict(cfg), "obs_dim": env.obs_dim,
                "teacher": str(paths.teacher), "teacher_revision": teacher_resolved["revision"],
                "teacher_sha256": _sha256(paths.teacher / "policy.pt"),
                "teacher_termination_distance": teacher_cfg.env.termination_distance,
                "motions": str(paths.motions), "revision": git_revision(),
                "input_sha256": input_fingerprints({"motions": paths.motions,
                                                    "teacher": paths.teacher / "policy.pt"}),
                "pulse": {"config": dataclasses.asdict(cfg.model),
                          "proprio_dim": model.proprio_dim, "goal_dim": model.goal_dim,
                          "act_dim": model.act_dim,
                          "action_scale": teacher_cfg.env.action_scale}}
    check_resumable(paths.checkpoints, cfg, "distill_prior", resolved["input_sha256"])
    return PriorTrainer(cfg, env, teacher, model, paths.checkpoints, resolved), library


def imitation_gaps(student: dict, teacher: dict) -> dict[str, float]:
    """The student's gaps to its teacher: ``success_gap`` (teacher - student) and
    ``mpjpe_gap_mm`` (student - teacher), of two imitation summaries."""
    return {"success_gap": teacher["success_rate"] - student["success_rate"],
            "mpjpe_gap_mm": student["mpjpe_mm"] - teacher["mpjpe_mm"]}


@distributed.training_process
def distill_prior(cfg: DistillPriorConfig, paths: PriorPaths) -> dict | None:
    """Distil (or resume), evaluate, write the model folder, the details and the headline
    metrics; return the details (None on ranks other than 0, which only train)."""
    trainer, library = build_trainer(cfg, paths)
    env, teacher, resolved = trainer.env, trainer.teacher, trainer.config
    if trainer.resumed_from:
        log.info("resumed from %s (iteration %d, %d samples)", trainer.resumed_from,
                 trainer.iteration, trainer.samples)
    start = time.perf_counter()
    trainer.learn(paths.checkpoints / "tensorboard", paths.checkpoints / "history.csv")
    train_seconds = time.perf_counter() - start
    if not distributed.is_main():
        env.sim.close()
        return None

    model = trainer.exported()  # the weights' moving average with dagger.ema
    model.eval()
    trainer.restore_reference()  # evaluate on the library, from the reference, PHC's termination
    env.cfg = dataclasses.replace(env.cfg, reset_pose_noise=0.0,
                                  termination_distance=resolved["teacher_termination_distance"])
    recorder = residual_basis.ResidualRecorder(model)  # the student, recording its residuals
    student = evaluate_imitation(env, recorder)  # on the env's device (device_resident: there)
    teacher_eval = evaluate_imitation(env, teacher.action_mean)
    if env.device_resident:  # the standing and authority checks build their own host sims
        env.set_device_resident(False)
        model.cpu()
        teacher.policy.cpu()
    save_pulse(paths.model_dir, model, resolved)
    basis = residual_basis.save(paths.model_dir, recorder.deltas(), student["summary"]["clips"])
    latent = LatentActions.load(paths.model_dir)  # the saved artifact, as downstream tasks see it
    standing = standing_comparison(env, latent, library, cfg.standing,
                                   torch.Generator().manual_seed(cfg.seed))
    a = cfg.authority

    def measure(actions: LatentActions) -> dict:
        run = functools.partial(rollout_authority, actions, library, a.sigmas, a.rollouts,
                                a.starts, a.explore_steps, a.total_steps, a.fall_head_height,
                                a.min_head_height, seed=cfg.seed, num_threads=a.num_threads,
                                start_frames=a.start_frames)
        figures = run()
        if a.held:  # one z_task per rollout held for the second: a command, not noise
            held = run(held=True)
            figures["held"] = {scale_key(s): held[scale_key(s)] for s in a.sigmas}
        return figures

    authority = measure(latent)
    if a.basis:  # in the task policy's residual-basis action space (pdc.envs.residual_basis)
        in_basis = LatentActions.load(paths.model_dir, basis=min(a.basis, model.latent_dim))
        authority["basis"] = {"dims": in_basis.latent_dim, **measure(in_basis)}
    s, t = student["summary"], teacher_eval["summary"]
    metrics = {**s, "teacher": t, **imitation_gaps(s, t), "standing": standing,
               "authority": authority,
               "residual_basis": {"steps": basis["steps"], "scales": basis["scales"][:8].tolist(),
                                  "explained": basis["explained"][:8].tolist()},
               "iterations": trainer.iteration, "samples": trainer.samples,
               "train_seconds_this_run": round(train_seconds, 1),
               "unstable_resets": env.sim.num_unstable}
    write_metrics(paths.metrics, metrics, prior_headline(metrics), paths.details)
    (paths.model_dir / "revision.txt").write_text(resolved["revision"] + "\n")
    write_json(paths.model_dir / "eval_per_clip.json", student["per_clip"])
    _write_readme(paths.model_dir, metrics)
    history = paths.checkpoints / "history.csv"
    if history.exists():
        ckpt.atomic_write(paths.plots, lambda f: f.write(history.read_bytes()))
    env.sim.close()
    return metrics


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _write_readme(folder: Path, m: dict) -> None:
    st = m["standing"]
    (folder / "README.md").write_text(
        "# PULSE-X latent motion prior\n\n"
        "- `pulse.pt`: `pdc.models.pulse.Pulse` state dict (encoder, prior, decoder, input "
        "normalisers); `pdc.models.pulse.load_pulse(folder)` builds it.\n"
        "- Downstream tasks: `pdc.envs.latent.LatentActions.load(folder).actions(proprio, "
        "z_task)` = decoder(proprio, prior_mean(proprio) + z_task), PD targets by the imitation "
        "env's convention (`ImitationEnv.actions_to_targets`).\n"
        "- `config.json`: the resolved `distill_prior` config, the `pulse` block (model config, "
        "sizes, action_scale), the teacher's folder, revision and sha256, git revision.\n"
        "- `eval_per_clip.json`: the student's success and errors on every clip.\n"
        f"- student success {m['success_rate']:.3f} (teacher {m['teacher']['success_rate']:.3f}), "
        f"E_mpjpe {m['mpjpe_mm']:.1f} mm (teacher {m['teacher']['mpjpe_mm']:.1f}) after "
        f"{m['samples']} samples; steps standing under prior latents "
        f"{st['prior']['mean_steps']:.1f} vs uniform random actions "
        f"{st['random_uniform']['mean_steps']:.1f} (of {st['num_steps']}).\n")
