"""The HIL test suite, run by run_all.sh on one CAN backend (udpmc in a network namespace, socketcan in
UML). Each test starts uvmsd against the simulated drives and vehicle (uvms.hil.runner) and prints
    HIL PASS|FAIL <backend> <test> <figures>
then a summary line "HIL SUITE <backend> passed=N failed=M". Exit status 1 on any failure.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import traceback
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "python"))

from uvms import auth  # noqa: E402
from uvms.hil.runner import HilKeys, HilRunner  # noqa: E402
from uvms_msgs import fault_report_t, lockstep_t, supervisor_command_t  # noqa: E402

RESULTS: list[tuple[str, bool, str]] = []


class Check(Exception):
    pass


def expect(cond: bool, what: str) -> None:
    if not cond:
        raise Check(what)


def joint_commands(r: HilRunner) -> np.ndarray:
    """What the joint motors execute: the target velocity of every drive that follows commands (a drive
    in FAULT or disabled does not move, whatever its last target)."""
    return np.asarray([d.commanded_velocity if d.following else 0.0 for d in r.drives.joints], dtype=float)


def to_run(r: HilRunner, max_s: float = 10.0) -> None:
    ok = r.run_until(lambda: r.mode == "RUN", max_s)
    expect(
        ok,
        f"daemon did not reach RUN within {max_s} s (mode {r.mode}, "
        f"hold '{r.status.hold_reason if r.status else ''}')",
    )


def cycles_until(r: HilRunner, pred, limit: int) -> int:
    for i in range(1, limit + 1):
        r.step()
        if pred():
            return i
    return -1


def faults_with(r: HilRunner, code: int, active: bool | None = True):
    return [f for f in r.faults if f.code == code and (active is None or f.active == active)]


# ---------------------------------------------------------------- tests
def test_mission(r: HilRunner, args) -> str:
    res = r.run_mission(max_seconds=args.mission_time)
    info = (
        f"reached={res.reached} final_position_error_m={res.final_position_error_m:.4f} "
        f"final_orientation_error_rad={res.final_orientation_error_rad:.4f} "
        f"daemon_position_error_m={res.daemon_position_error_m:.4f} time_to_goal_s={res.time_to_goal_s} "
        f"sim_s={res.sim_time_s:.1f} wall_s={res.wall_time_s:.1f} steps={res.steps} "
        f"modes={'>'.join(res.modes)}"
    )
    if args.out:
        (Path(args.out) / "mission.json").write_text(json.dumps(res.__dict__, indent=2, default=str))
    expect(res.reached, "goal not reached within 2 cm / 0.02 rad: " + info)
    expect(res.final_position_error_m <= 0.02 and res.final_orientation_error_rad <= 0.02, info)
    expect(r.status.deadline_misses == 0, f"{r.status.deadline_misses} deadline misses in lockstep")
    expect(not faults_with(r, fault_report_t.HEARTBEAT_LOST), "heartbeat lost during the mission")
    return info


def test_dual_mission(r: HilRunner, args) -> str:
    """One uvmsd driving the dual-arm vehicle (config/uvmsd_dual_hil.yaml: 14 joint drives, 8 thrusters):
    the object (bar centre) to the goal of config/mission_dual.yaml within 1 mm / 1 mrad, the two arms'
    object estimates (the rigid grasp, algorithm.md 6 and 10 check 14) within 1 mm / 1 mrad all the way,
    both from an independent numpy forward kinematics of the simulated truth."""
    expect(len(r.arms) == 2 and len(r.joint_axes) == 14, f"{len(r.joint_axes)} joint drives, not 14")
    res = r.run_mission(max_seconds=args.dual_mission_time, tol_m=1e-3, tol_rad=1e-3, settle_s=3.0)
    info = (
        f"reached={res.reached} final_position_error_m={res.final_position_error_m:.5f} "
        f"final_orientation_error_rad={res.final_orientation_error_rad:.5f} "
        f"max_closed_chain_error_m={res.max_closed_chain_error_m:.2e} "
        f"max_closed_chain_error_rad={res.max_closed_chain_error_rad:.2e} "
        f"time_to_goal_s={res.time_to_goal_s} sim_s={res.sim_time_s:.1f} wall_s={res.wall_time_s:.1f} "
        f"steps={res.steps} modes={'>'.join(res.modes)}"
    )
    if args.out:
        (Path(args.out) / "dual_mission.json").write_text(json.dumps(res.__dict__, indent=2, default=str))
    expect(res.reached, "object not within 1 mm / 1 mrad of the goal: " + info)
    expect(res.final_position_error_m <= 1e-3 and res.final_orientation_error_rad <= 1e-3, info)
    expect(res.max_closed_chain_error_m <= 1e-3, "closed-chain position error > 1 mm: " + info)
    expect(res.max_closed_chain_error_rad <= 1e-3, "closed-chain orientation error > 1 mrad: " + info)
    expect(r.status.deadline_misses == 0, f"{r.status.deadline_misses} deadline misses in lockstep")
    expect(not faults_with(r, fault_report_t.HEARTBEAT_LOST), "heartbeat lost during the mission")
    # The daemon's telemetry: both arms, both object estimates, and its object pose (its own KDL
    # kinematics on the drives' feedback) where the simulated truth has it.
    s = r.state
    expect(s is not None and s.n_arms == 2 and list(s.arm_dof) == [7, 7], "vehicle_state_t not for two arms")
    expect(s.n_tool_estimates == 2, f"n_tool_estimates={s.n_tool_estimates}")
    truth = [r.tool_pose()] + r.tool_poses()
    daemon = [s.tool_pose] + list(s.tool_pose_per_arm)
    gap = max(float(np.linalg.norm(np.asarray(d.position) - T[:3, 3])) for d, T in zip(daemon, truth))
    expect(gap <= 1e-3, f"daemon's object position (mean or per arm) {gap:.2e} m from the simulated truth")
    return info + f" daemon_vs_truth_m={gap:.1e} daemon_residual={s.constraint_residual:.1e}"


def _drive_fault(r: HilRunner, inject, code: int, name: str, max_cycles: int) -> str:
    """Inject a drive fault between two cycles; FAULT with every joint command zero (what the drives
    execute after that cycle's RPDOs and SYNC) within max_cycles counted from the injection (1 = the
    very next cycle), the fault reported, and latched."""
    to_run(r)
    r.run_for(0.5)
    expect(np.linalg.norm(joint_commands(r)) > 0, "no joint motion before the fault")
    t0 = r.t
    inject()

    def safe():
        return r.mode == "FAULT" and np.all(joint_commands(r) == 0)

    cycles = cycles_until(r, safe, 100)
    expect(cycles > 0, f"{name}: joints not zeroed / no FAULT")
    zero_at = r.t
    expect(cycles <= max_cycles, f"{name}: safe {cycles} cycles after the injection (> {max_cycles})")
    expect(bool(faults_with(r, code)), f"{name}: no fault report")
    f = faults_with(r, code)[0]
    r.run_for(0.5)
    expect(r.mode == "FAULT" and np.all(joint_commands(r) == 0), f"{name}: fault not latched")
    return (
        f"report node={f.node_id} detail={f.detail} t_inject={t0:.2f} t_report={f.t:.2f} "
        f"cycles_to_safe={cycles} (max {max_cycles}) t_safe={zero_at:.2f}"
    )


def test_fault_emcy(r, args):
    node = r.joint_axes[2]["node_id"]
    # The EMCY frame is on the bus before the next cycle: FAULT in that cycle, at most 2 for the margin.
    info = _drive_fault(r, lambda: r.drives.inject_emcy(node, 0x8611), fault_report_t.EMCY, "EMCY", 2)
    # Recovery: clear the drive fault, RESET_FAULTS from the supervisor, then RUN again.
    r.drives.clear_fault(node)
    r.supervisor_command = supervisor_command_t.RESET_FAULTS
    ok = r.run_until(lambda: r.mode == "HOLD", 3.0)
    expect(ok, f"no HOLD after RESET_FAULTS (mode {r.mode})")
    r.supervisor_command = supervisor_command_t.RUN
    expect(r.run_until(lambda: r.mode == "RUN", 3.0), "no RUN after the reset")
    return info + " recovered=1"


def test_fault_heartbeat(r, args):
    node = r.joint_axes[4]["node_id"]
    # The last heartbeat came in the cycle before the injection: lost after heartbeat_timeout_s, i.e.
    # ceil(timeout / period) cycles (+ 1: the heartbeat period's phase, + 1: margin).
    timeout = float(r.cfg["can"]["arm"]["heartbeat_timeout_s"])
    limit = int(np.ceil(timeout / r.dt - 1e-9)) + 2
    stop = lambda: r.drives.stop_heartbeat(node)  # noqa: E731
    return _drive_fault(r, stop, fault_report_t.HEARTBEAT_LOST, "heartbeat", limit)


def test_navigation_stale(r, args):
    """Navigation stops: HOLD with every joint command zero once the last sample is older than the
    timeout, counted from the last sample sent: within timeout + 2 cycles, not before the timeout."""
    timeout = float(r.cfg["timeouts"]["navigation_s"])
    to_run(r)
    r.run_for(0.5)
    r.nav_enabled = False
    t0 = r.t  # the last sample went out before this tick, stamped one cycle earlier
    ok = r.run_until(lambda: r.mode == "HOLD" and np.all(joint_commands(r) == 0), 2.0)
    expect(ok, "no HOLD after navigation stopped")
    dt_hold = r.t - t0
    expect(
        timeout - 1e-9 <= dt_hold <= timeout + 2 * r.dt + 1e-9, f"HOLD {dt_hold:.3f} s after the last sample"
    )
    expect(r.status.hold_reason == "navigation stale", f"hold reason '{r.status.hold_reason}'")
    r.run_for(0.05)
    expect(np.all(joint_commands(r) == 0), "joint commands not zero in HOLD")
    expect(bool(faults_with(r, fault_report_t.NAV_STALE)), "no NAV_STALE report")
    r.nav_enabled = True
    expect(r.run_until(lambda: r.mode == "RUN", 1.0), "no RUN after navigation resumed")
    return f"hold_after_s={dt_hold:.2f} (timeout {timeout}, bound timeout + 2 cycles)"


def test_supervisor_silent(r, args):
    """The supervisor (10 Hz) falls silent: HOLD within its timeout + one supervisor period + 2 cycles of
    the moment it stopped (its last message was at most one supervisor period before)."""
    timeout = float(r.cfg["timeouts"]["supervisor_s"])
    to_run(r)
    r.supervisor_enabled = False
    t0 = r.t
    ok = r.run_until(lambda: r.mode == "HOLD" and np.all(joint_commands(r) == 0), 4.0)
    expect(ok, "no HOLD with a silent supervisor")
    dt_hold = r.t - t0
    expect(
        timeout - 0.1 - 1e-9 <= dt_hold <= timeout + 2 * r.dt + 1e-9,
        f"HOLD {dt_hold:.3f} s after the supervisor stopped (timeout {timeout})",
    )
    expect(r.status.hold_reason == "supervisor silent", f"hold reason '{r.status.hold_reason}'")
    r.run_for(0.05)
    expect(np.all(joint_commands(r) == 0), "joint commands not zero in HOLD")
    return f"hold_after_s={dt_hold:.2f} (timeout {timeout})"


def test_invalid_feedback(r, args):
    to_run(r)
    node = r.joint_axes[1]["node_id"]
    r.drives.corrupt_position(node, 2**30)  # far outside the joint range
    n = cycles_until(r, lambda: r.mode == "HOLD" and np.all(joint_commands(r) == 0), 10)
    expect(0 < n <= 3, f"safe output after {n} cycles")  # the first corrupted TPDO is read in cycle 1
    expect(r.status.hold_reason == "invalid feedback", f"hold reason '{r.status.hold_reason}'")
    expect(bool(faults_with(r, fault_report_t.FEEDBACK_INVALID)), "no FEEDBACK_INVALID report")
    r.drives.corrupt_position(node, None)
    expect(r.run_until(lambda: r.mode == "RUN", 1.0), "no RUN after the feedback recovered")
    return f"cycles_to_safe={n}"


def test_malformed_lcm(r, args):
    to_run(r)
    rng = np.random.default_rng(7)
    before = r.status.lcm_rejected
    for i in range(300):  # 10 per period, every channel the daemon listens to
        junk = rng.integers(0, 256, size=int(rng.integers(0, 200)), dtype=np.uint8).tobytes()
        r.lc.publish([r.ch["navigation"], r.ch["supervisor"], r.ch["clock"]][i % 3], junk)
        if i % 10 == 9:
            r.step()
    r.run_for(0.5)
    expect(r.proc.poll() is None, "uvmsd died")
    rejected = r.status.lcm_rejected - before
    expect(rejected >= 290, f"only {rejected} of 300 malformed messages counted as rejected")
    expect(r.mode == "RUN", f"mode {r.mode} after malformed messages")
    # Valid type (the fingerprint check passes), hostile content: every one rejected and counted.
    hostile = []
    for _ in range(10):
        for mutate in (
            lambda m: setattr(m.pose, "position", [float("nan"), 0.0, 0.0]),
            lambda m: setattr(m.pose, "orientation", [0.5, 0.0, 0.0, 0.0]),  # not a unit quaternion
            lambda m: setattr(m, "velocity", [1e300, 0.0, 0.0, 0.0, 0.0, 0.0]),
            lambda m: setattr(m.pose, "position", [1e12, 0.0, 0.0]),
            lambda m: setattr(m, "agent_id", r.agent_id + 1),
        ):
            hostile.append(("nav", mutate))
        for mutate in (
            lambda m: setattr(m, "command", 99),
            lambda m: (setattr(m, "has_goal", True), setattr(m.goal, "position", [float("inf"), 0.0, 0.0])),
            lambda m: setattr(m, "agent_id", r.agent_id + 7),
        ):
            hostile.append(("sup", mutate))
    before = r.status.lcm_rejected
    for i, (kind, mutate) in enumerate(hostile):
        if kind == "nav":
            m = r.navigation_message()
            mutate(m)
            r.publish_navigation(m)
        else:
            m = supervisor_command_t()
            m.agent_id = r.agent_id
            m.seq = 10**6 + i
            m.command = supervisor_command_t.SHUTDOWN
            m.goal.orientation = [1.0, 0.0, 0.0, 0.0]
            mutate(m)
            r.publish_supervisor_message(m)
        if i % 8 == 7:
            r.step()
    r.run_for(0.2)
    typed = r.status.lcm_rejected - before
    expect(r.proc.poll() is None, "uvmsd died (or took a hostile SHUTDOWN) on typed hostile messages")
    expect(typed >= len(hostile), f"only {typed} of {len(hostile)} typed hostile messages rejected")
    expect(r.mode == "RUN", f"mode {r.mode} after typed hostile messages")
    return f"rejected={rejected} typed_hostile_rejected={typed}/{len(hostile)}"


def test_bus_errors(r, args):
    """Error frames, controller overflows and malformed datagrams are counted and change nothing; a
    bus-off (CAN_ERR_BUSOFF, can.bus_off: fault) gives FAULT with every joint command zero within 2
    cycles of the injection (cycle 1: the frame is on the bus before the daemon's next cycle); RESET_FAULTS
    while the controller is still off is refused; once it restarted (CAN_ERR_RESTARTED) RESET_FAULTS
    checks and configures the nodes again (INIT, NMT reset communication, SDO), then HOLD and RUN."""
    to_run(r)
    before = (r.status.can_rx_malformed, r.status.can_rx_overruns, r.status.can_error_frames)
    injected = r.drives.inject_bus_garbage()
    r.run_for(0.3)
    after = (r.status.can_rx_malformed, r.status.can_rx_overruns, r.status.can_error_frames)
    counted = sum(after) - sum(before)
    expect(counted > 0, f"bus errors not counted (injected {injected}, counters {before} -> {after})")
    expect(bool(faults_with(r, fault_report_t.BUS_ERROR, active=None)), "no BUS_ERROR report")
    expect(r.proc.poll() is None, "uvmsd died")
    expect(r.mode == "RUN", f"mode {r.mode} after error frames that change no controller state")

    r.drives.inject_controller_state("bus_off")

    def safe():
        return r.mode == "FAULT" and r.status.hold_reason == "CAN bus off" and np.all(joint_commands(r) == 0)

    n_safe = cycles_until(r, safe, 10)
    expect(0 < n_safe <= 2, f"bus-off: FAULT with joints stopped after {n_safe} cycles (> 2)")
    expect(bool(faults_with(r, fault_report_t.BUS_OFF)), "no BUS_OFF report")
    r.supervisor_command = supervisor_command_t.RESET_FAULTS
    r.run_for(0.5)
    expect(r.mode == "FAULT", f"{r.mode} after RESET_FAULTS with the controller still bus-off")
    r.drives.inject_controller_state("restarted")
    seen = set()
    ok = False
    for _ in range(int(round(5.0 / r.dt))):
        r.step()
        seen.add(r.mode)
        if r.mode == "HOLD":
            ok = True
            break
    expect(ok and "INIT" in seen, f"no INIT -> HOLD after the restart and RESET_FAULTS (modes {seen})")
    r.supervisor_command = supervisor_command_t.RUN
    expect(r.run_until(lambda: r.mode == "RUN", 3.0), f"no RUN after the recovery (mode {r.mode})")
    return (
        f"injected={injected} counted={counted} malformed/overruns/error_frames={after} "
        f"bus_off_cycles_to_safe={n_safe} recovery_modes={sorted(seen)}"
    )


def executed_commands(r: HilRunner) -> tuple[np.ndarray, np.ndarray]:
    """What the joint motors and the thruster motors execute (0 for a drive that does not follow)."""
    thr = np.asarray([d.commanded_velocity if d.following else 0.0 for d in r.drives.thrusters], dtype=float)
    return joint_commands(r), thr


def test_daemon_killed(r, args):
    """uvmsd killed with SIGKILL mid-mission: no master any more, so nothing commands the drives; each
    drive's consumer heartbeat (0x1016, on the daemon's heartbeat, can.master_heartbeat) expires and the
    drive takes its fault reaction on its own: every joint and thruster at 0 within drive_timeout_ms + one
    cycle of the simulated time (the drives keep being processed on the lockstep clock, which no longer
    waits for the dead daemon), EMCY 0x8130, Fault."""
    hb = r.cfg["can"]["master_heartbeat"]
    timeout = float(hb["drive_timeout_ms"]) / 1000.0
    to_run(r)
    r.run_for(1.0)
    joints, thrusters = executed_commands(r)
    expect(np.linalg.norm(joints) > 0 and np.linalg.norm(thrusters) > 0, "joints or thrusters idle before")
    r.kill()
    t_kill = r.t  # the drives processed the daemon's last frames (its last heartbeat) at this time
    n = cycles_until(
        r, lambda: not np.any(executed_commands(r)[0]) and not np.any(executed_commands(r)[1]), 100
    )
    expect(n > 0, "the drives kept moving without their master")
    t_safe = r.t - t_kill
    expect(
        t_safe <= timeout + r.dt + 1e-9,
        f"all drives at 0 only {t_safe:.3f} s after the kill (> {timeout} + 1 cycle)",
    )
    expect(t_safe >= timeout - 1e-9, f"drives stopped {t_safe:.3f} s after the kill: before their timeout?")
    states = {d.node_id: (d.state, d.error_code) for d in r.drives.drives}
    expect(all(s == ("fault", 0x8130) for s in states.values()), f"drive states {states}")
    r.run_for(1.0)  # motors spin down with their own time constants, nothing restarts them
    joints, thrusters = executed_commands(r)
    expect(not np.any(joints) and not np.any(thrusters), "a drive followed its old target again")
    speed = max(abs(x) for x in r.drives.thruster_speeds())
    return (
        f"t_kill={t_kill:.2f} cycles_to_safe={n} t_safe_s={t_safe:.3f} (timeout {timeout}) "
        f"thruster_speed_after_1s={speed:.2f}"
    )


# ---------------------------------------------------------------- plausibility (attacks on navigation)
def _hold_here(r: HilRunner) -> np.ndarray:
    """RUN, then the supervisor's HOLD: the vehicle holds its pose; returns the simulated position."""
    to_run(r)
    r.supervisor_command = supervisor_command_t.HOLD
    expect(r.run_until(lambda: r.mode == "HOLD", 2.0), f"no HOLD on the supervisor's HOLD (mode {r.mode})")
    r.run_for(1.0)
    return r.vehicle.p.copy()


def _nav_attack(r: HilRunner, forge, counter: str, seconds: float = 5.0) -> str:
    """Hold the vehicle, send forge(real_sample) after every real navigation sample for `seconds`: the
    daemon keeps running and holding where it was, counts every forged sample under `counter` (and in
    implausible, lcm_rejected, last_rejection), and keeps taking the real samples (navigation never goes
    stale, so the test fails if plausible samples were rejected too)."""
    p0 = _hold_here(r)
    s0 = r.status
    sent = [0]

    def attack():
        m = forge(r.navigation_message())
        r.publish_navigation(m)
        sent[0] += 1

    r.extra_inputs = attack
    ages, modes = [], set()
    try:
        for _ in range(int(round(seconds / r.dt))):
            r.step()
            ages.append(r.status.navigation_age_s)
            modes.add((r.status.mode_name, r.status.hold_reason))
    finally:
        r.extra_inputs = None
    r.step()
    s = r.status
    drift = float(np.linalg.norm(r.vehicle.p - p0))
    counted = getattr(s, counter) - getattr(s0, counter)
    expect(r.proc.poll() is None, "uvmsd died")
    expect(modes == {("HOLD", "commanded")}, f"mode/hold reason changed under the attack: {modes}")
    expect(counted >= sent[0] - 1, f"{counted} of {sent[0]} forged samples counted in {counter}")
    expect(s.implausible - s0.implausible >= counted, "implausible does not include them")
    expect(s.lcm_rejected - s0.lcm_rejected >= counted, "lcm_rejected does not include them")
    expect(s.last_rejection.startswith(r.ch["navigation"] + ": "), f"last_rejection '{s.last_rejection}'")
    expect(max(ages) <= 2 * r.dt + 1e-9, f"real navigation not taken: age up to {max(ages):.3f} s")
    expect(drift <= 0.05, f"the holding vehicle moved {drift:.3f} m under the attack")
    return (
        f"forged={sent[0]} {counter}={counted} drift_m={drift:.4f} max_nav_age_s={max(ages):.3f} "
        f"last_rejection='{s.last_rejection}'"
    )


def test_nav_jump(r, args):
    """A sample 2 m off sent after each real one (measured before the check: the holding vehicle moved
    0.97 m in 5 s): rejected as a jump from the prediction of the last accepted sample."""

    def forge(m):
        m.utime += 1000  # 1 ms after the real one (newer, within the clock tolerance): only the pose is off
        m.pose.position = [m.pose.position[0] + 2.0, m.pose.position[1], m.pose.position[2]]
        return m

    return _nav_attack(r, forge, "nav_jump")


def test_nav_old(r, args):
    """A sample stamped 2 s in the past (with the pose of then, 1 m away): too old for the navigation
    timeout, rejected."""

    def forge(m):
        m.utime -= 2_000_000
        m.pose.position = [m.pose.position[0] - 1.0, m.pose.position[1], m.pose.position[2]]
        return m

    return _nav_attack(r, forge, "nav_too_old")


def test_nav_future(r, args):
    """A sample stamped 1 s ahead of the daemon's clock: rejected as from the future."""

    def forge(m):
        m.utime += 1_000_000
        m.pose.position = [m.pose.position[0], m.pose.position[1] + 1.0, m.pose.position[2]]
        return m

    return _nav_attack(r, forge, "nav_from_future")


def test_frame_overruns(r: HilRunner, args) -> str:
    """A burst of frames larger than the daemon's socket receive queue while it waits for the next tick:
    the kernel drops frames and the bus reports them (SO_RXQ_OVFL) as overruns; the daemon survives."""
    import can as _can

    to_run(r)
    before = r.status.can_rx_overruns
    burst = 3000
    junk = _can.Message(arbitration_id=0x7F0, is_extended_id=False, data=bytes(8))
    for _ in range(burst):
        r.drives.bus.send(junk)
    r.run_for(0.5)
    expect(r.proc.poll() is None, "uvmsd died")
    lost = r.status.can_rx_overruns - before
    expect(lost > 0, f"no overruns counted after a burst of {burst} frames")
    expect(bool(faults_with(r, fault_report_t.BUS_ERROR, active=None)), "no BUS_ERROR report")
    return f"burst={burst} overruns={lost} mode_after={r.mode}"


def test_realtime_loop(r: HilRunner, args) -> str:
    """The shipped vehicle configuration on the wall clock: uvmsd --monotonic (SCHED_FIFO + mlockall when
    permitted) against the drives running in real time as their own process; the daemon configures them
    over the bus and reports its loop statistics."""
    import subprocess

    import lcm as _lcm
    from uvms_msgs import daemon_status_t

    joints = [
        f"{j['node_id']},{j['counts_per_rad']},{j['velocity_counts_per_rad_s']},0,{q}"
        for j, q in zip(r.joint_axes, r.q0)
    ]
    thrusters = [f"{n},{r.thruster_velocity_scale},0.1" for n in r.thruster_nodes]
    keys = HilKeys(auth.fleet_ids([r.agent_id]))  # the shipped configuration authenticates
    drv = subprocess.Popen(
        [sys.executable, "-m", "uvms.hil.drives", "--bus", r.can_url, "--period", "0.002"]
        + [a for j in joints for a in ("--joint", j)]
        + [a for t in thrusters for a in ("--thruster", t)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        expect("ready" in drv.stdout.readline(), "drives did not start")
        lc = _lcm.LCM(r.lcm_url)
        seen = []
        lc.subscribe(r.ch["status"], lambda c, d: seen.append(daemon_status_t.decode(d)))
        d = subprocess.Popen(
            [
                args.uvmsd,
                "--config",
                str(ROOT / "config" / "uvmsd_single.yaml"),
                "--can",
                r.can_url,
                "--lcm",
                r.lcm_url,
                "--monotonic",
                "--duration",
                "4",
                "--key-file",
                str(keys.key_file),
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        t0 = time.monotonic()
        while d.poll() is None and time.monotonic() - t0 < 30:
            lc.handle_timeout(100)
        while lc.handle_timeout(50) > 0:  # the last statuses
            pass
        err = d.stderr.read()
        expect(d.returncode == 0, f"uvmsd exit {d.returncode}: {err[-500:]}")
        expect(seen, "no status messages")
        s = seen[-1]
        expect(not s.lockstep and s.rate_hz == 100.0, "not on the wall clock at 100 Hz")
        # The schedule grid is exact whatever the wake-up latency (a VM, or UML's timer): cycles run plus
        # periods skipped after overruns cover the 4 s. Latency figures are reported, not asserted.
        first = seen[0]  # published by the first cycle
        grid = s.cycles + s.skipped_cycles - (first.cycles + first.skipped_cycles)
        periods = round((s.t - first.t) / 0.01)
        expect(s.t - first.t > 3.0, f"ran only {s.t - first.t:.2f} s")
        expect(grid == periods, f"{grid} cycles + skipped periods for {periods} periods of the grid")
        # Configured over the bus: INIT -> HOLD (no navigation or supervisor here). The Python drives run
        # on the wall clock too: under CPU load a late heartbeat may later latch a FAULT; reported.
        expect(any(m.mode_name == "HOLD" for m in seen), f"drives never configured: last mode {s.mode_name}")
        expect(
            s.wakeup_latency_p50_s > 0 and s.wakeup_latency_p99_s >= s.wakeup_latency_p50_s,
            "no latency stats",
        )
        return (
            f"cycles={s.cycles} skipped={s.skipped_cycles} misses={s.deadline_misses} "
            f"sched_fifo={s.realtime_sched} "
            f"mlockall={s.memory_locked} wakeup_p50_us={s.wakeup_latency_p50_s * 1e6:.0f} "
            f"p99_us={s.wakeup_latency_p99_s * 1e6:.0f} max_us={s.wakeup_latency_max_s * 1e6:.0f} "
            f"cycle_mean_us={s.cycle_time_mean_s * 1e6:.0f} mode={s.mode_name}"
        )
    finally:
        drv.stdin.write("quit\n")
        drv.stdin.flush()
        try:
            drv.wait(timeout=5)
        except subprocess.TimeoutExpired:
            drv.kill()
        keys.close()


def test_fleet(r: HilRunner, args) -> str:
    """Two vehicles, two independent single-vehicle daemons (config/uvmsd_hil.yaml, each its own agent
    id, CAN bus and goal: its grasp frame of the object at the goal), one lockstep clock. Both start
    where their arm at q0 holds the object at coop_2.yaml's object_start with their grasp. Agent 2's
    daemon is killed mid-transport: its drives stop on their own (consumer heartbeat), the clock goes on
    without its acks and agent 1 is not disturbed; restarted, it configures its drives again, the
    operator's RESET_FAULTS clears their heartbeat fault, and both bring their object within 1 cm /
    0.01 rad."""
    from uvms.hil.fleet import HilFleet, fleet_scenario

    # A short transport (0.3 m, 5 deg) keeps the suite fast; the shipped goal is `uvmsctl hil coop`'s.
    scen = fleet_scenario(2)
    goal = scen.object_start.copy()
    goal[:3, 3] += [0.3, 0.2, 0.1]
    c, s_ = np.cos(np.radians(5.0)), np.sin(np.radians(5.0))
    goal[:3, :3] = goal[:3, :3] @ np.array([[1, 0, 0], [0, c, -s_], [0, s_, c]])
    out = Path(args.out) / "fleet" if args.out else Path("/tmp/uvms_hil_fleet")
    f = HilFleet(scen, out, backend=args.backend, uvmsd=args.uvmsd, goal=goal)
    v1, v2 = f.vehicle(1), f.vehicle(2)
    expect(v1.can_url != v2.can_url, f"one bus for both vehicles: {v1.can_url}")
    modes1 = set()

    def watch(*_):
        modes1.add(v1.mode)

    try:
        f.start()
        # Start poses from the C++ scenario: both grasps at the object start (our own kinematics).
        for v, a in zip(f.vehicles, scen.agents):
            err = np.linalg.norm(v.tool_pose()[:3, 3] - scen.object_start[:3, 3])
            expect(err < 1e-9, f"agent {a.agent_id}'s tool starts {err:.3g} m from the object")
        both_run = False
        for _ in range(int(round(10.0 / f.dt))):
            f.step()
            if v1.mode == "RUN" and v2.mode == "RUN":
                both_run = True
                break
        expect(both_run, f"daemons not in RUN within 10 s (modes {v1.mode}, {v2.mode})")
        f.run(3.0, tol_m=0.0, tol_rad=0.0, progress=watch)  # mid-transport
        expect(np.linalg.norm(v2.drives.joint_targets()) > 0, "agent 2's arm not commanded before the kill")
        f.kill(2)
        t_kill = f.t
        targets = list(v2.drives.joint_targets())
        f.run(1.0, tol_m=0.0, tol_rad=0.0, progress=watch)
        expect(list(v2.drives.joint_targets()) == targets, "agent 2's drives got new targets after the kill")
        expect(
            not any(d.following for d in v2.drives.drives), "agent 2's drives still follow without a master"
        )
        f.restart(2)
        t_restart = f.t
        _reset_faults(f, v2, progress=watch)
        reached = f.run(args.mission_time, tol_m=0.01, tol_rad=0.01, progress=watch)
        summ = f.summary()
        expect(reached, f"objects not within 1 cm / 0.01 rad (own estimates): {summ['agents']}")
        expect(modes1 == {"RUN"}, f"agent 1 left RUN while agent 2 was killed/restarted: {modes1}")
        for k, a in summ["agents"].items():
            expect(
                a["simulated_position_error_m"] <= 0.02 and a["simulated_orientation_error_rad"] <= 0.02,
                f"agent {k}'s simulated object error {a['simulated_position_error_m']:.4f} m",
            )
            expect(a["cycle_allocations"] == 0, f"agent {k}: {a['cycle_allocations']} allocations in cycles")
        a1, a2 = summ["agents"]["1"], summ["agents"]["2"]
        expect(v1.status.deadline_misses == 0, f"agent 1: {v1.status.deadline_misses} deadline misses")
        expect(not faults_with(v1, fault_report_t.HEARTBEAT_LOST), "agent 1 lost a heartbeat")
        # Every cycle of agent 1 published and acked: telemetry every cycle on its own channels.
        expect(
            a1["cycles_reported"] == f.clock.seq + 1, f"{a1['cycles_reported']} states, {f.clock.seq} ticks"
        )
        (out / "summary.json").write_text(json.dumps(summ, indent=2) + "\n")
    finally:
        rc = f.stop()
    expect(rc == {1: 0, 2: 0}, f"uvmsd exit status {rc}")
    expect(f.log_path.stat().st_size > 0, "empty LCM log")
    return (
        f"t_kill={t_kill:.2f} t_restart={t_restart:.2f} time_to_1cm_s={a1['time_to_1cm_s']},"
        f"{a2['time_to_1cm_s']} final_error_m={a1['final_position_error_m']:.4f},"
        f"{a2['final_position_error_m']:.4f} sim_s={summ['sim_time_s']:.1f} steps={summ['steps']} "
        f"realised_twist_mismatch={summ['max_realised_twist_mismatch']:.3g} "
        f"cycle_allocations=" + ",".join(str(a["cycle_allocations"]) for a in summ["agents"].values())
    )


def _coop_fleet(args, name: str, insecure: bool = False, link=None):
    """Two cooperating daemons (config/uvmsd_coop_hil.yaml: weighted policy, agreement delay 1) on the
    shipped scenario (config/coop_2.yaml: goal (8, 5, 1) m, 30 deg about X), started to RUN; with
    `link` (LinkParams) their exchange goes through uvms-linkd."""
    from uvms.hil.fleet import HilFleet, fleet_scenario

    out = Path(args.out) / name if args.out else Path(f"/tmp/uvms_hil_{name}")
    f = HilFleet(
        fleet_scenario(2),
        out,
        template=ROOT / "config" / "uvmsd_coop_hil.yaml",
        backend=args.backend,
        uvmsd=args.uvmsd,
        insecure=insecure or args.insecure,
        link=link,
    )
    expect(f.cooperative, "uvmsd_coop_hil.yaml has no cooperation section")
    try:
        f.start()
        ok = False
        for _ in range(int(round(10.0 / f.dt))):
            f.step()
            if all(v.mode == "RUN" for v in f.vehicles):
                ok = True
                break
        expect(ok, f"daemons not in RUN within 10 s: {[v.mode for v in f.vehicles]}")
    except BaseException:
        f.stop()
        raise
    return f, out


def _reset_faults(f, v, progress=None, max_s: float = 10.0) -> None:
    """A restarted daemon finds its drives in Fault (they stopped on their own when it died): the
    operator's RESET_FAULTS, once the daemon reports FAULT, brings it to HOLD; then RUN again."""
    for want, command in (("FAULT", None), ("HOLD", supervisor_command_t.RESET_FAULTS)):
        if command is not None:
            v.supervisor_command = command
        for _ in range(int(round(max_s / f.dt))):
            if v.status is not None and v.mode == want:
                break
            f.step()
            if progress is not None:
                progress()
        expect(v.mode == want, f"agent {v.agent_id}: {v.mode} after its restart, not {want}")
    v.supervisor_command = supervisor_command_t.RUN


def _commanded_twists(f, agent: int) -> tuple[np.ndarray, np.ndarray]:
    rec = f.records[agent]
    return np.asarray(rec.t), np.asarray(rec.tool_twist)


def test_fleet_coop(r: HilRunner, args) -> str:
    """The paper's cooperative transport on two vehicles in hardware-in-the-loop: both daemons bring the
    object within 1 cm / 0.01 rad by their own estimates, the object twists they command agree to 1e-9
    in every cycle (the same common velocity from the same proposals), no heap allocation in any cycle;
    summary.json has the simulation's per-agent figures, and how far the same scenario in the
    simulation is at that time (reported: mid-approach the daemons' dynamics lag the kinematic agents
    by about 0.2 s; fleet_coop_sim compares the ends)."""
    f, out = _coop_fleet(args, "fleet_coop")
    try:
        reached = f.run(args.mission_time, tol_m=0.01, tol_rad=0.01)
        summ = f.summary()
        summ["simulation"] = f.simulation_difference()
        (out / "summary.json").write_text(json.dumps(summ, indent=2) + "\n")
        for key in ("speed_ratio", "max_safety_row_violation", "min_joint_margin_rad", "max_tilt_rad"):
            for k, x in summ[key].items():
                expect(x is not None and math.isfinite(x), f"agent {k}: {key} = {x}")
        for k, fin in summ["final_safety_activations"].items():
            expect(
                {"joint_limits", "manipulability", "horizontal_attitude", "vehicle_distance"} <= set(fin),
                f"agent {k}: final_safety_activations has only {sorted(fin)}",
            )
            expect(all(0.0 <= a <= 1.0 for row in fin.values() for a in row), f"agent {k}: activations {fin}")
        expect(summ["law"] == "constrained", f"law {summ['law']}")
        expect(reached, f"objects not within 1 cm / 0.01 rad (own estimates): {summ['agents']}")
        t, tw = _commanded_twists(f, 1)
        expect(np.abs(tw).max() > 1e-3, "agent 1 commanded no object motion")
        mismatch = summ["max_commanded_twist_mismatch"]
        expect(mismatch <= 1e-9, f"commanded object twists differ by {mismatch:.3g} (> 1e-9)")
        for k, a in summ["agents"].items():
            expect(a["cycle_allocations"] == 0, f"agent {k}: {a['cycle_allocations']} allocations in cycles")
            expect(a["deadline_misses"] == 0, f"agent {k}: {a['deadline_misses']} deadline misses")
            expect(a["cycles_reported"] == f.clock.seq + 1, f"agent {k}: {a['cycles_reported']} states")
        for v in f.vehicles:
            expect(v.status.coop_mode == "cooperating", f"agent {v.agent_id}: {v.status.coop_mode}")
    finally:
        rc = f.stop()
    expect(rc == {1: 0, 2: 0}, f"uvmsd exit status {rc}")
    a1, a2 = summ["agents"]["1"], summ["agents"]["2"]
    return (
        f"final_error_m={a1['final_position_error_m']:.4f},{a2['final_position_error_m']:.4f} "
        f"final_error_rad={a1['final_orientation_error_rad']:.4f},{a2['final_orientation_error_rad']:.4f} "
        f"time_to_1cm_s={a1['time_to_1cm_s']},{a2['time_to_1cm_s']} "
        f"commanded_twist_mismatch={summ['max_commanded_twist_mismatch']:.2e} "
        f"realised_twist_mismatch={summ['max_realised_twist_mismatch']:.2e} sim_s={summ['sim_time_s']:.1f} "
        f"cycle_allocations={a1['cycle_allocations']},{a2['cycle_allocations']} "
        f"from_simulation_mm="
        + ",".join(f"{d * 1e3:.3f}" for d in summ["simulation"]["position_difference_m"].values())
        + " speed_ratio="
        + ",".join(f"{x:.3f}" for x in summ["speed_ratio"].values())
        + " max_safety_row_violation="
        + ",".join(f"{x:.3g}" for x in summ["max_safety_row_violation"].values())
    )


def _fleet_over_link(args, profile: str, tol_m: float, tol_rad: float, after=None) -> tuple[dict, dict, bool]:
    """The two-vehicle transport with the daemons' exchange through uvms-linkd over `profile`: the
    summary, the bridge's counters and whether both own estimates came within tol_m / tol_rad.
    after(fleet), if given, runs at the end (its result in summary["forged"])."""
    from uvms._core import coop as _coop

    link = _coop.link_profile(profile)
    f, out = _coop_fleet(args, f"fleet_coop_{profile}", link=link)
    try:
        expect(f.bridge is not None and f.bridge.running, "uvms-linkd not running")
        reached = f.run(args.mission_time, tol_m=tol_m, tol_rad=tol_rad)
        summ = f.summary(tol_m, tol_rad)
        for k, a in summ["agents"].items():
            expect(a["cycle_allocations"] == 0, f"agent {k}: {a['cycle_allocations']} allocations in cycles")
            expect(a["deadline_misses"] == 0, f"agent {k}: {a['deadline_misses']} deadline misses")
        modes = {v.agent_id: v.status.coop_mode for v in f.vehicles}
        if after is not None:
            summ["auth_bad_tag_before_forgery"] = {v.agent_id: v.status.auth_bad_tag for v in f.vehicles}
            summ["forged"] = after(f)
    finally:
        rc = f.stop()
    expect(rc == {1: 0, 2: 0}, f"uvmsd exit status {rc}")
    counters = f.clock.bridge_summaries[0]
    summ["link_counters"] = counters
    (out / "summary.json").write_text(json.dumps(summ, indent=2) + "\n")
    # The daemons kept the link's discipline (rate, TDMA slot, one packet per window): nothing refused but
    # the forged packet, which the bridge takes for a second transmission from agent 1's modem (in its
    # window: refused as already_sent; a window without agent 1's own would have carried it).
    allowed = 1 if after is not None else 0
    expect(
        counters["rejected"] <= allowed and set(counters["rejections"]) <= {"already_sent"},
        f"uvms-linkd refused {counters['rejections']}",
    )
    expect(counters["forwarded"] > 0 and counters["lost"] > 0, f"link counters {counters}")
    expect(
        counters["model"]["delivered"] + counters["model"]["lost"] == counters["model"]["copies"],
        f"link model counters {counters['model']}",
    )
    summ["final_coop_modes"] = modes
    return summ, counters, reached


def _link_figures(summ: dict, counters: dict) -> str:
    a1, a2 = summ["agents"]["1"], summ["agents"]["2"]
    return (
        f"final_error_mm={a1['final_position_error_m'] * 1e3:.3f},{a2['final_position_error_m'] * 1e3:.3f} "
        f"final_error_mrad={a1['final_orientation_error_rad'] * 1e3:.3f},"
        f"{a2['final_orientation_error_rad'] * 1e3:.3f} "
        f"time_to_1cm_s={a1['time_to_1cm_s']},{a2['time_to_1cm_s']} "
        f"sim_s={summ['sim_time_s']:.1f} forwarded={counters['forwarded']} lost={counters['lost']} "
        f"bytes={counters['bytes']} modes={summ['final_coop_modes']} "
        f"stretch_mm={summ['max_object_stretch_m'] * 1e3:.3g}"
    )


def _forge_packet(f) -> dict[str, int]:
    """A compact packet in agent 2's name with a wrong (zero) tag, published on agent 1's link network
    as an intruder there would: agent 1 counts it in auth_bad_tag and keeps cooperating."""
    import lcm as _lcm
    from uvms._core import coop as _coop
    from uvms.hil.link_bridge import link_url

    v1 = f.vehicle(1)
    before = v1.status.auth_bad_tag
    slot = int(round(f.t / f.dt))
    forged = _coop.compact_encode("weighted", 2, slot % 256, slot, xdot=[1.0, 0, 0, 0, 0, 0], mu=1e-3)
    obj = v1.cfg["cooperation"].get("object", "OBJ")
    _lcm.LCM(link_url(0)).publish(f"COOP_{obj}_PKT", forged)
    for _ in range(10):
        f.step()
    return {"bad_tag": v1.status.auth_bad_tag - before, "mode": v1.status.coop_mode}


def test_fleet_coop_tether(r: HilRunner, args) -> str:
    """Two daemons through uvms-linkd over the tether profile (100 Hz, 10 ms, 1 % loss): both own
    estimates within 0.5 mm / 0.5 mrad of the goal (the shared estimate), cooperating at the end; every
    partner packet's tag verified, a forged one refused."""
    summ, counters, reached = _fleet_over_link(args, "tether", 5e-4, 5e-4, after=_forge_packet)
    expect(reached, f"not within 0.5 mm / 0.5 mrad: {_link_figures(summ, counters)}")
    expect(set(summ["final_coop_modes"].values()) == {"cooperating"}, f"modes {summ['final_coop_modes']}")
    forged = summ["forged"]
    expect(forged == {"bad_tag": 1, "mode": "cooperating"}, f"forged packet: {forged}")
    expect(summ["auth_bad_tag_before_forgery"] == {1: 0, 2: 0}, f"{summ['auth_bad_tag_before_forgery']}")
    stretch = summ["max_object_stretch_m"]
    expect(stretch < 1e-3, f"the commands stretch the object by {stretch * 1e3:.3g} mm (>= 1 mm)")
    return _link_figures(summ, counters) + f" forged_bad_tag={forged['bad_tag']}"


def test_fleet_coop_acoustic(r: HilRunner, args) -> str:
    """Two daemons through uvms-linkd over the acoustic profile (TDMA 1-s slots, 0.5 s, 20 % loss in
    bursts, 460 bit/s): both own estimates within 2 cm / 0.02 rad, or every daemon safe in the object
    hold; none diverges, and the object twists they command stretch the object by less than 2 cm."""
    summ, counters, reached = _fleet_over_link(args, "acoustic", 0.02, 0.02)
    safe = set(summ["final_coop_modes"].values()) <= {"holding_object", "fading_out"}
    expect(reached or safe, f"neither within 2 cm nor safe: {_link_figures(summ, counters)}")
    stretch = summ["max_object_stretch_m"]
    expect(stretch < 0.02, f"the commands stretch the object by {stretch * 1e3:.3g} mm (>= 2 cm)")
    for k, a in summ["agents"].items():
        expect(a["final_position_error_m"] < 10.0, f"agent {k} diverged: {a['final_position_error_m']} m")
    return _link_figures(summ, counters) + f" reached={reached}"


def test_fleet_coop_kill(r: HilRunner, args) -> str:
    """A partner's daemon dies mid-transport (SIGKILL): the other fades its cooperation out once the
    partner has been silent for exchange_timeout_s and holds the object within exchange_timeout_s +
    fade_time_s, with no jump in its commanded object twist; the partner restarted, both cooperate again
    and bring the object to the goal."""
    f, out = _coop_fleet(args, "fleet_coop_kill")
    coop = yaml.safe_load((ROOT / "config" / "uvmsd_coop_hil.yaml").read_text())["cooperation"]
    timeout, fade = float(coop["exchange_timeout_s"]), float(coop["fade_time_s"])
    v1 = f.vehicle(1)
    try:
        f.run(10.0, tol_m=0.0, tol_rad=0.0)  # mid-transport
        expect(v1.status.coop_mode == "cooperating", f"agent 1 {v1.status.coop_mode} before the kill")
        f.kill(2)
        t_kill = f.t
        modes = {}
        for _ in range(int(round((timeout + fade + 1.0) / f.dt))):
            f.step()
            modes.setdefault(v1.status.coop_mode, f.t)
        expect("holding_object" in modes, f"agent 1 never held the object: {modes}")
        t_hold = modes["holding_object"] - t_kill
        expect(
            modes.get("fading_out", 1e9) - t_kill >= timeout - 1e-9,
            f"agent 1 faded out {modes.get('fading_out', 0) - t_kill:.2f} s after the kill (< {timeout})",
        )
        expect(t_hold <= timeout + fade + 3 * f.dt, f"object hold {t_hold:.2f} s after the kill")
        t, tw = _commanded_twists(f, 1)
        before = (t > t_kill - 2.0) & (t <= t_kill)
        after = t > t_kill
        steps = np.linalg.norm(np.diff(tw, axis=0), axis=1)
        typical = steps[before[1:]].max()
        worst = steps[after[1:]].max()
        # No jump: the fade's bell moves the command by at most pi/2 * dt / fade of its size per cycle.
        bound = typical + np.pi / 2 * f.dt / fade * np.linalg.norm(tw[before], axis=1).max() * 1.5
        expect(worst <= bound, f"commanded object twist stepped {worst:.3g} in one cycle (bound {bound:.3g})")
        expect(np.linalg.norm(tw[-1]) <= 1e-9, f"object twist {np.linalg.norm(tw[-1]):.3g} while holding")
        f.restart(2)
        t_restart = f.t
        _reset_faults(f, f.vehicle(2))
        ok = False
        for _ in range(int(round(10.0 / f.dt))):
            f.step()
            if all(v.mode == "RUN" and v.status.coop_mode == "cooperating" for v in f.vehicles):
                ok = True
                break
        expect(
            ok, f"not cooperating again 10 s after the restart: {[v.status.coop_mode for v in f.vehicles]}"
        )
        t_resume = f.t - t_restart
        # ... and the transport goes on to the goal.
        reached = f.run(args.mission_time, tol_m=0.01, tol_rad=0.01)
        summ = f.summary()
        expect(reached, f"objects not within 1 cm / 0.01 rad after the restart: {summ['agents']}")
        (out / "summary.json").write_text(json.dumps(summ, indent=2) + "\n")
        for k, a in summ["agents"].items():
            expect(a["cycle_allocations"] == 0, f"agent {k}: {a['cycle_allocations']} allocations in cycles")
    finally:
        rc = f.stop()
    expect(rc == {1: 0, 2: 0}, f"uvmsd exit status {rc}")
    return (
        f"t_kill={t_kill:.2f} fading_out_after_s={modes.get('fading_out', 0) - t_kill:.2f} "
        f"holding_after_s={t_hold:.2f} (timeout {timeout} + fade {fade}) max_twist_step={worst:.3g} "
        f"(before the kill {typical:.3g}) cooperating_again_after_restart_s={t_resume:.2f} "
        f"goal_reached_at_s={f.t:.2f}"
    )


def test_exchange_bounds(r: HilRunner, args) -> str:
    """Forged exchange messages in agent 2's name on a cooperating pair: seq = 2^31 - 1 (would make every
    later real message "out of order"), mu = 1e6 (would take all the weight), xdot = 1e300. Agent 1
    rejects each (exchange_out_of_bounds, bounds from its configuration: twist, weight, one exchange
    timeout of slots ahead) while it keeps combining agent 2's real proposals of every slot: both stay in
    RUN, cooperating, with a fresh partner every cycle. This plays a faulty partner, not an outsider (whose
    forged messages stop at the tag, attack_* tests): the daemons run --insecure, so that the messages
    reach the bounds, which must hold on their own."""
    from uvms_msgs import coop_twist_mu_t

    f, out = _coop_fleet(args, "exchange_bounds", insecure=True)
    v1, v2 = f.vehicle(1), f.vehicle(2)
    kinds = {
        "seq": lambda m, k: setattr(m, "seq", 2**31 - 1),
        "mu": lambda m, k: setattr(m, "mu", 1e6),
        "xdot": lambda m, k: setattr(m, "xdot", [1e300, 0.0, 0.0, 0.0, 0.0, 0.0]),
    }
    per_kind = 50
    try:
        f.run(3.0, tol_m=0.0, tol_rad=0.0)
        expect(v1.status.coop_mode == "cooperating", f"agent 1 {v1.status.coop_mode} before the attack")
        s0 = v1.status
        seen = set()
        sent = 0
        for mutate in kinds.values():
            for _ in range(per_kind):
                k = int(round((f.t + f.dt) / f.dt))  # the slot of the coming cycle (shared clock)
                m = coop_twist_mu_t()
                m.agent_id = 2
                m.seq = k
                m.xdot = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]
                m.mu = 0.01
                mutate(m, k)
                f.publish_exchange("COOP_BAR_TWIST_MU", m.encode())
                sent += 1
                f.step()
                for v in (v1, v2):
                    seen.add((v.agent_id, v.mode, v.status.coop_mode, v.status.coop_partners_fresh))
        f.run(1.0, tol_m=0.0, tol_rad=0.0)
        s = v1.status
        counted = s.exchange_out_of_bounds - s0.exchange_out_of_bounds
        for v in (v1, v2):
            expect(v.proc.poll() is None, f"agent {v.agent_id}'s uvmsd died")
        expect(
            seen == {(1, "RUN", "cooperating", 1), (2, "RUN", "cooperating", 1)},
            f"mode, cooperation or partner freshness changed under the attack: {sorted(seen)}",
        )
        expect(counted == sent, f"agent 1 counted {counted} of {sent} forged messages out of bounds")
        expect(s.implausible - s0.implausible >= counted, "implausible does not include them")
        expect(v1.status.coop_mode == "cooperating", f"agent 1 {v1.status.coop_mode} after the attack")
    finally:
        rc = f.stop()
    expect(rc == {1: 0, 2: 0}, f"uvmsd exit status {rc}")
    return f"forged={sent} ({', '.join(kinds)}) exchange_out_of_bounds={counted} states={sorted(seen)}"


def test_fleet_coop_sim(r: HilRunner, args) -> str:
    """Simulation and hardware-in-the-loop agree: the shipped two-vehicle scenario run for its whole
    duration by the two daemons (drives, dynamics, the rigid object, exchange over LCM) and by the
    simulation (uvmsctl sim coop) ends with each agent's object, by its own estimate, within 2 mm of the
    other run's."""
    f, out = _coop_fleet(args, "fleet_coop_sim")
    duration = float(yaml.safe_load(Path(f.scenario.config).read_text())["duration"])
    try:
        f.run(duration - f.t, tol_m=0.0, tol_rad=0.0)  # no early stop: the scenario's whole duration
        summ = f.summary()
        summ["simulation"] = f.simulation_difference()
        (out / "summary.json").write_text(json.dumps(summ, indent=2) + "\n")
    finally:
        rc = f.stop()
    expect(rc == {1: 0, 2: 0}, f"uvmsd exit status {rc}")
    diff = summ["simulation"]["position_difference_m"]
    for k, d in diff.items():
        expect(d <= 0.002, f"agent {k}: the daemons end {d * 1e3:.3f} mm from the simulation (> 2 mm)")
    return (
        f"simulated_s={summ['simulation']['simulated_s']:.2f} "
        f"from_simulation_mm="
        + ",".join(f"{d * 1e3:.3f}" for d in diff.values())
        + " final_error_mm="
        + ",".join(f"{a['final_position_error_m'] * 1e3:.3f}" for a in summ["agents"].values())
        + " final_error_mrad="
        + ",".join(f"{a['final_orientation_error_rad'] * 1e3:.3f}" for a in summ["agents"].values())
    )


def _chromium_renders(report: Path) -> tuple[str, str]:
    """Open report.html in headless Chromium; the page's own check of its images and 3D view
    (data-images-ok "n/m", data-view-ok "yes")."""
    import shutil
    import subprocess

    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    expect(exe is not None, "chromium is not installed (dev.sh installs it)")
    r = subprocess.run(
        [
            exe,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--virtual-time-budget=30000",
            "--dump-dom",
            report.resolve().as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    import re

    imgs = re.search(r'data-images-ok="([0-9]+/[0-9]+)"', r.stdout)
    view = re.search(r'data-view-ok="(\w+)"', r.stdout)
    expect(imgs is not None and view is not None, f"report did not run its check: {r.stderr[-500:]}")
    return imgs.group(1), view.group(1)


def _demo_log_replays(out: Path, s: dict) -> str:
    """The demo's log replays with `uvmsctl replay` and with lcm-logplayer (each into LCM's file://
    provider: a copy of every event, no packet), and `uvmsctl plot` redraws the report's plots from it."""
    import subprocess

    import lcm as _lcm
    from uvms.cli import main as uvmsctl

    log = Path(s["log"])
    events = [(ev.channel, ev.data) for ev in _lcm.EventLog(str(log), "r")]
    for name in ("uvmsctl", "lcm-logplayer"):
        copy = out / f"replayed_by_{name}.lcm"
        url = f"file://{copy}?mode=w"
        cmd = (
            [sys.executable, "-m", "uvms.cli", "replay", str(log), "--speed", "0", "--lcm-url", url]
            if name == "uvmsctl"
            else ["lcm-logplayer", "-s", "1000", "-l", url, str(log)]
        )
        subprocess.run(cmd, check=True, capture_output=True, timeout=600)
        got = [(ev.channel, ev.data) for ev in _lcm.EventLog(str(copy), "r")]
        expect(got == events, f"{name}: {len(got)} of {len(events)} events replayed (or changed)")
    redrawn = out / "redrawn"
    expect(uvmsctl(["plot", str(log), "--out", str(redrawn)]) == 0, "uvmsctl plot failed on the demo log")
    want = sorted(str(Path(p).relative_to(out)) for p in s["plots"])
    have = sorted(str(p.relative_to(redrawn)) for p in redrawn.rglob("*.png"))
    expect(have == want, f"uvmsctl plot drew {have}, the report has {want}")
    return f"replayed_events={len(events)} redrawn_plots={len(have)}"


def test_demo(r: HilRunner, args) -> str:
    """The README's main job: `uvmsctl demo` (two uvmsd, simulated drives and dynamics, the supervisor
    running config/mission_coop_transport.yaml) ends with the object within 1 cm / 0.01 rad of the goal
    by every vehicle's own estimate, and a report.html that renders its plots and 3D view in Chromium."""
    from uvms.supervisor.demo import run_demo

    out = (Path(args.out) if args.out else Path("/tmp/uvms_hil")) / "demo"
    s = run_demo(out, backend=args.backend, uvmsd=Path(args.uvmsd), say=lambda text: None)
    expect(s["reached"], f"demo: {s['outcome']}")
    for k, v in s["vehicles"].items():
        expect(
            v["final_position_error_m"] <= 0.01 and v["final_orientation_error_rad"] <= 0.01,
            f"vehicle {k}: {v}",
        )
        expect(v["final_mode"] == "HOLD", f"vehicle {k} ends in {v['final_mode']} (on_end: hold)")
        expect(v["cycle_allocations"] == 0, f"vehicle {k}: {v['cycle_allocations']} allocations in cycles")
    expect([p["name"] for p in s["phases"]] == ["transport", "positioning"], f"phases {s['phases']}")
    expect(len(s["plots"]) >= 4 * len(s["vehicles"]), f"only {len(s['plots'])} plots")
    imgs, view = _chromium_renders(out / "report.html")
    n, m = (int(x) for x in imgs.split("/"))
    expect(n == m and m >= len(s["plots"]), f"report images decoded: {imgs}")
    expect(view == "yes", "report's 3D view did not draw")
    replayed = _demo_log_replays(out, s)
    return (
        f"outcome={s['outcome']} final_error_mm="
        + ",".join(f"{v['final_position_error_m'] * 1e3:.2f}" for v in s["vehicles"].values())
        + " phases="
        + ",".join(f"{p['name']}@{p['end_s']:.1f}s" for p in s["phases"])
        + f" report_images={imgs} view={view} {replayed}"
    )


def test_demo_kill(r: HilRunner, args) -> str:
    """One uvmsd killed in the middle of the demo: the supervisor notices within 1 s, aborts the mission
    to a safe hold (every vehicle it can reach holds: the survivor stops carrying the object), and the
    report says what happened."""
    from uvms.supervisor.demo import run_demo

    out = (Path(args.out) if args.out else Path("/tmp/uvms_hil")) / "demo_kill"
    s = run_demo(
        out, backend=args.backend, uvmsd=Path(args.uvmsd), kill_agent=2, kill_at_s=20.0, say=lambda text: None
    )
    expect(not s["reached"], "the mission reached its goal with a vehicle killed")
    expect(s["outcome"].startswith("aborted: vehicle 2 lost"), f"outcome {s['outcome']}")
    lost = s["lost_noticed_after_s"]
    expect(lost is not None and lost <= 1.0, f"the supervisor noticed the loss after {lost} s")
    v1 = s["vehicles"]["1"]
    expect(v1["final_mode"] == "HOLD", f"vehicle 1 ends in {v1['final_mode']}")
    speed = v1["final_object_speed_mps"]
    expect(speed < 0.005, f"vehicle 1 still moves the object at {speed:.3g} m/s after the abort")
    html = (out / "report.html").read_text()
    expect("vehicle 2 lost" in html and "ABORT" in html, "the report does not say what happened")
    return (
        f"outcome={s['outcome']!r} noticed_after_s={lost:.2f} vehicle1={v1['final_mode']} "
        f"final_object_speed_mps={speed:.2g}"
    )


# ---------------------------------------------------------------- attacks on the authenticated channels
# An attacker on the vehicle network (README "Security model"). Each test: the attack leaves the daemon
# running, its mode and goal unchanged and is counted in its daemon_status_t counter; then the same
# command, authentic, is obeyed (so the test can fail). The runner's periodic supervisor command is
# paused during an attack, so that a wrongly obeyed command could not be undone by the next one.
def command(r: HilRunner, cmd: int, goal: np.ndarray | None = None) -> bytes:
    """An unsigned supervisor_command_t for the runner's vehicle (goal: a world position)."""
    m = supervisor_command_t()
    m.utime = int(round(r.t * 1e6))
    m.agent_id = r.agent_id
    m.seq = 10**6
    m.command = cmd
    m.goal.orientation = [1.0, 0.0, 0.0, 0.0]
    if goal is not None:
        m.has_goal = True
        m.goal.position = [float(x) for x in goal]
    return m.encode()


def signed(r: HilRunner, payload: bytes, sender: int | None = None) -> bytes:
    """payload signed as the supervisor (default) or as another sender of the run's key file."""
    sender = r.supervisor_id if sender is None else sender
    if sender == r.supervisor_id:
        return r.keys.sign(sender, r.ch["supervisor"], payload)
    # Another sender's key (the vehicle's own): a fresh sequence number, no boot counter needed here.
    seq = (2**31 << 32) | 1
    return payload + auth.trailer(r.keys.keys[sender], r.ch["supervisor"], sender, seq, payload, r.tag_bytes)


def goal_in_use(r: HilRunner, goal: np.ndarray, tol_m: float = 0.05) -> bool:
    """The daemon's object position error (vehicle_state_t) matches the simulated truth's error from
    `goal`: the daemon steers to that goal."""
    truth = goal - r.tool_pose()[:3, 3]
    return float(np.linalg.norm(np.asarray(r.state.goal_position_error) - truth)) <= tol_m


def attack(
    r: HilRunner, data: bytes, seconds: float = 0.5, channel: str = "supervisor"
) -> tuple[set[str], dict[str, int]]:
    """Publish `data` on a channel of the runner (default the supervisor's) with the runner's own
    supervisor paused; the modes seen and the change of every security counter."""
    names = (
        "auth_bad_tag",
        "auth_replayed",
        "auth_unauthorised",
        "goals_rejected",
        "malformed",
        "implausible",
        "tick_too_far",
        "lcm_rejected",
    )
    before = {k: getattr(r.status, k) for k in names}
    r.supervisor_enabled = False
    r.lc.publish(r.ch[channel], data)
    modes = set()
    for _ in range(int(round(seconds / r.dt))):
        r.step()
        modes.add(r.mode)
    r.supervisor_enabled = True
    expect(r.proc.poll() is None, f"uvmsd exited with {r.proc.returncode} after the attack")
    return modes, {k: getattr(r.status, k) - before[k] for k in names}


def authenticated(r: HilRunner) -> None:
    expect(r.status is not None and not r.status.insecure, "daemon_status_t.insecure in an authenticated run")


def _mission_goal(r: HilRunner) -> np.ndarray:
    return np.asarray(r.goal_position, dtype=float)


def test_attack_unsigned_shutdown(r: HilRunner, args) -> str:
    r.start()
    to_run(r)
    modes, d = attack(r, command(r, supervisor_command_t.SHUTDOWN))
    expect(modes == {"RUN"}, f"modes {modes} after an unsigned SHUTDOWN")
    expect(d["auth_bad_tag"] == 1 and d["lcm_rejected"] == 1, f"counters {d}")
    expect(goal_in_use(r, _mission_goal(r)), "goal changed")
    # The supervisor's SHUTDOWN stops the daemon (cleanly: exit status 0) at its next cycle.
    r.lc.publish(r.ch["supervisor"], signed(r, command(r, supervisor_command_t.SHUTDOWN)))
    try:
        r.run_for(1.0)
        stopped = False
    except RuntimeError:  # the clock saw the daemon exit while waiting for its acknowledgement
        stopped = True
    expect(stopped and r.proc.wait(timeout=10) == 0, f"authentic SHUTDOWN not obeyed (exit {r.proc.poll()})")
    authenticated(r)
    return f"bad_tag={d['auth_bad_tag']} authentic_shutdown_exit=0"


def test_attack_forged_goal(r: HilRunner, args) -> str:
    to_run(r)
    r.run_for(0.5)
    far = np.array([1e15, 0.0, 0.0])
    modes, d1 = attack(r, command(r, supervisor_command_t.SET_GOAL, far))  # unsigned
    expect(modes == {"RUN"} and d1["auth_bad_tag"] == 1, f"unsigned SET_GOAL: modes {modes}, counters {d1}")
    # The supervisor's own key, but outside the operating area: refused with the reason in the status.
    modes, d2 = attack(r, signed(r, command(r, supervisor_command_t.SET_GOAL, far)))
    expect(
        modes == {"RUN"} and d2["goals_rejected"] == 1, f"signed far SET_GOAL: modes {modes}, counters {d2}"
    )
    expect("operating area" in r.status.last_rejection, f"last_rejection '{r.status.last_rejection}'")
    modes, d3 = attack(r, signed(r, command(r, supervisor_command_t.RUN, np.array([0.0, 0.0, 150.0]))))
    expect(
        modes == {"RUN"} and d3["goals_rejected"] == 1, f"RUN beyond the area: modes {modes}, counters {d3}"
    )
    expect(goal_in_use(r, _mission_goal(r)), "the daemon no longer steers to the mission goal")
    # A goal inside the area from the supervisor is taken.
    new_goal = _mission_goal(r) + np.array([0.0, -1.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = r.goal_rotation
    T[:3, 3] = new_goal
    r.goal_override = T  # the runner's RUN commands carry it from now on
    r.lc.publish(r.ch["supervisor"], signed(r, command(r, supervisor_command_t.SET_GOAL, new_goal)))
    r.run_for(0.3)
    expect(goal_in_use(r, new_goal), "authentic SET_GOAL inside the area not taken")
    authenticated(r)
    return f"bad_tag={d1['auth_bad_tag']} goals_rejected={d2['goals_rejected'] + d3['goals_rejected']}"


def test_attack_replayed_run(r: HilRunner, args) -> str:
    to_run(r)
    captured = r.last_supervisor_message  # an authentic RUN, as an eavesdropper recorded it
    expect(supervisor_command_t.decode(captured).command == supervisor_command_t.RUN, "no RUN captured")
    r.supervisor_command = supervisor_command_t.HOLD
    expect(r.run_until(lambda: r.mode == "HOLD", 1.0), "no HOLD from the supervisor")
    modes, d = attack(r, captured)
    expect(modes == {"HOLD"}, f"modes {modes} after the replayed RUN")
    expect(d["auth_replayed"] == 1 and d["lcm_rejected"] == 1, f"counters {d}")
    r.supervisor_command = supervisor_command_t.RUN  # a new RUN of the supervisor is obeyed
    expect(r.run_until(lambda: r.mode == "RUN", 1.0), "authentic RUN not obeyed")
    authenticated(r)
    return f"replayed={d['auth_replayed']}"


def test_attack_vehicle_key(r: HilRunner, args) -> str:
    to_run(r)
    modes, d1 = attack(r, signed(r, command(r, supervisor_command_t.HOLD), sender=r.agent_id))
    expect(modes == {"RUN"} and d1["auth_unauthorised"] == 1, f"HOLD, vehicle key: modes {modes}, {d1}")
    modes, d2 = attack(r, signed(r, command(r, supervisor_command_t.SHUTDOWN), sender=r.agent_id))
    expect(modes == {"RUN"} and d2["auth_unauthorised"] == 1, f"SHUTDOWN, vehicle key: modes {modes}, {d2}")
    expect(goal_in_use(r, _mission_goal(r)), "goal changed")
    r.supervisor_command = supervisor_command_t.HOLD
    r.lc.publish(r.ch["supervisor"], signed(r, command(r, supervisor_command_t.HOLD)))
    expect(r.run_until(lambda: r.mode == "HOLD", 0.5), "the supervisor's HOLD not obeyed")
    authenticated(r)
    return f"unauthorised={d1['auth_unauthorised'] + d2['auth_unauthorised']}"


def test_attack_wrong_tag(r: HilRunner, args) -> str:
    to_run(r)
    good = signed(r, command(r, supervisor_command_t.HOLD))
    bad = bytearray(good)
    bad[-2] ^= 0x01  # last byte of the tag
    modes, d = attack(r, bytes(bad))
    expect(modes == {"RUN"} and d["auth_bad_tag"] == 1, f"modes {modes}, counters {d}")
    # The genuine message with the same sequence number: the forgery did not touch the replay window.
    r.supervisor_command = supervisor_command_t.HOLD
    r.lc.publish(r.ch["supervisor"], good)
    expect(r.run_until(lambda: r.mode == "HOLD", 0.5), "the genuine HOLD not obeyed")
    authenticated(r)
    return f"bad_tag={d['auth_bad_tag']}"


def test_attack_truncated_trailer(r: HilRunner, args) -> str:
    to_run(r)
    good = signed(r, command(r, supervisor_command_t.HOLD))
    cuts = [1, 5, auth.trailer_bytes(r.tag_bytes), auth.trailer_bytes(r.tag_bytes) + 3]
    total = {}
    for n in cuts:
        modes, d = attack(r, good[:-n], 0.1)
        expect(modes == {"RUN"}, f"modes {modes} after a trailer cut by {n} bytes")
        total = {k: total.get(k, 0) + v for k, v in d.items()}
    expect(total["auth_bad_tag"] == len(cuts), f"counters {total}")
    r.supervisor_command = supervisor_command_t.HOLD
    r.lc.publish(r.ch["supervisor"], good)
    expect(r.run_until(lambda: r.mode == "HOLD", 0.5), "the whole HOLD not obeyed")
    authenticated(r)
    return f"bad_tag={total['auth_bad_tag']}"


def test_attack_lockstep_future(r: HilRunner, args) -> str:
    """A lockstep tick 10^6 s ahead: unsigned it stops at the tag; signed with the clock's own key it is
    refused as implausible (clock.max_tick_step_s), and the daemon keeps following the real ticks."""

    def far_tick() -> bytes:
        tick = lockstep_t()
        tick.seq = r.seq + 1  # the clock's next one: the real tick that follows has the same number
        tick.agent_id = r.agent_id
        tick.t = r.clock.t + 1e6
        tick.utime = int(tick.t * 1e6)
        return tick.encode()

    to_run(r)
    modes, d1 = attack(r, far_tick(), channel="clock")
    expect(modes == {"RUN"} and d1["auth_bad_tag"] == 1, f"unsigned tick: modes {modes}, counters {d1}")
    modes, d2 = attack(r, r.sign(r.clock_id, r.ch["clock"], far_tick()), channel="clock")
    expect(
        modes == {"RUN"} and d2["tick_too_far"] == 1 and d2["implausible"] == 1 and d2["lcm_rejected"] == 1,
        f"signed far tick: modes {modes}, counters {d2}, last_rejection {r.status.last_rejection!r}",
    )
    expect("ahead of the clock" in r.status.last_rejection, f"last_rejection '{r.status.last_rejection}'")
    # attack() stepped the clock 0.5 s after each tick: every real tick was acknowledged, and the
    # daemon's time is the clock's.
    expect(abs(r.status.t - r.clock.t) < 1.5 * r.dt, f"daemon t {r.status.t} against clock {r.clock.t}")
    expect(goal_in_use(r, _mission_goal(r)), "goal changed")
    authenticated(r)
    return f"bad_tag={d1['auth_bad_tag']} tick_too_far={d2['tick_too_far']} daemon_t={r.status.t:.2f}"


NO_DAEMON = {
    "attack_unsigned_shutdown",
    "demo",
    "demo_kill",
    "realtime_loop",
    "fleet",
    "fleet_coop",
    "fleet_coop_sim",
    "fleet_coop_kill",
    "fleet_coop_tether",
    "fleet_coop_acoustic",
    "exchange_bounds",
}  # tests that start their own processes
CONFIGS = {"dual_mission": "uvmsd_dual_hil.yaml"}  # daemon configuration per test (default uvmsd_hil.yaml)
# Wall-clock behaviour is measured on the host kernel only: inside user-mode Linux the timer is emulated.
HOST_KERNEL_ONLY = {"realtime_loop"}
# The independent fleet and the kill test run on the userspace bus only: two daemons' cycles cost about
# 94 ms per period inside UML (200 periods in 18.7 s, `uvmsctl hil coop --backend socketcan` on
# vcan0/vcan1 in the guest); the cooperative mission runs on both buses (real SocketCAN for the paper's
# headline), the rest of the fleet code is the same on both.
# The whole-duration comparison with the simulation (7500 periods) runs on the userspace bus only.
UDPMC_ONLY = {
    "fleet",
    "fleet_coop_kill",
    "fleet_coop_sim",
    "fleet_coop_tether",
    "fleet_coop_acoustic",
    "demo",
    "demo_kill",
    "exchange_bounds",
}

TESTS = {
    "mission": test_mission,
    "dual_mission": test_dual_mission,
    "fault_emcy": test_fault_emcy,
    "fault_heartbeat": test_fault_heartbeat,
    "navigation_stale": test_navigation_stale,
    "supervisor_silent": test_supervisor_silent,
    "invalid_feedback": test_invalid_feedback,
    "malformed_lcm": test_malformed_lcm,
    "bus_errors": test_bus_errors,
    "frame_overruns": test_frame_overruns,
    "attack_unsigned_shutdown": test_attack_unsigned_shutdown,
    "attack_forged_goal": test_attack_forged_goal,
    "attack_replayed_run": test_attack_replayed_run,
    "attack_vehicle_key": test_attack_vehicle_key,
    "attack_wrong_tag": test_attack_wrong_tag,
    "attack_truncated_trailer": test_attack_truncated_trailer,
    "attack_lockstep_future": test_attack_lockstep_future,
    "daemon_killed": test_daemon_killed,
    "nav_jump": test_nav_jump,
    "nav_old": test_nav_old,
    "nav_future": test_nav_future,
    "realtime_loop": test_realtime_loop,
    "fleet": test_fleet,
    "fleet_coop": test_fleet_coop,
    "fleet_coop_sim": test_fleet_coop_sim,
    "demo": test_demo,
    "demo_kill": test_demo_kill,
    "fleet_coop_kill": test_fleet_coop_kill,
    "fleet_coop_tether": test_fleet_coop_tether,
    "fleet_coop_acoustic": test_fleet_coop_acoustic,
    "exchange_bounds": test_exchange_bounds,
}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--backend", choices=["udpmc", "socketcan"], required=True)
    ap.add_argument("--uvmsd", required=True)
    ap.add_argument("--out", default="")
    ap.add_argument("--only", default="", help="comma-separated test names")
    ap.add_argument("--mission-time", type=float, default=200.0)
    ap.add_argument("--dual-mission-time", type=float, default=200.0)
    ap.add_argument(
        "--insecure",
        action="store_true",
        help="uvmsd --insecure, nothing signed: the attack_* tests must then fail (they can fail)",
    )
    args = ap.parse_args()
    names = [n for n in TESTS if not args.only or n in args.only.split(",")]
    if args.backend == "socketcan":
        names = [n for n in names if n not in HOST_KERNEL_ONLY and n not in UDPMC_ONLY]
    passed = failed = 0
    for name in names:
        out = Path(args.out) / name if args.out else None
        if out:
            out.mkdir(parents=True, exist_ok=True)
        w0 = time.monotonic()
        config = ROOT / "config" / CONFIGS.get(name, "uvmsd_hil.yaml")
        r = HilRunner(
            backend=args.backend, uvmsd=args.uvmsd, config=config, log_dir=out, insecure=args.insecure
        )
        try:
            if name not in NO_DAEMON:
                r.start()
            info = TESTS[name](r, args)
            if name not in NO_DAEMON:
                # uvmsd counts heap allocations inside its control cycles (real CAN, real controller).
                r.step()
                n_alloc = r.status.cycle_allocations
                expect(n_alloc == 0, f"{n_alloc} heap allocations in uvmsd's control cycles")
                info += f" cycle_allocations={n_alloc}"
            ok = True
        except Exception as e:  # noqa: BLE001 - every failure is reported as a FAIL line
            info = f"{type(e).__name__}: {e}"
            if not isinstance(e, Check):
                traceback.print_exc(file=sys.stderr)
            ok = False
        finally:
            rc = r.stop()
        if ok and rc not in (0, None) and not r.killed:  # a test's own SIGKILL is no failure
            ok, info = False, f"uvmsd exit status {rc}; " + info
        wall = time.monotonic() - w0
        print(f"HIL {'PASS' if ok else 'FAIL'} {args.backend} {name} {info} wall={wall:.1f}s", flush=True)
        passed += ok
        failed += not ok
    print(f"HIL SUITE {args.backend} passed={passed} failed={failed}", flush=True)
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
