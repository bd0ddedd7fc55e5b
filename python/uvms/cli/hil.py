"""``uvmsctl hil coop``: N uvmsd against N simulated vehicles in hardware-in-the-loop (uvms.hil.fleet;
needs the ``hil`` extra: python-can and canopen).

LCM udpm and the userspace CAN buses must stay inside a private network namespace (tests/hil/README.md):
started in the machine's default namespace, the command re-executes itself under ``unshare -n``
(``unshare -rn`` when not root) with the loopback up and a multicast route on it, as tests/hil/run_all.sh
does. The socketcan backend needs vcan interfaces (user-mode Linux on this machine, tests/uml/boot.sh):
missing vcan<i> are created.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

from .common import (
    EXIT_ERROR,
    EXIT_OK,
    EXIT_USAGE,
    add_goal_option,
    add_strict_option,
    error,
    not_reached_status,
    positive_float,
)
from .extras import require
from .link_options import add_link_options, link_params
from .progress import Progress

NETNS_SETUP = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo"


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.3g}"


def add_parser(subparsers) -> argparse.ArgumentParser:
    p_hil = subparsers.add_parser("hil", help="hardware-in-the-loop runs of uvmsd against simulated vehicles")
    hil_sub = p_hil.add_subparsers(dest="hil_command", required=True, metavar="RUN")
    p = hil_sub.add_parser(
        "coop",
        help="N daemons, N simulated vehicles (own drives and CAN bus each), one lockstep clock",
        description="Runs N uvmsd in lockstep with N simulated vehicles carrying one object (paper section "
        "IV): each vehicle has its own CANopen drives on its own CAN bus and its own dynamics; every vehicle "
        "starts where its arm at q0 holds the object at the scenario's object_start with its grasp "
        "(config/coop_<N>.yaml). Sends RUN with the goal to every daemon and runs until every daemon "
        "reports the object within tolerance or --duration ends. Writes summary.json, log.lcm (every LCM "
        "message of the run) and per-agent daemon configurations and stderr into --out.",
    )
    p.add_argument("--agents", type=int, default=2, help="number of vehicles (default 2)")
    p.add_argument("--out", required=True, type=Path, help="output directory (created)")
    add_goal_option(p, "the scenario's (8, 5, 1), 30 deg about X")
    p.add_argument("--duration", type=positive_float, default=200.0, help="simulated time limit [s] (200)")
    p.add_argument("--kill-agent", type=int, metavar="ID", help="SIGKILL this agent's daemon at --kill-at")
    p.add_argument("--kill-at", type=positive_float, metavar="S", help="time of the kill [s]")
    p.add_argument(
        "--restart-at", type=positive_float, metavar="S", help="start the killed daemon again at S [s]"
    )
    p.add_argument("--backend", choices=("udpmc", "socketcan"), default="udpmc", help="CAN backend (udpmc)")
    p.add_argument(
        "--config",
        type=Path,
        help="daemon configuration template (default: config/uvmsd_coop_hil.yaml if shipped, else "
        "config/uvmsd_hil.yaml: independent single-vehicle daemons)",
    )
    p.add_argument("--scenario", type=Path, help="cooperative scenario YAML (default: config/coop_<N>.yaml)")
    p.add_argument("--tolerance", nargs=2, type=positive_float, default=(0.01, 0.01), metavar=("M", "RAD"))
    p.add_argument("--uvmsd", type=Path, help="uvmsd binary (default: the build tree's)")
    add_link_options(p, "none: LCM straight between the daemons, every cycle", same_cycle=False)
    add_strict_option(p)
    p.add_argument("--quiet", action="store_true", help="no progress and no report")
    p.set_defaults(func=run_hil_coop)
    return p


def in_private_netns() -> bool:
    """True when no network interface but loopback and vcan exists here: a private network namespace
    (or the user-mode Linux guest), where multicast cannot leave the machine."""
    try:  # this namespace's devices (/sys/class/net shows the namespace sysfs was mounted in)
        lines = Path("/proc/self/net/dev").read_text().splitlines()[2:]
    except OSError:
        return False
    names = [line.split(":", 1)[0].strip() for line in lines]
    return all(n == "lo" or n.startswith("vcan") for n in names)


def _reexec_in_netns(argv: list[str]) -> int:
    unshare = shutil.which("unshare")
    if unshare is None:
        error("'unshare' (util-linux) is needed for a private network namespace")
        return EXIT_ERROR
    flags = "-n" if os.geteuid() == 0 else "-rn"
    env = dict(os.environ, UVMS_HIL_NETNS="1")
    cmd = [unshare, flags, "sh", "-c", NETNS_SETUP + ' && exec "$@"', "sh", sys.executable, "-m", "uvms.cli"]
    return subprocess.run(cmd + argv, env=env).returncode


def _ensure_vcan(n: int) -> str | None:
    """Create vcan0 .. vcan<n-1> where missing; an error message, or None."""
    for i in range(n):
        name = f"vcan{i}"
        if name in Path("/proc/self/net/dev").read_text():
            continue
        for cmd in (["ip", "link", "add", "dev", name, "type", "vcan"], ["ip", "link", "set", name, "up"]):
            r = subprocess.run(cmd, capture_output=True, text=True)
            if r.returncode != 0:
                return (
                    f"cannot create {name} ({' '.join(cmd)}: {r.stderr.strip()}); the socketcan backend "
                    "needs a kernel with vcan (user-mode Linux here: tests/hil/README.md)"
                )
    return None


def _default_template() -> Path:
    from ..hil.runner import CONFIG

    coop = CONFIG / "uvmsd_coop_hil.yaml"
    return coop if coop.exists() else CONFIG / "uvmsd_hil.yaml"


def run_hil_coop(args: argparse.Namespace) -> int:
    if args.agents < 2:
        error(f"--agents must be >= 2 (got {args.agents})")
        return EXIT_USAGE
    if (args.kill_agent is None) != (args.kill_at is None):
        error("--kill-agent and --kill-at go together")
        return EXIT_USAGE
    if args.restart_at is not None and (args.kill_at is None or args.restart_at <= args.kill_at):
        error("--restart-at needs --kill-at before it")
        return EXIT_USAGE
    if not require("hil", "uvmsctl hil"):
        return EXIT_ERROR
    if not in_private_netns():
        if os.environ.get("UVMS_HIL_NETNS"):
            error("still in the default network namespace after unshare")
            return EXIT_ERROR
        return _reexec_in_netns(sys.argv[1:])
    if args.backend == "socketcan":
        err = _ensure_vcan(args.agents)
        if err:
            error(err)
            return EXIT_ERROR

    from ..hil import fleet
    from ..hil.runner import ROOT

    uvmsd = args.uvmsd or ROOT / "build" / "skbuild" / "cpp" / "apps" / "uvmsd"
    if not Path(uvmsd).is_file():
        error(f"uvmsd not found at {uvmsd} (./dev.sh build, or --uvmsd)")
        return EXIT_ERROR
    template = args.config or _default_template()
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        scen = fleet.fleet_scenario(args.agents, args.scenario, args.goal)
        ids = [a.agent_id for a in scen.agents]
        if args.kill_agent is not None and args.kill_agent not in ids:
            error(f"--kill-agent {args.kill_agent}: agents are {ids}")
            return EXIT_USAGE
        policy = (
            (yaml.safe_load(Path(template).read_text()) or {})
            .get("cooperation", {})
            .get("policy", "weighted")
        )
        link = link_params(args, policy)
        f = fleet.HilFleet(scen, args.out, template=template, backend=args.backend, uvmsd=uvmsd, link=link)
    except (ValueError, RuntimeError, OSError, KeyError) as e:
        error(str(e))
        return EXIT_ERROR
    tol_m, tol_rad = args.tolerance
    try:  # the daemons are stopped whatever happens (they would wait for the clock forever)
        f.start()
        progress = Progress(enabled=not args.quiet)
        reached = f.run(
            args.duration,
            tol_m,
            tol_rad,
            kill_agent=args.kill_agent,
            kill_at_s=args.kill_at,
            restart_at_s=args.restart_at,
            progress=lambda done, total, t: progress.update(done, total, t, "COOPERATE"),
        )
        progress.close()
        summ = f.summary(tol_m, tol_rad)
        # The same scenario in the simulation, for as long: how far apart the two runs end (a kill has no
        # counterpart in the simulation).
        # Over a link the daemons' messages take a cycle more than the simulator's (they cross processes):
        # the two runs are not the same run, and are not compared.
        same = f.cooperative and args.kill_agent is None and link is None
        summ["simulation"] = f.simulation_difference() if same else None
        if f.bridge is not None:
            summ["link"] = link.as_dict()
    except (RuntimeError, TimeoutError, ValueError) as e:
        error(f"{e} (daemon stderr in {args.out}/agent*/uvmsd.stderr)")
        return EXIT_ERROR
    finally:
        rc = f.stop()
    summ["daemon_exit_status"] = {str(k): v for k, v in rc.items()}
    if f.bridge is not None:
        summ["link_counters"] = f.clock.bridge_summaries[0] if f.clock.bridge_summaries else {}
    (args.out / "summary.json").write_text(json.dumps(summ, indent=2) + "\n")
    if not args.quiet:
        print(
            f"hil coop ({summ['mode']} daemons, {args.backend}): {len(ids)} agents, {summ['steps']} cycles "
            f"of {summ['dt']} s in {summ['wall_time_s']:.1f} s, object within {tol_m} m / {tol_rad} rad: "
            f"{reached}"
        )
        for k, a in summ["agents"].items():
            print(
                f"  agent {k}: error {a['final_position_error_m']:.4g} m / "
                f"{a['final_orientation_error_rad']:.4g} rad, time to 1 cm {a['time_to_1cm_s']}, "
                f"speed ratio {_fmt(a.get('speed_ratio'))}, worst safety-row violation "
                f"{_fmt(a.get('max_safety_row_violation'))}, allocations {a['cycle_allocations']}"
                + (
                    f", {summ['simulation']['position_difference_m'][k] * 1e3:.3g} mm from the simulation"
                    if summ.get("simulation")
                    else ""
                )
                + (f", killed at {a['killed_at_s']:.2f} s" if a["killed_at_s"] is not None else "")
                + "".join(f", restarted at {t:.2f} s" for t in a["restarted_at_s"])
            )
        print(
            f"  commanded twist mismatch {summ['max_commanded_twist_mismatch']:.3g}, realised "
            f"{summ['max_realised_twist_mismatch']:.3g}, object stretch by the commands "
            f"{1e3 * summ['max_object_stretch_m']:.3g} mm; wrote {args.out / 'summary.json'} and {f.log_path}"
        )
    if not reached:
        sys.stdout.flush()
        print(
            f"uvmsctl: goal NOT reached within {args.duration:g} s by every running daemon (own estimate, "
            f"{tol_m} m / {tol_rad} rad): summary.json has reached: false",
            file=sys.stderr,
        )
        return not_reached_status(args)
    return EXIT_OK
