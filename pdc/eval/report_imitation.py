"""The report's imitation and prior sections: PHC-X's and PULSE-X's imitation metrics beside the
paper's, and the prior's standing check (``pdc.eval.report``)."""

from __future__ import annotations

from pdc.eval.report_format import (NOT_RUN, Paper, compute_cells, mm, num, pct, status, table)


IMITATION_MODELS = {"phc_x": "imitation", "pulse_x": "prior"}  # the paper's rows: their task
SIMULATORS = {"IsaacLab": "", "IsaacGym": "isaacgym/"}  # the paper's rows: its key prefix
IMITATION_METRICS = (("Succ %", "succ", "success_rate"), ("E_g-mpjpe mm", "g_mpjpe_mm", None),
                     ("E_mpjpe mm", "mpjpe_mm", None), ("E_acc mm/f²", "acc_mm_per_frame2", None),
                     ("E_vel mm/f", "vel_mm_per_frame", None))


def _imitation_cell(summary: dict | None, metric: str) -> str:
    if summary is None:
        return NOT_RUN
    if metric == "success_rate":
        return pct(summary.get(metric))
    if metric in ("mpjpe_mm", "g_mpjpe_mm"):
        return mm(summary.get(metric))
    v = num(summary.get(metric))
    return "—" if v is None else f"{v:.2f}"


def _imitators(evals: dict) -> dict[str, dict | None]:
    """model -> its metrics with an imitation ``summary`` (PHC-X from the imitation task,
    PULSE-X from the prior task), None for each of the paper's two that is missing."""
    out: dict[str, dict | None] = {}
    for task in ("imitation", "prior"):
        ev = evals.get(task)
        if status(ev, task) is None:
            out.update({n: m for n, m in ev["models"].items() if m.get("summary")})
    for name in IMITATION_MODELS:
        out.setdefault(name, None)
    return out


def imitation_section(ev: dict | None, paper: Paper, prior: dict | None = None) -> list[str]:
    out = ["## Motion imitation (PHC-X, PULSE-X)", ""]
    why = status(ev, "imitation")
    if why:  # (PULSE-X's comes from the prior's metrics: its section says why they are missing)
        out += [f"{NOT_RUN}: {why}", ""]
    rows, clips = [], []
    for name, m in _imitators({"imitation": ev, "prior": prior}).items():
        s = (m or {}).get("summary")
        samples, hrs = compute_cells(m) if m else (NOT_RUN, NOT_RUN)
        for sim, prefix in SIMULATORS.items():
            row = [name, sim, str(s.get("clips")) if s else NOT_RUN]
            for _, key, metric in IMITATION_METRICS:
                row += [_imitation_cell(s, metric or key),
                        paper(f"imitation/{name}/{prefix}{key}")]
            rows.append(row + [samples, paper(f"imitation/{name}/compute/samples"), hrs])
        for clip, r in sorted(((m or {}).get("per_clip") or {}).items()):
            clips.append([name, clip, "yes" if r.get("success") else "no",
                          str(r.get("frames", "—")), mm(r.get("mpjpe_mm")),
                          mm(r.get("g_mpjpe_mm"))])
    header = ["model", "paper's simulator", "clips"]
    for label, _, _ in IMITATION_METRICS:
        header += [label, "paper"]
    out += table(header + ["samples", "paper", "hours"], rows)
    out += ["", "Ours: MuJoCo, on the motion library's clips; the paper's: AMASS's 14,889 "
            "training sequences in IsaacLab (the simulator of its PDC figures) and IsaacGym, "
            "a row each with ours repeated. PULSE-X: the encoder's latent decoded, "
            "D(s_p, mu_q(s_p, s_g)), as `distill_prior` measures it. Success: the mean "
            "body-position error never exceeds 0.5 m during the clip (PHC's rule).", "",
            "### Per clip", ""]
    out += table(["model", "clip", "success", "frames", "E_mpjpe mm", "E_g-mpjpe mm"], clips)
    return out + [""]


def prior_section(ev: dict | None, paper: Paper) -> list[str]:
    out = ["## Latent motion prior (PULSE-X): the standing check", ""]
    why = status(ev, "prior")
    if why:
        return out + [f"{NOT_RUN}: {why}", ""]
    rows = []
    for name, m in ev["models"].items():
        st = m["standing"]
        samples, hrs = compute_cells(m)
        steps = [f"{st[k]['mean_steps']:.1f}" for k in ("prior", "random_uniform",
                                                         "random_normal", "hold_mean_pose")]
        rows.append([name, str(st["episodes"]), *steps, str(st["num_steps"]), samples, hrs])
    out += table(["model", "episodes", "prior latents", "uniform random", "normal random",
                   "hold mean pose", "of steps", "samples", "hours"], rows)
    return out + ["", "Mean policy steps until the head drops below the fall height, from "
                  "standing starts: the prior's random latents should stay up longer than "
                  "random PD targets.", ""]
