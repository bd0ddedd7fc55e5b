"""``uvmsctl sim single|dual|coop``: simulated missions in this process (uvms.sim, uvms.coop).

single: one vehicle, one arm, transport then positioning (paper section II); dual: one vehicle, two arms
holding one object (paper section III, eqs. 1-3); coop: N vehicles carrying one object, each with its own
controller and cooperative law (paper section IV, eqs. 10-14). Each run writes log.lcm, summary.json and
the plots into --out; see README.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .common import (
    EXIT_ERROR,
    EXIT_OK,
    EXIT_USAGE,
    add_goal_option,
    add_strict_option,
    error,
    make_out_dir,
    not_reached_status,
    positive_float,
)
from .link_options import add_link_options, link_arguments
from .plot import plots_if_available
from .progress import Progress


def add_parser(subparsers) -> argparse.ArgumentParser:
    p_sim = subparsers.add_parser(
        "sim",
        help="run a simulated mission",
        description="Simulated missions in this process: single (paper section II), dual (paper section "
        "III, eqs. 1-3), coop (paper section IV, eqs. 10-14). Each writes log.lcm, summary.json and the "
        "plots into --out (README.md).",
    )
    sim_sub = p_sim.add_subparsers(dest="scenario", required=True, metavar="SCENARIO")
    p = sim_sub.add_parser(
        "single", help="one vehicle, one arm: transport then positioning (paper section II)"
    )
    add_run_options(p)
    p.set_defaults(func=lambda a: run_sim("single", a))
    p = sim_sub.add_parser(
        "dual", help="one vehicle, two arms holding one object (paper section III, eqs. 1-3)"
    )
    add_run_options(p)
    p.set_defaults(func=lambda a: run_sim("dual", a))
    _add_coop_parser(sim_sub)
    return p_sim


def add_run_options(
    p: argparse.ArgumentParser,
    *,
    what: str = "mission",
    dt: float | None = 0.01,
    duration: float | None = 120.0,
    goal_default: str = "the mission's",
    config_help: str = "mission YAML (default: the shipped one; config/README.md)",
    transition_option: bool = True,
) -> None:
    """Options shared by the `sim` subcommands. A default of None leaves the value to the scenario file
    (`what`'s)."""
    p.add_argument("--out", required=True, type=Path, help="output directory (created)")
    add_goal_option(p, goal_default)
    dt_text = f"{dt:g}" if dt is not None else f"the {what}'s"
    p.add_argument("--dt", type=positive_float, default=dt, help=f"control period [s] (default {dt_text})")
    duration_text = f"{duration:g}" if duration is not None else f"the {what}'s"
    p.add_argument(
        "--duration",
        type=positive_float,
        default=duration,
        help=f"{what} length [s] (default {duration_text})",
    )
    p.add_argument("--config", type=Path, help=config_help)
    if transition_option:
        p.add_argument(
            "--no-transition",
            action="store_true",
            help="instantaneous phase switches (discontinuous baseline, for tests)",
        )
    p.add_argument(
        "--no-plots",
        action="store_true",
        help="skip the PNG plots (without the [plot] extra they are skipped with a note)",
    )
    add_strict_option(p)
    p.add_argument("--quiet", action="store_true", help="no progress output and no report")


# ---------------------------------------------------------------------------------------- single, dual
def _active_tasks(sim, threshold: float = 0.1) -> list[str]:
    out = []
    for name, d in sim.tasks.items():
        a = float(max(d["activation"].max(initial=0.0), 0.0)) * float(d["level_activation"])
        if a > threshold and d["type"] not in ("object_pose", "vehicle_motion_minimality", "damping"):
            out.append(f"{name} (activation {a:.2f})")
    return out


def _why_not_reached(s, rec, summ) -> str:
    """A message saying how far the object is from the goal and why it is not there."""
    from .. import summary

    ep, eo = summary.goal_errors(rec)
    msg = (
        f"final object error {summ['final_position_error_m']:.4g} m / "
        f"{summ['final_orientation_error_rad']:.4g} rad (tolerance {s.options.goal_tolerance_m} m / "
        f"{s.options.goal_tolerance_rad} rad)"
    )
    window = min(rec.steps - 1, max(1, int(round(5.0 / rec.info.dt))))
    span = rec.t[-1] - rec.t[-1 - window] if window > 0 else 0.0
    rate_p = (ep[-1 - window] - ep[-1]) / span if span > 0 else 0.0
    rate_o = (eo[-1 - window] - eo[-1]) / span if span > 0 else 0.0
    if rate_p > 1e-3 or rate_o > 1e-3:
        msg += (
            f"; the object was still approaching the goal ({rate_p:.3g} m/s, {rate_o:.3g} rad/s over the "
            f"last {span:.3g} s): it needs a longer --duration than {s.options.duration:g} s"
        )
    else:
        active = _active_tasks(s)
        msg += "; the object stalled"
        if active:
            msg += ", higher-priority tasks still active at the end: " + ", ".join(active)
    return msg + ". summary.json has reached: false."


def run_sim(scenario: str, args: argparse.Namespace) -> int:
    """Runs one agent's mission and writes log.lcm, summary.json and the plots into args.out."""
    from .. import sim, summary

    plot = plots_if_available(args.no_plots)
    out: Path = args.out
    if not make_out_dir(out):
        return EXIT_ERROR
    if args.dt > args.duration:
        error(f"--dt ({args.dt}) is longer than --duration ({args.duration})")
        return EXIT_USAGE
    log_path = out / "log.lcm"
    try:
        s = sim.Simulation(
            scenario,
            config=args.config,
            goal=args.goal,
            dt=args.dt,
            duration=args.duration,
            transition=not args.no_transition,
            log_path=log_path,
        )
    except (ValueError, RuntimeError) as e:
        error(str(e))
        return EXIT_ERROR
    arms = len(s.runner.arm_dof)
    if arms != (1 if scenario == "single" else 2):
        error(
            f"'{s.config}' describes a vehicle with {arms} arm(s); "
            f"'sim {scenario}' needs {1 if scenario == 'single' else 2}"
        )
        return EXIT_ERROR

    progress = Progress(enabled=not args.quiet)
    chunk = max(1, s.total_steps // 200)
    while not s.done:
        s.run(chunk)
        progress.update(s.steps_done, s.total_steps, s.time, s.current_action)
    progress.close()
    s.flush_log()
    if s.runner.cycles_logged != s.steps_done:
        error(
            f"only {s.runner.cycles_logged} of {s.steps_done} cycles reached {log_path} "
            "(write error: disk full?)"
        )
        return EXIT_ERROR
    rec = s.records()
    bad = int((rec.status != 0).sum())
    try:
        summ = summary.compute_summary(rec, wall_time_s=s.wall_time_s)
    except ValueError as e:
        error(str(e))
        return EXIT_ERROR
    (out / "summary.json").write_text(json.dumps(summ, indent=2) + "\n")
    files = [] if plot is None else plot.plot_log(log_path, out)

    if not args.quiet:
        print(f"{scenario} mission: {summ['steps']} cycles of {summ['dt']} s in {summ['wall_time_s']:.2f} s")
        switches = rec.switch_times()
        for ts, a, b in switches:
            print(f"  phase switch {a} -> {b} at t = {ts:.2f} s")
        print(
            f"  final object error {summ['final_position_error_m']:.4g} m / "
            f"{summ['final_orientation_error_rad']:.4g} rad, min joint margin "
            f"{summ['min_joint_margin_rad']:.3f} rad, max tilt after 2 s "
            f"{summ['max_tilt_after_2s_rad']:.3f} rad"
        )
        print(f"  wrote {log_path}, {out / 'summary.json'}" + (f" and {len(files)} plots" if files else ""))
    if bad:
        sys.stdout.flush()
        print(f"uvmsctl: warning: {bad} cycles reported a controller error (ydot = 0)", file=sys.stderr)
    if summ["reached"]:
        if not args.quiet:
            print(f"  goal reached at t = {summ['time_to_goal_s']:.2f} s")
    else:
        sys.stdout.flush()
        print(f"uvmsctl: goal NOT reached: {_why_not_reached(s, rec, summ)}", file=sys.stderr)
        return not_reached_status(args)
    return EXIT_OK


# ------------------------------------------------------------------------------------------------ coop
def _add_coop_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "coop",
        help="N vehicles carrying one object, exchanging six numbers per cycle over LCM",
        description="Cooperative transport (paper section IV, eqs. 10-14): each vehicle runs its own "
        "controller and cooperative law, and the agents exchange only encoded LCM messages (LCM memq:// in "
        "this process, or the link model of the scenario YAML's link block or of --link, config/README.md), "
        "the vehicle positions for the vehicle-distance task included. Without --duration a run over a slow "
        "link lasts the scenario's duration divided by the link's stale gain, the time the mission needs "
        'there (README, "Cooperation over a real link"). Writes log.lcm (all agents and every exchanged '
        "message), summary.json and plots (per agent and the object path) into --out.",
    )
    p.add_argument("--agents", type=int, default=2, help="number of vehicles (2 or 3 shipped; default 2)")
    p.add_argument(
        "--policy",
        choices=("mean", "weighted", "projected"),
        help="common-velocity rule (default: the scenario's, weighted)",
    )
    p.add_argument(
        "--law",
        choices=("paper", "constrained"),
        help="cooperative law: paper = second-run proposal and closed-form re-tune (paper eqs. 11-14); "
        "constrained = one-run proposal and a re-tune with the cooperation constraint J_t ydot = xdot_c "
        "on top of the agent's own hierarchy. Default: the scenario's (config/README.md says why)",
    )
    add_run_options(
        p,
        what="scenario",
        dt=None,
        duration=None,
        goal_default="the scenario's (8, 5, 1), 30 deg about X",
        config_help="scenario YAML (default: config/coop_<N>.yaml)",
        transition_option=False,
    )
    add_link_options(p)
    p.set_defaults(func=run_coop)
    return p


def _fmt(x: float | None, unit: str = "") -> str:
    return "never" if x is None else f"{x:.3g}{(' ' + unit) if unit else ''}"


def link_description_text(link: dict) -> str:
    """One line of the effective link parameters: its profile name and every number."""
    numbers = ", ".join(
        f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in link.items() if k != "profile"
    )
    return f"{link.get('profile', '?')} ({numbers})"


def link_report(s: dict) -> str:
    """The report lines of the link figures of a coop summary.json."""
    lines = [f"  link {link_description_text(s['link'])}"]
    for a in s["agents"]:
        k = str(a)
        lines.append(
            f"  agent {a}: {s['bytes_sent'][k]} bytes sent, {s['time_in_hold_s'][k]:.3g} s in the object "
            f"hold, ended {s['final_mode'][k].replace('_', ' ')}"
        )
    lines.append(
        f"  max object stretch {1e3 * s['max_object_stretch_m']:.3g} mm, estimate disagreement "
        f"{1e3 * s['estimate_disagreement_m']:.3g} mm at the end "
        f"(max {1e3 * s['max_estimate_disagreement_m']:.3g} mm)"
    )
    return "\n".join(lines)


def run_coop(args: argparse.Namespace) -> int:
    from .. import coop

    if args.agents < 2:
        error(f"--agents must be >= 2 (got {args.agents})")
        return EXIT_USAGE
    if args.dt is not None and args.duration is not None and args.dt > args.duration:
        error(f"--dt ({args.dt}) is longer than --duration ({args.duration})")
        return EXIT_USAGE
    link = link_arguments(args)
    if link is None:
        return EXIT_USAGE
    plots = plots_if_available(args.no_plots) is not None
    out: Path = args.out
    if not make_out_dir(out):
        return EXIT_ERROR
    log_path = out / "log.lcm"
    try:
        run = coop.CoopRun(
            agents=args.agents,
            policy=args.policy,
            law=args.law,
            config=args.config,
            goal=args.goal,
            dt=args.dt,
            duration=args.duration,
            log_path=log_path,
            link_paced=args.duration is None,
            **link,
        )
    except (ValueError, RuntimeError) as e:
        error(str(e))
        return EXIT_ERROR
    progress = Progress(enabled=not args.quiet)
    run.run(progress=lambda done, total: progress.update(done, total, done * run.scenario.dt, "COOPERATE"))
    progress.close()
    say = None if args.quiet else (lambda text: print(f"  {text}", flush=True))
    if say is not None:
        say(f"simulated in {run.wall_time_s:.1f} s, log written in {run.log_time_s:.1f} s: {log_path}")
    summary_path, files = run.write(out, plots=plots, say=say)
    s = run.summary()
    if not args.quiet:
        print(
            f"coop mission: {len(s['agents'])} agents, policy {s['policy']}, law {s['law']}, "
            f"{s['steps']} cycles of "
            f"{s['dt']} s in {s['wall_time_s']:.2f} s; "
            f"{s['bytes_per_exchange_message']} bytes per exchange message"
        )
        for a in s["agents"]:
            k = str(a)
            print(
                f"  agent {a}: final object error {s['final_position_error_m'][k]:.4g} m / "
                f"{s['final_orientation_error_rad'][k]:.4g} rad (own estimate), rejected messages "
                f"{s['exchange'][k]['rejected']}, held {s['exchange'][k]['held']}; time to 1 cm "
                f"{_fmt(s['time_to_1cm_s'][k], 's')}, speed ratio {_fmt(s['speed_ratio'][k])}, worst "
                f"safety-row violation {s['max_safety_row_violation'][k]:.3g}"
            )
        if "link" in s:
            print(link_report(s))
        print(
            f"  max object-twist mismatch {s['max_object_twist_mismatch']:.3g}, max estimate drift "
            f"{s['max_estimate_drift_m']:.4g} m, min vehicle distance {s['min_vehicle_distance_m']:.3f} m "
            f"(d_m {s['vvd_min_distance_m']:.3f} m), max tilt after 2 s {s['max_tilt_after_2s_rad']:.3f} rad"
        )
        print(f"  report: {summary_path}")
        print(f"  log:    {log_path}")
        if files:
            print(f"  plots:  {out} ({len(files)} files: object_path.png, cooperation.png, agent_<id>/*.png)")
    if s["failed_cycles"]:
        sys.stdout.flush()
        print(
            f"uvmsctl: warning: {s['failed_cycles']} cycles reported an agent error (zero command)",
            file=sys.stderr,
        )
    if not s["reached"]:
        sys.stdout.flush()
        print(
            "uvmsctl: goal NOT reached by every agent within the tolerance (summary.json has reached: false)",
            file=sys.stderr,
        )
        return not_reached_status(args)
    return EXIT_OK
