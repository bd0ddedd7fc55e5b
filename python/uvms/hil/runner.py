"""Hardware-in-the-loop runner: uvmsd against simulated hardware, in lockstep.

HilVehicle is one vehicle (its uvmsd, drives, dynamics); Lockstep is the simulated time of one or more
vehicles; HilRunner is one vehicle on its own clock (the fleet of several is uvms.hil.fleet).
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
Authenticated like a vehicle's (README "Security model"): the clock makes a key file for the run
(HilKeys, in a private temporary directory), gives it to every uvmsd (--key-file) and signs everything
it publishes: navigation, supervisor commands, lockstep ticks.
"""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import tempfile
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
    task_state_t,
    vehicle_state_t,
)

from .. import auth
from ..paths import config_dir
from . import drives as _drives
from .vehicle import DynamicsParameters, VehicleDynamics, exp_so3
from .vehicle_file import VehicleFile, load_yaml, read_vehicle_file, rpy_to_rot, transform

ROOT = Path(__file__).resolve().parents[3]
CONFIG = config_dir()  # $UVMS_CONFIG_DIR, the installed package's copy or the checkout's config/
DEFAULT_LCM = "udpm://239.255.76.67:7667?ttl=0"
DEFAULT_UDPMC = "udpmc:239.74.163.2:43113"


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = exp_so3(axis * angle)
    return T


class ArmKinematics:
    """Serial-chain forward kinematics from the URDF between two links (revolute and fixed joints), with
    the arm mount vTb and the tool offset eTt of the vehicle file: vTt(q) = vTb bTe(q) eTt."""

    def __init__(self, joints, vTb, eTt, q0, start_pose, name=""):
        self.name = name  # the vehicle file's arm name
        self.joints = joints  # list of (origin 4x4, axis or None for fixed)
        self.vTb, self.eTt = vTb, eTt
        self.q0 = np.asarray(q0, dtype=float)
        self.start_pose = start_pose

    @staticmethod
    def from_vehicle_yaml(path: Path, index: int = 0) -> ArmKinematics:
        """Arm `index` of the vehicle file (its order: arm a first)."""
        return ArmKinematics.from_vehicle_file(read_vehicle_file(path), index)

    @staticmethod
    def from_vehicle_file(vf: VehicleFile, index: int = 0) -> ArmKinematics:
        """Arm `index` and the start pose of an already read vehicle file."""
        path = vf.path
        if len(vf.arms) <= index:
            vf.fail("arms", f"no arm {index} (needed by the HIL arm kinematics)")
        arm = vf.arms[index]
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
            vf.fail(f"arms[{index}].q0", f"expected {n} numbers, got {q0.size}")
        return ArmKinematics(chain, arm.mount, arm.tool, q0, vf.start, arm.name)

    @staticmethod
    def all_from_vehicle_yaml(path: Path) -> list[ArmKinematics]:
        """Every arm of the vehicle file, in its order (the order of the joints in q)."""
        vf = read_vehicle_file(path)  # read once, for every arm
        return [ArmKinematics.from_vehicle_file(vf, i) for i in range(len(vf.arms))]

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


def mean_pose(poses: list[np.ndarray]) -> np.ndarray:
    """Mean of nearby poses: mean position, and the rotation nearest to the mean rotation matrix (the
    chordal mean, by SVD). For the object seen through two arms this is the frame the object task drives
    to the goal (paper section III)."""
    T = np.eye(4)
    T[:3, 3] = np.mean([P[:3, 3] for P in poses], axis=0)
    U, _, Vt = np.linalg.svd(np.mean([P[:3, :3] for P in poses], axis=0))
    T[:3, :3] = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    return T


def joint_drive_list(can: dict, arm_names: list[str]) -> list[dict]:
    """Every joint drive of a uvmsd configuration in the model's joint order: can.arm (one bus, every joint
    in order) or can.arms (one bus per arm), ordered as the vehicle file's arms."""
    if "arm" in can:
        return list(can["arm"]["joints"])
    by_arm = {a["arm"]: a["joints"] for a in can["arms"]}
    return [j for name in arm_names for j in by_arm[name]]


class HilKeys:
    """The key file of one simulated run and one signer per sender id (shared by every vehicle: the
    supervisor and the clock are one sender each, whatever vehicle they talk to). The directory also
    holds the boot counters of the signers and of the daemons."""

    def __init__(self, ids, tag_bytes: int = auth.DEFAULT_TAG_BYTES):
        self.dir = Path(tempfile.mkdtemp(prefix="uvms-hil-keys-"))
        self.key_file = auth.generate_key_file(self.dir / "keys", sorted(set(ids)))
        self.keys = auth.load_key_file(self.key_file)
        self.tag_bytes = tag_bytes
        self._signers: dict[int, auth.Signer] = {}

    def signer(self, sender: int) -> auth.Signer:
        if sender not in self._signers:
            self._signers[sender] = auth.Signer(self.keys, sender, self.dir, self.tag_bytes)
        return self._signers[sender]

    def sign(self, sender: int, channel: str, payload: bytes) -> bytes:
        return self.signer(sender).sign(channel, payload)

    def close(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


@dataclass
class RunResult:
    reached: bool = False
    time_to_goal_s: float | None = None
    final_position_error_m: float = float("nan")
    final_orientation_error_rad: float = float("nan")
    daemon_position_error_m: float = float("nan")
    daemon_orientation_error_rad: float = float("nan")
    # two arms: largest difference between the object poses through arm a and arm b (rigid grasp)
    max_closed_chain_error_m: float = 0.0
    max_closed_chain_error_rad: float = 0.0
    steps: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    modes: list = field(default_factory=list)


class HilVehicle:
    """One simulated vehicle behind one uvmsd: the daemon process, its CANopen drives on its own CAN bus,
    its rigid-body dynamics, the navigation and supervisor messages addressed to it, and what the daemon
    publishes about itself (status, state, faults: only messages carrying its agent id are kept).

    The simulated time is advanced by a :class:`Lockstep` clock, which may drive several vehicles.
    start: 4x4 start pose wTv (default: the vehicle file's ``start``); q0: arm start posture (default:
    the vehicle file's ``q0``)."""

    def __init__(
        self,
        backend: str = "udpmc",
        uvmsd: str | os.PathLike = ROOT / "build" / "skbuild" / "cpp" / "apps" / "uvmsd",
        config: str | os.PathLike = CONFIG / "uvmsd_hil.yaml",
        can_url: str | None = None,
        lcm_url: str = DEFAULT_LCM,
        log_dir: str | os.PathLike | None = None,
        start: np.ndarray | None = None,
        q0=None,
        insecure: bool = False,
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
            "tasks": "UVMS_TASKS",
        }
        ch.update(cfg.get("lcm", {}).get("channels", {}) or {})
        self.ch = ch
        sec = cfg.get("security", {}) or {}
        self.tag_bytes = int(sec.get("tag_bytes", auth.DEFAULT_TAG_BYTES))
        self.supervisor_id = int(sec.get("supervisor_id", auth.SUPERVISOR_ID))
        self.clock_id = int(sec.get("clock_id", auth.CLOCK_ID))
        self.navigation_id = int(sec.get("navigation_id", auth.navigation_id(self.agent_id)))
        self.keys: HilKeys | None = None  # set by the clock before launch
        # uvmsd --insecure and nothing signed (bench experiments; the keys are still made for tests)
        self.insecure = insecure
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
        # object pose the daemon computes with KDL. One per arm; q = [q_a; q_b].
        vehicle_file = read_vehicle_file(self.vehicle_path)  # read once, for the arms and the dynamics
        self.arms = [ArmKinematics.from_vehicle_file(vehicle_file, i) for i in range(len(vehicle_file.arms))]
        self.arm = self.arms[0]
        start = self.arm.start_pose if start is None else np.asarray(start, dtype=float)
        self.vehicle = VehicleDynamics(
            DynamicsParameters.from_vehicle_file(vehicle_file), position=start[:3, 3], rotation=start[:3, :3]
        )
        self.q0 = (
            np.concatenate([a.q0 for a in self.arms]) if q0 is None else np.asarray(q0, dtype=float).copy()
        )

        can = cfg["can"]
        self.joint_axes = joint_drive_list(can, [a.name for a in self.arms])
        self.thruster_nodes = list(can["thrusters"].get("node_ids", []))
        self.thruster_velocity_scale = float(can["thrusters"].get("velocity_counts_per_rad_s", 1.0))

        # observation
        self.t = 0.0
        self.status: daemon_status_t | None = None
        self.state: vehicle_state_t | None = None
        self.faults: list[fault_report_t] = []
        self.acked = -1
        self.nav_enabled = True
        self.supervisor_enabled = True
        self.supervisor_command = supervisor_command_t.RUN
        self.extra_inputs = None  # callable: more messages after each period's inputs (attack tests)
        self.goal_override: np.ndarray | None = None  # 4x4, sent with RUN when set
        self._last_supervisor_t = -1e9
        self.proc: subprocess.Popen | None = None
        self.killed = False  # the daemon was killed on purpose (kill()): the clock no longer waits for it
        self.drives = None
        self.lc: lcm.LCM | None = None
        self._nav_seq = 0
        self._sup_seq = 0
        self.last_supervisor_message: bytes | None = None  # as sent (signed): replay tests

    # ---- life cycle (called by Lockstep) ----
    def attach(self, lc: lcm.LCM) -> None:
        """Listen to this vehicle's daemon on `lc` (the clock owner's LCM instance)."""
        self.lc = lc
        lc.subscribe(self.ch["status"], self._on_status)
        lc.subscribe(self.ch["state"], self._on_state)
        lc.subscribe(self.ch["faults"], self._on_fault)
        lc.subscribe(self.ch["tasks"], self._on_tasks)

    def launch(self) -> None:
        """Create the simulated drives on this vehicle's bus and start its uvmsd in lockstep mode."""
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
        self.spawn_daemon()

    def spawn_daemon(self, append_log: bool = False) -> None:
        """Start this vehicle's uvmsd in lockstep mode (its drives already on the bus)."""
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
        if self.insecure:
            args.append("--insecure")
        elif self.keys is not None:
            args += ["--key-file", str(self.keys.key_file)]
        err = (
            open(self.log_dir / "uvmsd.stderr", "a" if append_log else "w")
            if self.log_dir
            else subprocess.DEVNULL
        )
        self.proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=err)

    @property
    def running(self) -> bool:
        """The daemon is meant to be running (started and not killed on purpose)."""
        return self.proc is not None and not self.killed

    def check_alive(self, when: str) -> None:
        if self.proc.poll() is not None:
            raise RuntimeError(f"uvmsd (agent {self.agent_id}) exited with {self.proc.returncode} {when}")

    def kill(self) -> None:
        """SIGKILL the daemon (a crash: no clean shutdown, its drives lose their master)."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.killed = True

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
            self.drives = None
        self.proc = None
        return rc

    # ---- LCM handlers ----
    def on_ack(self, m: lockstep_t) -> None:
        if m.agent_id == self.agent_id:
            self.acked = max(self.acked, m.seq)

    def _on_status(self, channel, data):
        m = daemon_status_t.decode(data)
        if m.agent_id == self.agent_id:
            self.status = m

    def _on_state(self, channel, data):
        m = vehicle_state_t.decode(data)
        if m.agent_id == self.agent_id:
            self.state = m
            self.on_state(m)

    def on_state(self, m: vehicle_state_t) -> None:
        """Hook for recorders (every vehicle_state_t of this agent)."""

    def _on_tasks(self, channel, data):
        m = task_state_t.decode(data)
        if m.agent_id == self.agent_id:
            self.on_tasks(m)

    def on_tasks(self, m: task_state_t) -> None:
        """Hook for recorders (every task_state_t of this agent)."""

    def _on_fault(self, channel, data):
        m = fault_report_t.decode(data)
        if m.agent_id == self.agent_id:
            self.faults.append(m)

    # ---- one period ----
    def sign(self, sender: int, channel: str, payload: bytes) -> bytes:
        return payload if self.insecure else self.keys.sign(sender, channel, payload)

    def navigation_message(self):
        """The simulated vehicle's navigation sample now (navigation_t, stamped with the simulated time),
        with the next sequence number: what publish_navigation() sends, for tests to alter."""
        m = self.vehicle.navigation(self.t, self._nav_seq, self.agent_id)
        self._nav_seq += 1
        return m

    def publish_navigation(self, m=None) -> None:
        """Publish the vehicle's navigation sample, or `m` (a test's forged, delayed or early sample)."""
        ch = self.ch["navigation"]
        data = (m if m is not None else self.navigation_message()).encode()
        self.lc.publish(ch, self.sign(self.navigation_id, ch, data))  # authentic, whatever its content

    def publish_supervisor(self, command: int | None = None) -> None:
        from ..supervisor.supervisor import command_message  # the supervisor's messages, one definition

        cmd = self.supervisor_command if command is None else command
        m = command_message(self.agent_id, cmd, self.t, self._sup_seq, self.goal_override)
        self._sup_seq += 1
        data = self.sign(self.supervisor_id, self.ch["supervisor"], m.encode())
        self.last_supervisor_message = data
        self.lc.publish(self.ch["supervisor"], data)

    def publish_supervisor_message(self, m: supervisor_command_t) -> None:
        """Publish a test's own supervisor_command_t (hostile content from the authentic supervisor)."""
        ch = self.ch["supervisor"]
        self.lc.publish(ch, self.sign(self.supervisor_id, ch, m.encode()))

    def publish_inputs(self) -> None:
        """What the vehicle's daemon receives before the tick of the next period: navigation every period,
        the supervisor command (also its heartbeat) at 10 Hz."""
        if self.nav_enabled:
            self.publish_navigation()
        if self.supervisor_enabled and self.t - self._last_supervisor_t >= 0.1 - 1e-9:
            self.publish_supervisor()
            self._last_supervisor_t = self.t
        if self.extra_inputs is not None:
            self.extra_inputs()  # a test's own messages, after the real ones of this period

    def advance(self, t: float, dt: float) -> None:
        """After the daemon's cycle for t: the drives answer its frames, then motors and vehicle move to
        t + dt."""
        self.t = t
        self.drives.process(self.t)  # answer this cycle's SYNC/RPDOs/SDOs (TPDOs sample the state at t)
        self.drives.advance(dt)  # motor dynamics to t + dt
        self.vehicle.step(dt, self.vehicle.thruster_wrench(self.drives.thruster_speeds()))

    # ---- observation ----
    @property
    def mode(self) -> str:
        return self.status.mode_name if self.status else ""

    def joint_positions(self) -> np.ndarray:
        return np.asarray(self.drives.joint_positions(), dtype=float)

    def tool_poses(self) -> list[np.ndarray]:
        """Object pose through each arm, from the simulated truth (vehicle pose, drive positions)."""
        wTv = np.eye(4)
        wTv[:3, :3] = self.vehicle.R
        wTv[:3, 3] = self.vehicle.p
        q = self.joint_positions()
        out, k = [], 0
        for arm in self.arms:
            n = len(arm.q0)
            out.append(wTv @ arm.vehicle_to_tool(q[k : k + n]))
            k += n
        return out

    def tool_pose(self) -> np.ndarray:
        """Object pose from the simulated truth; with two arms the mean of the per-arm poses."""
        poses = self.tool_poses()
        return poses[0] if len(poses) == 1 else mean_pose(poses)

    def closed_chain_errors(self) -> tuple[float, float]:
        """Two arms: position and rotation difference between the object poses through arm a and arm b."""
        poses = self.tool_poses()
        if len(poses) < 2:
            return 0.0, 0.0
        Ta, Tb = poses[0], poses[1]
        return float(np.linalg.norm(Ta[:3, 3] - Tb[:3, 3])), rotation_angle(Ta[:3, :3].T @ Tb[:3, :3])

    def tool_twist(self, h: float = 1e-6) -> np.ndarray:
        """Realised object twist [linear; angular] on <w> at the tool origin (arm a), from the simulated truth
        (vehicle pose and body twist, drive positions and speeds): central difference of the forward
        kinematics along the current velocities (h in seconds)."""
        q = self.joint_positions()
        qd = np.asarray(self.drives.joint_velocities(), dtype=float)
        nu = self.vehicle.nu
        poses = []
        for s in (-h, h):
            wTv = np.eye(4)
            wTv[:3, :3] = self.vehicle.R @ exp_so3(nu[3:] * s)
            wTv[:3, 3] = self.vehicle.p + self.vehicle.R @ nu[:3] * s
            poses.append(wTv @ self.arm.vehicle_to_tool(q + qd * s))
        (T0, T1) = poses
        W = T1[:3, :3] @ T0[:3, :3].T
        w = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
        return np.concatenate([(T1[:3, 3] - T0[:3, 3]) / (2 * h), w / (2 * h)])

    def goal_errors(self, goal: np.ndarray | None = None) -> tuple[float, float]:
        """Position and rotation error of the simulated tool frame from `goal` (4x4; default: the goal
        sent to the daemon, else the mission's)."""
        T = self.tool_pose()
        if goal is None and self.goal_override is not None:
            goal = self.goal_override
        gp = goal[:3, 3] if goal is not None else self.goal_position
        gR = goal[:3, :3] if goal is not None else self.goal_rotation
        return float(np.linalg.norm(gp - T[:3, 3])), rotation_angle(gR @ T[:3, :3].T)


class Lockstep:
    """Simulated time for one or more vehicles (one LCM udpm URL for all their daemons). Each period:
    every vehicle publishes its inputs, then one lockstep_t tick goes out on the common clock channel and
    the clock waits for the acknowledgement of every running daemon (lockstep_t on the ack channel,
    carrying the daemon's agent id), then every vehicle's drives and dynamics advance. Deterministic:
    a fixed interleaving, no dependence on the machine's speed (the ack timeout is a generous bound)."""

    def __init__(self, vehicles: list[HilVehicle], lcm_url: str = DEFAULT_LCM):
        if not vehicles:
            raise ValueError("Lockstep needs at least one vehicle")
        self.vehicles = list(vehicles)
        first = self.vehicles[0]
        for v in self.vehicles[1:]:
            if v.dt != first.dt:
                raise ValueError(
                    f"{v.config_path}: loop.rate_hz {v.rate_hz} differs from {first.config_path}'s "
                    f"{first.rate_hz}: one lockstep clock needs one period"
                )
            for key in ("clock", "clock_ack"):
                if v.ch[key] != first.ch[key]:
                    raise ValueError(
                        f"{v.config_path}: lcm.channels.{key} '{v.ch[key]}' differs from "
                        f"{first.config_path}'s '{first.ch[key]}': one lockstep clock needs one channel"
                    )
        ids = [v.agent_id for v in self.vehicles]
        if len(set(ids)) != len(ids):
            raise ValueError(f"agent ids {ids} are not distinct")
            if (v.clock_id, v.tag_bytes, v.insecure) != (first.clock_id, first.tag_bytes, first.insecure):
                raise ValueError(
                    f"{v.config_path}: security.clock_id / tag_bytes (or --insecure) differ from "
                    f"{first.config_path}'s: one lockstep clock signs its ticks once for every daemon"
                )
        self.dt = first.dt
        self.ch = {"clock": first.ch["clock"], "clock_ack": first.ch["clock_ack"]}
        self.keys: HilKeys | None = None
        self.lcm_url = lcm_url
        self.t = 0.0
        self.seq = 0
        self.lc: lcm.LCM | None = None
        # Other processes on this clock that acknowledge every tick (uvms.hil.link_bridge): launched
        # before the daemons, waited for like them.
        self.bridges: list = []
        self.bridge_summaries: list[dict] = []  # their counters, at stop

    def _on_ack(self, channel, data):
        m = lockstep_t.decode(data)
        for v in self.vehicles + self.bridges:
            v.on_ack(m)

    def start(self, timeout_s: float = 20.0, on_message=None) -> None:
        """Start every daemon and wait for the status of its first cycle (t = 0). on_message(channel,
        data), if given, sees every LCM message of the run (the fleet's log)."""
        self.lc = lcm.LCM(self.lcm_url)
        if on_message is not None:
            self.lc.subscribe(".*", on_message)
        self.lc.subscribe(self.ch["clock_ack"], self._on_ack)
        ids = {self.vehicles[0].clock_id}
        for v in self.vehicles:
            ids |= {v.agent_id, v.navigation_id, v.supervisor_id}
        self.keys = HilKeys(ids, self.vehicles[0].tag_bytes)
        for v in self.vehicles:
            v.keys = self.keys
            v.attach(self.lc)
        for b in self.bridges:
            b.launch(self.lcm_url, self.ch["clock"], self.ch["clock_ack"])
        for v in self.vehicles:
            v.launch()
        deadline = time.monotonic() + timeout_s
        while any(v.status is None for v in self.vehicles):
            for v in self.vehicles:
                v.check_alive("before its first status")
            if time.monotonic() > deadline:
                silent = [v.agent_id for v in self.vehicles if v.status is None]
                raise TimeoutError(f"no status from uvmsd (agents {silent})")
            self.lc.handle_timeout(50)
        for v in self.vehicles:
            v.drives.process(self.t)

    def step(self, ack_timeout_s: float = 10.0) -> None:
        for v in self.vehicles:
            v.publish_inputs()
        self.seq += 1
        t_next = self.t + self.dt
        tick = lockstep_t()
        tick.seq = self.seq
        # One vehicle: its id; several: -1 ("every agent"), each daemon acks with its own.
        tick.agent_id = self.vehicles[0].agent_id if len(self.vehicles) == 1 else -1
        tick.t = t_next
        tick.utime = int(round(t_next * 1e6))
        self.lc.publish(
            self.ch["clock"],
            self.vehicles[0].sign(self.vehicles[0].clock_id, self.ch["clock"], tick.encode()),
        )
        waiting = [v for v in self.vehicles + self.bridges if v.running]
        deadline = time.monotonic() + ack_timeout_s
        while any(v.acked < self.seq for v in waiting):
            for v in waiting:
                v.check_alive(f"at t={t_next:.3f}")
            if time.monotonic() > deadline:
                late = [v.agent_id for v in waiting if v.acked < self.seq]
                raise TimeoutError(f"no lockstep ack for t={t_next:.3f} (agents {late})")
            self.lc.handle_timeout(20)
        while self.lc.handle_timeout(0) > 0:  # status, state, faults of this cycle
            pass
        self.t = t_next
        for v in self.vehicles:
            v.advance(self.t, self.dt)

    def stop(self) -> dict[int, int | None]:
        """Stop every daemon; exit status per agent id."""
        rc = {v.agent_id: v.stop() for v in self.vehicles}
        self.bridge_summaries = [b.stop() for b in self.bridges]
        if self.keys is not None:
            self.keys.close()
            self.keys = None
        return rc


class HilRunner(HilVehicle):
    """One vehicle on its own lockstep clock: the single-vehicle HIL (tests/hil/hil_suite.py)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.clock = Lockstep([self], self.lcm_url)

    @property
    def seq(self) -> int:
        return self.clock.seq

    def start(self, timeout_s: float = 20.0) -> None:
        self.clock.start(timeout_s)

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()

    def step(self, ack_timeout_s: float = 10.0) -> None:
        self.clock.step(ack_timeout_s)

    def stop(self) -> int | None:
        rc = super().stop()
        if self.clock.keys is not None:
            self.clock.keys.close()
            self.clock.keys = None
        return rc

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
            if len(self.arms) > 1:  # every period: the rigid grasp must hold throughout
                cp, co = self.closed_chain_errors()
                r.max_closed_chain_error_m = max(r.max_closed_chain_error_m, cp)
                r.max_closed_chain_error_rad = max(r.max_closed_chain_error_rad, co)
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
