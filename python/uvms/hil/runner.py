"""Hardware-in-the-loop runner: uvmsd against simulated hardware, in lockstep.

The runner owns simulated time. Each control period it
  1. publishes the navigation solution of the simulated vehicle (navigation_t) and, at 10 Hz, the
     supervisor command (supervisor_command_t, also the supervisor heartbeat);
  2. publishes a lockstep tick (lockstep_t, time t_k) and waits for uvmsd's acknowledgement: by then
     uvmsd has run its control cycle for t_k and sent its CAN frames (RPDOs, SYNC);
  3. lets the simulated CANopen drives (drives.py) consume every pending frame and answer (TPDOs on
     SYNC, SDO responses, heartbeats, EMCY), deterministically in this thread;
  4. advances the drives' motor dynamics and the vehicle's rigid-body dynamics (vehicle.py) by one
     period, the vehicle driven by the thruster drives' actual propeller speeds.
Frames and LCM datagrams are delivered into the receivers' socket buffers when they are sent (vcan and
loopback multicast), so the interleaving is fixed and a run is reproducible.

LCM: udpm inside a private network namespace (or the UML guest) only, never on the host network.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import lcm
import numpy as np
from uvms_msgs import (
    daemon_status_t,
    fault_report_t,
    lockstep_t,
    supervisor_command_t,
    vehicle_state_t,
)

from . import drives as _drives
from .vehicle import DynamicsParameters, VehicleDynamics, exp_so3
from .vehicle_file import VehicleFile, load_yaml, read_vehicle_file, rpy_to_rot, transform

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / "config"
DEFAULT_LCM = "udpm://239.255.76.67:7667?ttl=0"
DEFAULT_UDPMC = "udpmc:239.74.163.2:43113"


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = exp_so3(axis * angle)
    return T


class ArmKinematics:
    """Serial-chain forward kinematics from the URDF between two links (revolute and fixed joints), with
    the arm mount vTb and the tool offset eTt of the vehicle file: vTt(q) = vTb bTe(q) eTt."""

    def __init__(self, joints, vTb, eTt, q0, start_pose):
        self.joints = joints  # list of (origin 4x4, axis or None for fixed)
        self.vTb, self.eTt = vTb, eTt
        self.q0 = np.asarray(q0, dtype=float)
        self.start_pose = start_pose

    @staticmethod
    def from_vehicle_yaml(path: Path) -> ArmKinematics:
        return ArmKinematics.from_vehicle_file(read_vehicle_file(path))

    @staticmethod
    def from_vehicle_file(vf: VehicleFile) -> ArmKinematics:
        """Arm a (the first) and the start pose of an already read vehicle file."""
        path = vf.path
        if not vf.arms:
            vf.fail("arms", "missing (needed by the HIL arm kinematics)")
        arm = vf.arms[0]
        root = ET.parse(arm.urdf).getroot()
        by_child = {}
        for j in root.findall("joint"):
            by_child[j.find("child").get("link")] = j
        chain = []
        link = arm.tip_link
        while link != arm.base_link:
            if link not in by_child:
                raise ValueError(f"{arm.urdf}: no joint leads to link '{link}' from '{arm.base_link}'")
            j = by_child[link]
            o = j.find("origin")
            xyz = [float(x) for x in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
            rpy = [float(x) for x in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
            axis = None
            if j.get("type") in ("revolute", "continuous"):
                a = j.find("axis")
                axis = np.array([float(x) for x in (a.get("xyz") if a is not None else "1 0 0").split()])
                axis /= np.linalg.norm(axis)
            elif j.get("type") != "fixed":
                raise ValueError(f"{path}: joint {j.get('name')}: unsupported type {j.get('type')}")
            chain.append((transform(xyz, rpy), axis))
            link = j.find("parent").get("link")
        chain.reverse()
        n = sum(axis is not None for _, axis in chain)
        q0 = np.zeros(n) if arm.q0 is None else arm.q0
        if q0.shape != (n,):
            vf.fail("arms[0].q0", f"expected {n} numbers, got {q0.size}")
        return ArmKinematics(chain, arm.mount, arm.tool, q0, vf.start)

    def vehicle_to_tool(self, q) -> np.ndarray:
        T = self.vTb.copy()
        k = 0
        for origin, axis in self.joints:
            T = T @ origin
            if axis is not None:
                T = T @ _axis_angle(axis, float(q[k]))
                k += 1
        return T @ self.eTt


def rotation_angle(R: np.ndarray) -> float:
    return float(math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0))))


@dataclass
class RunResult:
    reached: bool = False
    time_to_goal_s: float | None = None
    final_position_error_m: float = float("nan")
    final_orientation_error_rad: float = float("nan")
    daemon_position_error_m: float = float("nan")
    daemon_orientation_error_rad: float = float("nan")
    steps: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    modes: list = field(default_factory=list)


class HilRunner:
    def __init__(
        self,
        backend: str = "udpmc",
        uvmsd: str | os.PathLike = ROOT / "build" / "skbuild" / "cpp" / "apps" / "uvmsd",
        config: str | os.PathLike = CONFIG / "uvmsd_hil.yaml",
        can_url: str | None = None,
        lcm_url: str = DEFAULT_LCM,
        log_dir: str | os.PathLike | None = None,
    ):
        if backend not in ("udpmc", "socketcan"):
            raise ValueError(f"backend must be udpmc or socketcan, not {backend!r}")
        self.backend = backend
        self.can_url = can_url or (DEFAULT_UDPMC if backend == "udpmc" else "socketcan:vcan0")
        self.lcm_url = lcm_url
        self.uvmsd = Path(uvmsd)
        self.config_path = Path(config)
        self.log_dir = Path(log_dir) if log_dir else None
        cfg = load_yaml(self.config_path)
        self.cfg = cfg
        self.rate_hz = float(cfg.get("loop", {}).get("rate_hz", 100.0))
        self.dt = 1.0 / self.rate_hz
        self.agent_id = int(cfg.get("agent_id", 0))
        ch = {
            "supervisor": "UVMS_SUPERVISOR",
            "navigation": "UVMS_NAV",
            "status": "UVMS_DAEMON_STATUS",
            "faults": "UVMS_FAULT",
            "state": "UVMS_STATE",
            "clock": "UVMS_CLOCK",
            "clock_ack": "UVMS_CLOCK_ACK",
        }
        ch.update(cfg.get("lcm", {}).get("channels", {}) or {})
        self.ch = ch
        base = self.config_path.parent
        self.mission_path = base / cfg["mission"]
        mission = load_yaml(self.mission_path)
        self.vehicle_path = (
            base / cfg["vehicle"] if "vehicle" in cfg else self.mission_path.parent / mission["vehicle"]
        )
        g = mission.get("goal", {})
        self.goal_position = np.asarray(g.get("position", [0, 0, 0]), dtype=float)
        self.goal_rotation = rpy_to_rot(*np.radians(np.asarray(g.get("rpy_deg", [0, 0, 0]), dtype=float)))

        # Forward kinematics of our own (URDF + vehicle file, numpy): an independent check of the
        # object pose the daemon computes with KDL.
        vehicle_file = read_vehicle_file(self.vehicle_path)  # read once, for both
        self.arm = ArmKinematics.from_vehicle_file(vehicle_file)
        start = self.arm.start_pose
        self.vehicle = VehicleDynamics(
            DynamicsParameters.from_vehicle_file(vehicle_file), position=start[:3, 3], rotation=start[:3, :3]
        )
        self.q0 = self.arm.q0.copy()

        can = cfg["can"]
        self.joint_axes = can["arm"]["joints"]
        self.thruster_nodes = list(can["thrusters"].get("node_ids", []))
        self.thruster_velocity_scale = float(can["thrusters"].get("velocity_counts_per_rad_s", 1.0))

        # observation
        self.t = 0.0
        self.seq = 0
        self.status: daemon_status_t | None = None
        self.state: vehicle_state_t | None = None
        self.faults: list[fault_report_t] = []
        self.acked = -1
        self.nav_enabled = True
        self.supervisor_enabled = True
        self.supervisor_command = supervisor_command_t.RUN
        self.goal_override: np.ndarray | None = None  # 4x4, sent with RUN when set
        self._last_supervisor_t = -1e9
        self.proc: subprocess.Popen | None = None
        self.drives = None
        self.lc: lcm.LCM | None = None
        self._nav_seq = 0
        self._sup_seq = 0

    # ---- life cycle ----
    def start(self, timeout_s: float = 20.0) -> None:
        self.lc = lcm.LCM(self.lcm_url)
        self.lc.subscribe(self.ch["clock_ack"], self._on_ack)
        self.lc.subscribe(self.ch["status"], self._on_status)
        self.lc.subscribe(self.ch["state"], self._on_state)
        self.lc.subscribe(self.ch["faults"], self._on_fault)
        self.drives = _drives.create_hil_drives(
            self.can_url,
            joints=[
                (
                    int(j["node_id"]),
                    float(j["counts_per_rad"]),
                    float(j["velocity_counts_per_rad_s"]),
                    float(j.get("offset_counts", 0.0)),
                    float(q),
                )
                for j, q in zip(self.joint_axes, self.q0)
            ],
            thrusters=[
                (int(n), self.thruster_velocity_scale, float(t.time_constant))
                for n, t in zip(self.thruster_nodes, self.vehicle.params.thrusters)
            ],
        )
        args = [
            str(self.uvmsd),
            "--config",
            str(self.config_path),
            "--can",
            self.can_url,
            "--lcm",
            self.lcm_url,
            "--lockstep",
        ]
        err = open(self.log_dir / "uvmsd.stderr", "w") if self.log_dir else subprocess.DEVNULL
        self.proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=err)
        deadline = time.monotonic() + timeout_s
        while self.status is None:  # the daemon's first cycle (t = 0) publishes a status
            if self.proc.poll() is not None:
                raise RuntimeError(f"uvmsd exited with {self.proc.returncode} before its first status")
            if time.monotonic() > deadline:
                raise TimeoutError("no status from uvmsd")
            self.lc.handle_timeout(50)
        self.drives.process(self.t)

    def stop(self) -> int | None:
        rc = None
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.send_signal(signal.SIGTERM)
                # The daemon is blocked on the lockstep clock: the signal stops the clock and it exits.
                try:
                    rc = self.proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    rc = self.proc.wait()
            else:
                rc = self.proc.returncode
        if self.drives is not None:
            self.drives.close()
        self.proc = None
        return rc

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()

    # ---- LCM handlers ----
    def _on_ack(self, channel, data):
        m = lockstep_t.decode(data)
        self.acked = max(self.acked, m.seq)

    def _on_status(self, channel, data):
        self.status = daemon_status_t.decode(data)

    def _on_state(self, channel, data):
        self.state = vehicle_state_t.decode(data)

    def _on_fault(self, channel, data):
        self.faults.append(fault_report_t.decode(data))

    # ---- one period ----
    def publish_navigation(self) -> None:
        self.lc.publish(
            self.ch["navigation"], self.vehicle.navigation(self.t, self._nav_seq, self.agent_id).encode()
        )
        self._nav_seq += 1

    def publish_supervisor(self, command: int | None = None) -> None:
        m = supervisor_command_t()
        m.utime = int(round(self.t * 1e6))
        m.agent_id = self.agent_id
        m.seq = self._sup_seq
        m.command = self.supervisor_command if command is None else command
        m.goal.orientation = [1.0, 0.0, 0.0, 0.0]
        if self.goal_override is not None and m.command in (
            supervisor_command_t.RUN,
            supervisor_command_t.SET_GOAL,
        ):
            from .vehicle import rot_to_quat

            m.has_goal = True
            m.goal.position = [float(x) for x in self.goal_override[:3, 3]]
            m.goal.orientation = [float(x) for x in rot_to_quat(self.goal_override[:3, :3])]
        self._sup_seq += 1
        self.lc.publish(self.ch["supervisor"], m.encode())

    def step(self, ack_timeout_s: float = 10.0) -> None:
        if self.nav_enabled:
            self.publish_navigation()
        if self.supervisor_enabled and self.t - self._last_supervisor_t >= 0.1 - 1e-9:
            self.publish_supervisor()
            self._last_supervisor_t = self.t
        self.seq += 1
        t_next = self.t + self.dt
        tick = lockstep_t()
        tick.seq = self.seq
        tick.agent_id = self.agent_id
        tick.t = t_next
        tick.utime = int(round(t_next * 1e6))
        self.lc.publish(self.ch["clock"], tick.encode())
        deadline = time.monotonic() + ack_timeout_s
        while self.acked < self.seq:
            if self.proc.poll() is not None:
                raise RuntimeError(f"uvmsd exited with {self.proc.returncode} at t={t_next:.3f}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"no lockstep ack for t={t_next:.3f}")
            self.lc.handle_timeout(20)
        while self.lc.handle_timeout(0) > 0:  # status, state, faults of this cycle
            pass
        self.t = t_next
        self.drives.process(self.t)  # answer this cycle's SYNC/RPDOs/SDOs (TPDOs sample the state at t)
        self.drives.advance(self.dt)  # motor dynamics to t + dt
        self.vehicle.step(self.dt, self.vehicle.thruster_wrench(self.drives.thruster_speeds()))

    def run_for(self, seconds: float) -> None:
        n = int(round(seconds / self.dt))
        for _ in range(n):
            self.step()

    def run_until(self, predicate, max_seconds: float) -> bool:
        n = int(round(max_seconds / self.dt))
        for _ in range(n):
            self.step()
            if predicate():
                return True
        return False

    # ---- observation ----
    @property
    def mode(self) -> str:
        return self.status.mode_name if self.status else ""

    def joint_positions(self) -> np.ndarray:
        return np.asarray(self.drives.joint_positions(), dtype=float)

    def tool_pose(self) -> np.ndarray:
        """Object pose from the simulated truth (vehicle pose, drive positions) through the kinematics."""
        wTv = np.eye(4)
        wTv[:3, :3] = self.vehicle.R
        wTv[:3, 3] = self.vehicle.p
        return wTv @ self.arm.vehicle_to_tool(self.joint_positions())

    def goal_errors(self) -> tuple[float, float]:
        T = self.tool_pose()
        gp = self.goal_override[:3, 3] if self.goal_override is not None else self.goal_position
        gR = self.goal_override[:3, :3] if self.goal_override is not None else self.goal_rotation
        return float(np.linalg.norm(gp - T[:3, 3])), rotation_angle(gR @ T[:3, :3].T)

    def run_mission(
        self, max_seconds: float = 240.0, tol_m: float = 0.02, tol_rad: float = 0.02, settle_s: float = 2.0
    ) -> RunResult:
        """Run until the object has been within the tolerances for settle_s (or max_seconds)."""
        r = RunResult()
        w0 = time.monotonic()
        inside_since = None
        n = int(round(max_seconds / self.dt))
        check_every = max(1, int(round(0.1 / self.dt)))
        for k in range(n):
            self.step()
            if self.status and (not r.modes or r.modes[-1] != self.status.mode_name):
                r.modes.append(self.status.mode_name)
            if k % check_every:
                continue
            ep, eo = self.goal_errors()
            if ep <= tol_m and eo <= tol_rad:
                if inside_since is None:
                    inside_since = self.t
                    r.time_to_goal_s = self.t
                if self.t - inside_since >= settle_s:
                    r.reached = True
                    break
            else:
                inside_since = None
                r.time_to_goal_s = None
        r.final_position_error_m, r.final_orientation_error_rad = self.goal_errors()
        if self.state is not None:
            r.daemon_position_error_m = float(np.linalg.norm(self.state.goal_position_error))
            r.daemon_orientation_error_rad = float(np.linalg.norm(self.state.goal_orientation_error))
        r.steps = self.seq
        r.sim_time_s = self.t
        r.wall_time_s = time.monotonic() - w0
        return r
