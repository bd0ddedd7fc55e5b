"""PNG plots of a mission from its per-step records or its LCM log.

Figures (file names in DIR):
    activations.png          activation of every task over time (the paper's Fig. 4): internal activation
                             times the level's action-transition activation a_T, one panel per task,
                             the phase switches drawn as vertical lines
    velocities.png           joint velocities (one panel per arm) and vehicle linear / angular velocity
                             (the paper's Fig. 3)
    object_error.png         object position and orientation error with respect to the goal
    paths_3d.png             3D view of the vehicle and object paths, start and goal (NED, z down)
With two arms also:
    activations_joint_limits.png, activations_other.png
                             (the paper's Fig. 4, joint limits apart from the rest)
    closed_chain.png         grasp constraint residual and closed-chain pose discrepancy
A log of several agents (``uvmsctl sim coop``) gives, as the run itself writes them:
    object_path.png, cooperation.png   (uvms.coop_plot) and agent_<id>/ with the figures above per agent

The series are decimated for drawing (at most MAX_POINTS per series, every phase switch and the last
cycle kept; the log keeps every cycle) and the figures are drawn in parallel processes.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .parallel import process_pool  # noqa: E402
from .summary import (  # noqa: E402
    Records,
    TaskRecord,
    closed_chain_errors,
    decimation_indices,
    goal_errors,
    log_agents,
    read_log_decimated,
)

_JL_TYPES = ("joint_limits",)
MAX_POINTS = 2500  # per series: ~2 points per pixel column of the figures


def _mark_switches(ax, records: Records, label: bool = False) -> None:
    for i, (ts, a, b) in enumerate(records.switch_times()):
        ax.axvline(ts, color="k", ls="--", lw=0.8, alpha=0.7)
        if label and i == 0:
            ax.annotate(
                f"{a} \u2192 {b}",
                (ts, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(3, -10),
                textcoords="offset points",
                fontsize=7,
            )


def _activation_figure(records: Records, names: list[str], title: str, path: Path) -> None:
    n = max(len(names), 1)
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.25 * n + 1.2), sharex=True, squeeze=False)
    t = records.t
    for ax, name in zip(axes[:, 0], names):
        tr = records.tasks[name]
        eff = tr.activation * tr.level_activation[:, None]
        for r in range(tr.rows):
            ax.plot(t, eff[:, r], lw=1.0, label=f"row {r + 1}")
        ax.plot(t, tr.level_activation, color="0.4", ls=":", lw=1.0, label="level a_T")
        ax.set_ylim(-0.05, 1.1)
        ax.set_ylabel(f"{name}\n[-]", rotation=0, ha="right", va="center", fontsize=8)
        if tr.rows > 1:
            ax.legend(fontsize=6, ncol=min(tr.rows + 1, 8), loc="center right")
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        _mark_switches(ax, records, label=(ax is axes[0, 0]))
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].set_title(title + "  (solid: activation x a_T per row, dotted: level a_T)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _velocity_figure(records: Records, path: Path) -> None:
    dofs = list(records.info.arm_dof) or [records.q.shape[1]]
    n = len(dofs) + 2
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.0 * n + 0.5), sharex=True)
    t = records.t
    col = 0
    for a, d in enumerate(dofs):
        ax = axes[a]
        for j in range(d):
            ax.plot(t, records.qdot[:, col + j], lw=0.9, label=f"q{j + 1}")
        col += d
        arm = "arm" if len(dofs) == 1 else f"arm {'AB'[a] if a < 2 else a}"
        ax.set_ylabel(f"{arm} qdot [rad/s]", fontsize=8)
        ax.legend(fontsize=6, ncol=d, loc="upper right")
    ax = axes[-2]
    for i, lab in enumerate(("u", "v", "w")):
        ax.plot(t, records.vehicle_velocity[:, i], lw=0.9, label=lab)
    ax.set_ylabel("vehicle lin. [m/s]", fontsize=8)
    ax.legend(fontsize=6, ncol=3, loc="upper right")
    ax = axes[-1]
    for i, lab in enumerate(("p", "q", "r")):
        ax.plot(t, records.vehicle_velocity[:, 3 + i], lw=0.9, label=lab)
    ax.set_ylabel("vehicle ang. [rad/s]", fontsize=8)
    ax.legend(fontsize=6, ncol=3, loc="upper right")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
        _mark_switches(ax, records)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("System velocity (body-frame vehicle velocity)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _error_figure(records: Records, path: Path) -> None:
    t = records.t
    ep, eo = goal_errors(records)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for i, lab in enumerate(("x (N)", "y (E)", "z (D)")):
        axes[0].plot(t, records.position_error[:, i], lw=1.0, label=lab)
    axes[0].set_ylabel("position error [m]", fontsize=8)
    axes[0].legend(fontsize=7)
    for i, lab in enumerate(("x", "y", "z")):
        axes[1].plot(t, records.orientation_error[:, i], lw=1.0, label=lab)
    axes[1].set_ylabel("orientation error [rad]", fontsize=8)
    axes[1].legend(fontsize=7)
    axes[2].semilogy(t, np.maximum(ep, 1e-9), label="||e_p|| [m]")
    axes[2].semilogy(t, np.maximum(eo, 1e-9), label="||e_o|| [rad]")
    axes[2].axhline(records.info.goal_tolerance_m, color="k", ls=":", lw=0.8, label="tolerance")
    axes[2].set_ylabel("error norm [m], [rad]", fontsize=8)
    axes[2].legend(fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
        _mark_switches(ax, records)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("Object (tool frame) error with respect to the goal", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _paths_figure(records: Records, path: Path) -> None:
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(111, projection="3d")
    vp, tp = records.vehicle_position, records.tool_position
    ax.plot(vp[:, 0], vp[:, 1], vp[:, 2], lw=1.2, label="vehicle")
    ax.plot(tp[:, 0], tp[:, 1], tp[:, 2], lw=1.2, label="object")
    ax.scatter(*vp[0], marker="o", s=25, color="C0")
    ax.scatter(*tp[0], marker="o", s=25, color="C1", label="start")
    g = records.info.goal_position
    ax.scatter(*g, marker="*", s=160, color="C3", label="goal")
    for ts, _a, _b in records.switch_times()[:1]:
        k = int(np.searchsorted(records.t, ts))
        ax.scatter(*tp[k], marker="x", s=50, color="k", label="phase switch")
    pts = np.vstack([vp, tp, g[None, :]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c, r = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 0.5)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] + r, c[2] - r)  # NED: z down, drawn downwards
    ax.set_box_aspect((1, 1, 1))  # equal axes: a metre is a metre in every direction
    ax.set_xlabel("x North [m]")
    ax.set_ylabel("y East [m]")
    ax.set_zlabel("z Down [m]")
    ax.legend(fontsize=8)
    ax.set_title("Vehicle and object paths (world NED)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _closed_chain_figure(records: Records, path: Path) -> None:
    t = records.t
    dp, da = closed_chain_errors(records)
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    axes[0].semilogy(t, np.maximum(records.constraint_residual, 1e-18))
    axes[0].set_ylabel("||Ja qa - Jb qb||\n[m/s, rad/s]", fontsize=8)
    axes[1].plot(t, dp * 1e3, label="position [mm]")
    axes[1].plot(t, da * 1e3, label="orientation [mrad]")
    axes[1].set_ylabel("closed-chain error\n[mm], [mrad]", fontsize=8)
    axes[1].legend(fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("Rigid grasp: constraint residual and object pose through arm A vs arm B", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def decimate(records: Records, max_points: int = MAX_POINTS) -> Records:
    """The records at summary.decimation_indices: every k-th cycle (at most ~max_points), each phase
    switch at its exact time and the last cycle."""
    n = records.steps
    if n <= max_points:
        return records
    idx = decimation_indices(records.action, n, max_points)
    out = {}
    for f in dataclasses.fields(records):
        v = getattr(records, f.name)
        if isinstance(v, np.ndarray) and v.shape[:1] == (n,):
            out[f.name] = v[idx]
        elif f.name == "action":
            out[f.name] = [v[i] for i in idx] if len(v) == n else v
        elif f.name == "tasks":
            out[f.name] = {
                k: dataclasses.replace(
                    tr,
                    **{
                        g.name: getattr(tr, g.name)[idx]
                        for g in dataclasses.fields(TaskRecord)
                        if isinstance(getattr(tr, g.name), np.ndarray)
                    },
                )
                for k, tr in v.items()
            }
        else:
            out[f.name] = v
    return Records(**out)


# A figure to draw: (function, arguments, file); the function writes the file.
Job = tuple[Callable[..., None], tuple, Path]


def figure_jobs(records: Records, out_dir: str | os.PathLike) -> list[Job]:
    """The figures of one agent's run (module docstring), from (decimated) records."""
    out = Path(out_dir)
    names = list(records.tasks)
    jobs: list[Job] = [
        (_activation_figure, (records, names, "Task activations"), out / "activations.png"),
        (_velocity_figure, (records,), out / "velocities.png"),
        (_error_figure, (records,), out / "object_error.png"),
        (_paths_figure, (records,), out / "paths_3d.png"),
    ]
    if len(records.info.arm_dof) >= 2:
        jl = [n for n in names if records.tasks[n].type in _JL_TYPES]
        other = [n for n in names if n not in jl]
        jobs += [
            (
                _activation_figure,
                (records, jl, "Joint-limit task activations (both arms)"),
                out / "activations_joint_limits.png",
            ),
            (
                _activation_figure,
                (records, other, "Activations of the other tasks"),
                out / "activations_other.png",
            ),
            (_closed_chain_figure, (records,), out / "closed_chain.png"),
        ]
    return jobs


def _run_job(job: Job) -> Path:
    fn, args, path = job
    fn(*args, path)
    return path


def draw(jobs: Sequence[Job], processes: int | None = None) -> list[Path]:
    """Draws the figures, in parallel processes when there are several figures and cores (matplotlib
    draws on one core; each figure is independent). Returns the files in the order of `jobs`."""
    for _fn, _args, path in jobs:
        path.parent.mkdir(parents=True, exist_ok=True)
    n = min(len(jobs), processes or os.cpu_count() or 1)
    if n <= 1:
        return [_run_job(j) for j in jobs]
    with process_pool(n) as pool:
        return list(pool.map(_run_job, jobs))


def plot_records(records: Records, out_dir: str | os.PathLike, processes: int | None = None) -> list[Path]:
    """Writes every figure for the run into out_dir; returns the files written."""
    return draw(figure_jobs(decimate(records), out_dir), processes)


def _agent_figures(log_path: str, agent: int, out_dir: Path) -> Records:
    """One agent of a log (a process of its own): read (its channels only, decimated), draw its figures,
    hand the decimated records back for the cooperation figures."""
    rec = read_log_decimated(log_path, agent, MAX_POINTS)
    for job in figure_jobs(rec, out_dir):
        _run_job(job)
    return rec


def plot_log(
    log_path: str | os.PathLike,
    out_dir: str | os.PathLike,
    agent: int | None = None,
    processes: int | None = None,
    d_m: float | None = None,
) -> list[Path]:
    """Redraws the figures of a run from its LCM log: one agent's (`agent`, or a single-agent log) into
    out_dir; for a log of several agents, what ``uvmsctl sim coop`` writes: the cooperation figures
    into out_dir and each agent's into out_dir/agent_<id>. d_m: the minimum vehicle distance to draw
    on the distance panel (default: summary.json beside the log, if any)."""
    from . import coop_plot

    log = str(log_path)
    out = Path(out_dir)
    agents = log_agents(log)
    if not agents:
        raise ValueError("no UVMS_STATE message in the log")
    if agent is not None and agent not in agents:
        raise ValueError(f"no agent {agent} in the log (agents: {', '.join(map(str, agents))})")
    if agent is not None or len(agents) == 1:
        rec = read_log_decimated(log, agent if agent is not None else agents[0], MAX_POINTS)
        return draw(figure_jobs(rec, out), processes)
    # Several agents: each agent's reading and figures in a process, the exchanged proposals in another.
    n = min(len(agents) + 1, processes or os.cpu_count() or 1)
    dirs = {a: out / f"agent_{a}" for a in agents}
    for d in dirs.values():
        d.mkdir(parents=True, exist_ok=True)
    if n <= 1:
        recs = {a: _agent_figures(log, a, dirs[a]) for a in agents}
        proposals = coop_plot.read_proposals(log)
    else:
        with process_pool(n) as pool:
            futures = {a: pool.submit(_agent_figures, log, a, dirs[a]) for a in agents}
            prop = pool.submit(coop_plot.read_proposals, log)
            recs = {a: f.result() for a, f in futures.items()}
            proposals = prop.result()
    coop_jobs = coop_plot.figure_jobs(log, recs, proposals, out, d_m=d_m)
    files = draw(coop_jobs, processes)
    for a in agents:
        files += [path for _fn, _args, path in figure_jobs(recs[a], dirs[a])]
    return files
