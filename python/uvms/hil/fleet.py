"""Hardware-in-the-loop with N vehicles: N uvmsd, each with its own simulated CANopen drives on its own
CAN bus and its own rigid-body dynamics, all daemons' LCM traffic on one udpm URL (inside one private
network namespace) and one lockstep clock for all (runner.Lockstep: each period every vehicle's
navigation_t, one lockstep_t tick, the acks of all running daemons, then every vehicle's drives and
dynamics advance).

Start poses: each vehicle starts where its arm at the nominal posture q0 holds the object at the
scenario's ``object_start`` with its ``grasp_yaw_deg`` (config/coop_2.yaml), as computed by the C++
cooperative scenario (uvms.coop.Scenario.state).

Per-agent daemon configurations are generated from one template into the run's directory (the daemon
takes its agent id and LCM channels from its file): agent_id, LCM channels suffixed with ``_<id>`` (the
daemon rejects, and reports as a fault, every message for another agent on a shared channel; the clock
and its ack channel stay common: the ack carries the agent id), telemetry every cycle, and, for a
template with a ``cooperation:`` section (the cooperative agent of the paper, section IV), that agent's
grasp, partners and goal. A template without it (config/uvmsd_hil.yaml) gives N independent
single-vehicle daemons, each driving its own grasp frame to the object goal.
"""

from __future__ import annotations

import itertools
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lcm
import numpy as np
import yaml

from .link_bridge import LinkBridgeProcess, link_url
from .runner import CONFIG, DEFAULT_LCM, ROOT, HilVehicle, Lockstep, mean_pose
from .vehicle import rpy_to_rot

# Userspace CAN of vehicle i: its own multicast group and port (python-can udp_multicast).
UDPMC_GROUP = "239.74.163.{}"
UDPMC_FIRST_HOST, UDPMC_FIRST_PORT = 2, 43113


def agent_bus(backend: str, index: int) -> str:
    """CAN URL of the index-th vehicle (0-based): udpmc:239.74.163.(2+i):(43113+i) or socketcan:vcan<i>."""
    if backend == "udpmc":
        return f"udpmc:{UDPMC_GROUP.format(UDPMC_FIRST_HOST + index)}:{UDPMC_FIRST_PORT + index}"
    if backend == "socketcan":
        return f"socketcan:vcan{index}"
    raise ValueError(f"backend must be udpmc or socketcan, not {backend!r}")


@dataclass
class AgentStart:
    """Where one agent starts: its arm posture and vehicle pose holding the object with its grasp."""

    agent_id: int
    grasp_yaw_deg: float
    q0: np.ndarray
    wTv: np.ndarray  # 4x4
    nav_position_bias: np.ndarray = field(default_factory=lambda: np.zeros(3))  # navigation error [m]
    nav_position_drift: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [m/s]


@dataclass
class FleetScenario:
    agents: list[AgentStart]
    object_start: np.ndarray  # 4x4
    goal: np.ndarray  # 4x4 object goal
    config: Path | None = None  # the scenario YAML
    cooperation: dict = field(default_factory=dict)  # scenario keys the daemons' cooperation takes over


def fleet_scenario(agents: int = 2, config: str | os.PathLike | None = None, goal=None) -> FleetScenario:
    """Start states of the cooperative scenario (config/coop_<N>.yaml by default) from the C++ scenario
    (uvms.coop): agent ids, grasps, arm postures and vehicle poses, object start and goal."""
    from .. import coop

    path = Path(config) if config is not None else coop.scenario_config(agents)
    doc = yaml.safe_load(path.read_text())
    s = coop.Scenario(str(path), agents=agents, goal=coop.goal_matrix(goal) if goal is not None else None)
    entry = {int(a["id"]): a for a in doc.get("agents", [])}
    out = []
    for i, agent_id in enumerate(s.agent_ids):
        st = s.state(i)
        a = entry.get(int(agent_id), {})
        out.append(
            AgentStart(
                int(agent_id),
                float(a.get("grasp_yaw_deg", 0.0)),
                np.asarray(st["q"]),
                st["wTv"],
                np.asarray(a.get("nav_position_bias_m", [0.0] * 3), dtype=float),
                np.asarray(a.get("nav_position_drift_mps", [0.0] * 3), dtype=float),
            )
        )
    # The shared object estimate runs in the daemons with the scenario's settings (the simulation's).
    coop_keys = {}
    if "estimate_period" in doc:
        coop_keys["estimate_period_s"] = float(doc["estimate_period"])
    if "estimate_time_constant" in doc:
        coop_keys["estimate_time_constant_s"] = float(doc["estimate_time_constant"])
    return FleetScenario(out, np.asarray(s.object_start), np.asarray(s.goal), path, coop_keys)


def grasp_frame(object_pose: np.ndarray, grasp_yaw_deg: float) -> np.ndarray:
    """The agent's tool frame when the object is at object_pose: the object frame rotated by the grasp
    yaw about its z axis (config/coop_2.yaml, agents[])."""
    T = np.asarray(object_pose, dtype=float).copy()
    T[:3, :3] = T[:3, :3] @ rpy_to_rot(0.0, 0.0, math.radians(grasp_yaw_deg))
    return T


def _pose_yaml(T: np.ndarray) -> dict:
    from .. import _core

    rpy = np.degrees(np.asarray(_core.model.rotation_to_rpy(T[:3, :3]), dtype=float))
    return {"position": [float(x) for x in T[:3, 3]], "rpy_deg": [float(x) for x in rpy]}


COMMON_CHANNELS = ("clock", "clock_ack")  # one lockstep clock for all daemons


def write_agent_config(
    template: str | os.PathLike, out_dir: str | os.PathLike, agent_id: int, cooperation: dict | None = None
) -> Path:
    """uvmsd configuration of one agent, generated from `template` into out_dir/uvmsd.yaml (see the
    module docstring for what changes); returns its path."""
    template = Path(template)
    cfg = yaml.safe_load(template.read_text())
    base = template.parent.resolve()
    cfg["agent_id"] = int(agent_id)
    for key in ("mission", "vehicle"):  # relative paths resolve against the template's directory
        if key in cfg:
            cfg[key] = str(base / cfg[key])
    lcm_cfg = cfg.setdefault("lcm", {})
    channels = lcm_cfg.setdefault("channels", {})
    for key, name in list(channels.items()):
        if key not in COMMON_CHANNELS:
            channels[key] = f"{name}_{agent_id}"
    # Every cycle's vehicle_state_t: the commanded object twists are compared cycle by cycle.
    lcm_cfg["telemetry_rate_hz"] = float(cfg.get("loop", {}).get("rate_hz", 100.0))
    if "cooperation" in cfg:
        cfg["cooperation"].update(cooperation or {})
        if "link" in cfg["cooperation"]:
            cfg["cooperation"].pop("agreement_delay", None)  # the link's profile sets the delay
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "uvmsd.yaml"
    path.write_text(
        f"# Generated by uvms.hil.fleet from {template} for agent {agent_id}.\n"
        + yaml.safe_dump(cfg, sort_keys=False)
    )
    return path


class _StateLog:
    """Every vehicle_state_t of one agent (the daemon's own estimate), as arrays."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.position_error: list[float] = []
        self.position_error_vec: list[list[float]] = []
        self.orientation_error: list[float] = []
        self.q: list[list[float]] = []
        self.vehicle_quaternion: list[list[float]] = []
        self.tool_twist: list[list[float]] = []

    def __call__(self, m) -> None:
        if self.t and m.t < self.t[-1]:
            # A restarted daemon's first cycle runs at its own t = 0, before its first tick.
            return
        self.t.append(float(m.t))
        self.position_error.append(float(np.linalg.norm(m.goal_position_error)))
        self.position_error_vec.append(list(m.goal_position_error))
        self.orientation_error.append(float(np.linalg.norm(m.goal_orientation_error)))
        self.q.append(list(m.q))
        self.vehicle_quaternion.append(list(m.vehicle_pose.orientation))
        self.tool_twist.append(list(m.tool_twist))


class _TaskLog:
    """Every task_state_t of one agent (kept when its time goes on, as _StateLog)."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.messages: list = []

    def __call__(self, m) -> None:
        if self.t and m.t < self.t[-1]:
            return
        self.t.append(float(m.t))
        self.messages.append(m)


# Per-agent figures that summary.json also gives as mappings by agent id, as the simulation's does.
_PER_AGENT_KEYS = (
    "final_position_error_m",
    "final_orientation_error_rad",
    "time_to_1cm_s",
    "mean_speed_mps",
    "mean_ref_speed_mps",
    "speed_ratio",
    "min_joint_margin_rad",
    "max_tilt_rad",
    "max_safety_row_violation",
    "safety_row_violation_at",
    "final_safety_activations",
    "cycle_allocations",
)


def max_pairwise_difference(twists: list[np.ndarray]) -> float:
    """max over pairs of ||x_i - x_j|| (0 for fewer than two)."""
    return max((float(np.linalg.norm(a - b)) for a, b in itertools.combinations(twists, 2)), default=0.0)


def commands_by_cycle(records: dict[int, Any]) -> dict[int, dict[int, np.ndarray]]:
    """The object twist every daemon commanded (vehicle_state_t.tool_twist) by cycle: time in us ->
    agent id -> twist, in time order (records: agent id -> an object with lists t and tool_twist)."""
    by_t: dict[int, dict[int, np.ndarray]] = {}
    for i, rec in records.items():
        for t, tw in zip(rec.t, rec.tool_twist):
            by_t.setdefault(int(round(t * 1e6)), {})[i] = np.asarray(tw, dtype=float)
    return dict(sorted(by_t.items()))


def commanded_stretch(records: dict[int, Any], dt: float) -> float:
    """The object stretch the daemons' commands would cause (uvmsctl sim coop's max_object_stretch_m):
    max over cycles and pairs of daemons of |sum over the cycles so far of (v_i - v_j) dt|, v the linear
    part of the object twist each commands, over the cycles that both reported (commands_by_cycle)."""
    drift: dict[tuple[int, int], np.ndarray] = {}
    worst = 0.0
    for tw in commands_by_cycle(records).values():
        for a, b in itertools.combinations(sorted(tw), 2):
            d = drift.setdefault((a, b), np.zeros(3))
            d += (tw[a][:3] - tw[b][:3]) * dt
            worst = max(worst, float(np.linalg.norm(d)))
    return worst


class HilFleet:
    """N vehicles with N uvmsd on one lockstep clock (see the module docstring).

    template: daemon configuration template (config/uvmsd_hil.yaml: independent daemons; one with a
    ``cooperation:`` section: cooperating daemons). goal: 4x4 object goal (default: the scenario's)."""

    def __init__(
        self,
        scenario: FleetScenario,
        out_dir: str | os.PathLike,
        template: str | os.PathLike = CONFIG / "uvmsd_hil.yaml",
        backend: str = "udpmc",
        uvmsd: str | os.PathLike = ROOT / "build" / "skbuild" / "cpp" / "apps" / "uvmsd",
        lcm_url: str = DEFAULT_LCM,
        goal: np.ndarray | None = None,
        log: bool = True,
        insecure: bool = False,
        link=None,
    ):
        self.scenario = scenario
        self.out = Path(out_dir)
        self.template = Path(template)
        self.backend = backend
        self.goal = np.asarray(goal if goal is not None else scenario.goal, dtype=float)
        self.cooperative = "cooperation" in (yaml.safe_load(self.template.read_text()) or {})
        ids = [a.agent_id for a in scenario.agents]
        # link: LinkParams (uvms._core.coop, overrides applied): every daemon's exchange goes over its own
        # link network through uvms-linkd (uvms.hil.link_bridge) instead of straight across LCM.
        self.link = link
        if link is not None and not self.cooperative:
            raise ValueError(f"{self.template}: a link needs a cooperation: section (cooperating daemons)")
        self.vehicles: list[HilVehicle] = []
        self.records: dict[int, _StateLog] = {}
        self.task_logs: dict[int, _TaskLog] = {}
        for i, a in enumerate(scenario.agents):
            d = self.out / f"agent{a.agent_id}"
            coop = None
            if self.cooperative:
                coop = {
                    "grasp_yaw_deg": a.grasp_yaw_deg,
                    "partners": [j for j in ids if j != a.agent_id],
                    "goal": _pose_yaml(self.goal),
                    **scenario.cooperation,
                }
                if link is not None:
                    coop["link"] = {**link.as_dict(), "url": link_url(i)}
            cfg = write_agent_config(self.template, d, a.agent_id, coop)
            v = HilVehicle(
                backend=backend,
                uvmsd=uvmsd,
                config=cfg,
                can_url=agent_bus(backend, i),
                lcm_url=lcm_url,
                log_dir=d,
                start=a.wTv,
                q0=a.q0,
                insecure=insecure,
            )
            v.vehicle.nav_position_bias = a.nav_position_bias.copy()
            v.vehicle.nav_position_drift = a.nav_position_drift.copy()
            # Cooperating daemons get the object goal; independent ones their own grasp frame at it.
            v.goal_override = self.goal if self.cooperative else grasp_frame(self.goal, a.grasp_yaw_deg)
            self.records[a.agent_id] = _StateLog()
            v.on_state = self.records[a.agent_id]
            self.task_logs[a.agent_id] = _TaskLog()
            v.on_tasks = self.task_logs[a.agent_id]
            self.vehicles.append(v)
        self.clock = Lockstep(self.vehicles, lcm_url)
        self.dt = self.clock.dt
        self.bridge: LinkBridgeProcess | None = None
        if link is not None:
            coop_cfg = self.vehicles[0].cfg["cooperation"]
            self.bridge = LinkBridgeProcess(
                link,
                {a.agent_id: link_url(i) for i, a in enumerate(scenario.agents)},
                coop_cfg.get("object", "OBJ"),
                1.0 / self.dt,
                self.out,
                coop_cfg.get("policy", "weighted"),
            )
            self.clock.bridges.append(self.bridge)
        self.log_path = self.out / "log.lcm" if log else None
        self._log: lcm.EventLog | None = None
        self.killed_at: dict[int, float] = {}
        self.restarted_at: dict[int, list[float]] = {}
        self.max_realised_twist_mismatch = 0.0
        self.statuses: dict[int, Any] = {}
        self.wall_time_s = 0.0

    # ---- life cycle ----
    def start(self, timeout_s: float = 30.0) -> None:
        if self.log_path is not None:
            self._log = lcm.EventLog(str(self.log_path), "w", overwrite=True)
        self.clock.start(timeout_s, on_message=self._log_message if self._log else None)

    def _log_message(self, channel: str, data: bytes) -> None:
        # Stamped with the simulated time: the log of a run is reproducible.
        self._log.write_event(int(round(self.clock.t * 1e6)), channel, data)

    def stop(self) -> dict[int, int | None]:
        rc = self.clock.stop()
        if self._log is not None:
            self._log.close()
            self._log = None
        return rc

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()

    def vehicle(self, agent_id: int) -> HilVehicle:
        for v in self.vehicles:
            if v.agent_id == agent_id:
                return v
        raise KeyError(f"no agent {agent_id} (agents {[v.agent_id for v in self.vehicles]})")

    def kill(self, agent_id: int) -> None:
        """SIGKILL that agent's daemon; its drives stop on their own once its heartbeat has been missing
        for their consumer heartbeat time (can.master_heartbeat, drives.py)."""
        v = self.vehicle(agent_id)
        self.statuses[agent_id] = v.status
        v.kill()
        self.killed_at[agent_id] = self.clock.t

    def restart(self, agent_id: int, timeout_s: float = 30.0) -> None:
        """Start a killed agent's daemon again (same configuration, same drives: it resets and configures
        them over the bus) and wait for its first status; the clock waits for its acks from then on."""
        v = self.vehicle(agent_id)
        if not v.killed:
            raise ValueError(f"agent {agent_id}'s daemon is running")
        v.status, v.state, v.acked = None, None, self.clock.seq
        v.killed = False
        v.spawn_daemon(append_log=True)
        deadline = time.monotonic() + timeout_s
        while v.status is None:
            v.check_alive("after its restart, before its first status")
            if time.monotonic() > deadline:
                raise TimeoutError(f"no status from the restarted uvmsd of agent {agent_id}")
            self.clock.lc.handle_timeout(50)
        self.restarted_at.setdefault(agent_id, []).append(self.clock.t)

    def publish_exchange(self, channel: str, data: bytes) -> None:
        """Put one cooperative exchange message (coop_*_t bytes) on the fleet's LCM, as a partner would."""
        self.clock.lc.publish(channel, data)

    # ---- running ----
    @property
    def t(self) -> float:
        return self.clock.t

    def step(self) -> None:
        self.clock.step()
        if self.cooperative:
            self._hold_object()
        running = [v for v in self.vehicles if v.running]
        mismatch = max_pairwise_difference([v.tool_twist() for v in running])
        self.max_realised_twist_mismatch = max(self.max_realised_twist_mismatch, mismatch)

    def _hold_object(self) -> None:
        """The carried object is rigid and the grasps are stiff (the closed chain of the paper's section
        IV): after every step the vehicles, the compliant part of the chain, are placed so that each arm
        holds the one object, at the mean of the poses their arms would put it at. Without it the
        vehicles' independent velocity-tracking errors would tear the simulated object apart (0.24 m
        after a transport), which no real object allows. A vehicle whose daemon was killed still holds
        the object."""
        held = [(v, a) for v, a in zip(self.vehicles, self.scenario.agents) if v.drives is not None]
        if len(held) < 2:
            return
        grasps = [v.tool_pose() for v, _ in held]
        objects = []
        for G, (_, a) in zip(grasps, held):
            obj_i = G.copy()  # the object frame from this grasp: the grasp frame rotated back by the yaw
            obj_i[:3, :3] = G[:3, :3] @ rpy_to_rot(0.0, 0.0, -math.radians(a.grasp_yaw_deg))
            objects.append(obj_i)
        obj = mean_pose(objects)
        for G, (v, a) in zip(grasps, held):
            wTv = np.eye(4)
            wTv[:3, :3], wTv[:3, 3] = v.vehicle.R, v.vehicle.p
            moved = grasp_frame(obj, a.grasp_yaw_deg) @ np.linalg.inv(G) @ wTv
            U, _, Vt = np.linalg.svd(moved[:3, :3])
            v.vehicle.R, v.vehicle.p = U @ Vt, moved[:3, 3].copy()

    def all_within(self, tol_m: float, tol_rad: float) -> bool:
        """Every running daemon runs the mission (RUN: before it, the daemon has no goal and reports zero
        errors) and reports the object within the tolerances (its own estimate)."""
        for v in self.vehicles:
            if not v.running:
                continue
            if v.state is None or v.mode != "RUN":
                return False
            if np.linalg.norm(v.state.goal_position_error) > tol_m:
                return False
            if np.linalg.norm(v.state.goal_orientation_error) > tol_rad:
                return False
        return True

    def run(
        self,
        duration_s: float,
        tol_m: float = 0.01,
        tol_rad: float = 0.01,
        kill_agent: int | None = None,
        kill_at_s: float | None = None,
        restart_at_s: float | None = None,
        progress=None,
    ) -> bool:
        """Run until every running daemon reports the object within tolerance, or for duration_s; kill
        kill_agent's daemon at kill_at_s (and start it again at restart_at_s). True if the tolerance was
        reached."""
        w0 = time.monotonic()
        n = int(round(duration_s / self.dt))
        reached = False
        for k in range(n):
            if kill_agent is not None and kill_agent not in self.killed_at and self.t >= kill_at_s - 1e-9:
                self.kill(kill_agent)
            if (
                restart_at_s is not None
                and kill_agent in self.killed_at
                and kill_agent not in self.restarted_at
                and self.t >= restart_at_s - 1e-9
            ):
                self.restart(kill_agent)
            self.step()
            if progress is not None:
                progress(k + 1, n, self.t)
            if self.all_within(tol_m, tol_rad):
                reached = True
                break
        self.wall_time_s = time.monotonic() - w0
        return reached

    # ---- results ----
    def max_commanded_twist_mismatch(self) -> float:
        """max over cycles of the largest difference between the object twists the daemons command
        (vehicle_state_t.tool_twist of the same cycle)."""
        cycles = commands_by_cycle(self.records).values()
        return max((max_pairwise_difference(list(tw.values())) for tw in cycles), default=0.0)

    def simulation_difference(self) -> dict[str, Any]:
        """The same scenario in the simulation (``uvmsctl sim coop``: kinematic agents, synchronous
        exchange, the rigid object) for as long as this fleet carried the object (from the first cycle
        with a goal error, i.e. in RUN, to the last), and per agent the distance between the object
        positions, by the agent's own estimate, that the two runs end with."""
        from .. import coop

        if self.scenario.config is None:
            raise ValueError("simulation_difference: the fleet scenario has no scenario file")
        starts, ends = [], []
        for rec in self.records.values():
            moving = [t for t, e in zip(rec.t, rec.position_error) if e > 0.0]
            if not moving:
                raise ValueError("simulation_difference: a daemon never ran the mission")
            starts.append(moving[0])
            ends.append(rec.t[-1])
        t0, t1 = max(starts), min(ends)
        s = coop.Scenario(
            str(self.scenario.config), agents=len(self.vehicles), duration=t1 - t0, goal=self.goal
        )
        s.run(-1)
        per = {}
        for i, v in enumerate(self.vehicles):
            rec = self.records[v.agent_id]
            k = min(range(len(rec.t)), key=lambda j: abs(rec.t[j] - t1))
            sim_err = np.asarray(s.records(i)["position_error"])[-1]
            per[str(v.agent_id)] = float(np.linalg.norm(np.asarray(rec.position_error_vec[k]) - sim_err))
        return {"simulated_s": t1 - t0, "position_difference_m": per}

    def summary(self, tol_m: float = 0.01, tol_rad: float = 0.01) -> dict[str, Any]:
        """summary.json: per agent id (by the daemon's own estimate unless said otherwise), and the
        cooperation metrics of the run."""
        from .._core import model as _model
        from ..coop import _first_inside
        from ..summary import safety_row_figures, task_records, tilt_angles, transport_speeds

        per: dict[str, dict[str, Any]] = {}
        for v, a in zip(self.vehicles, self.scenario.agents):
            rec = self.records[v.agent_id]
            if not rec.t:
                raise ValueError(f"summary: no vehicle_state_t from agent {v.agent_id}")
            t = np.asarray(rec.t)
            ep, eo = np.asarray(rec.position_error), np.asarray(rec.orientation_error)
            m = _model.UvmsModel.from_yaml(str(v.vehicle_path))
            q = np.asarray(rec.q)
            margin = np.minimum(q - np.asarray(m.q_min), np.asarray(m.q_max) - q)
            status = v.status if v.running else self.statuses.get(v.agent_id, v.status)
            # The agent's grasp frame at the object goal (the daemon of a cooperating agent is sent the
            # object goal itself).
            truth_p, truth_o = v.goal_errors(grasp_frame(self.goal, a.grasp_yaw_deg))
            tlog = self.task_logs[v.agent_id]
            n = min(len(rec.t), len(tlog.t))  # the last cycle's task message may still be on its way
            tasks = task_records(tlog.messages[:n])
            safety = safety_row_figures(tasks, np.asarray(tlog.t[:n]))
            speeds = transport_speeds(np.asarray(rec.tool_twist[:n]), tasks)
            per[str(v.agent_id)] = {
                "final_position_error_m": float(ep[-1]),
                "final_orientation_error_rad": float(eo[-1]),
                "reached": bool(ep[-1] <= tol_m and eo[-1] <= tol_rad),
                "time_to_1cm_s": _first_inside(t, ep < 0.01),
                "min_joint_margin_rad": float(margin.min()),
                "max_tilt_rad": float(tilt_angles(np.asarray(rec.vehicle_quaternion)).max()),
                **speeds,
                "max_safety_row_violation": safety["max_safety_row_violation"],
                "safety_row_violation_at": safety["violation"],
                "final_safety_activations": safety["final_safety_activations"],
                "cycle_allocations": int(status.cycle_allocations) if status else None,
                "deadline_misses": int(status.deadline_misses) if status else None,
                "final_mode": status.mode_name if status else "",
                "killed_at_s": self.killed_at.get(v.agent_id),
                "restarted_at_s": self.restarted_at.get(v.agent_id, []),
                "simulated_position_error_m": truth_p,
                "simulated_orientation_error_rad": truth_o,
                "can_bus": v.can_url,
                "cycles_reported": len(rec.t),
            }
        law = (
            self.vehicles[0].cfg.get("cooperation", {}).get("law", "constrained")
            if self.cooperative
            else None
        )
        return {
            "mode": "cooperative" if self.cooperative else "independent",
            "backend": self.backend,
            "law": law,
            # The simulation's keys (uvmsctl sim coop), each a mapping by agent id ...
            **{key: {i: a[key] for i, a in per.items()} for key in _PER_AGENT_KEYS},
            # ... and every figure of each agent together.
            "agents": per,
            "goal": _pose_yaml(self.goal),
            "goal_tolerance_m": tol_m,
            "goal_tolerance_rad": tol_rad,
            "reached": all(a["reached"] for v, a in zip(self.vehicles, per.values()) if v.running),
            "max_commanded_twist_mismatch": self.max_commanded_twist_mismatch(),
            "max_realised_twist_mismatch": self.max_realised_twist_mismatch,
            "max_object_stretch_m": commanded_stretch(self.records, self.dt),
            "dt": self.dt,
            "steps": self.clock.seq,
            "sim_time_s": self.t,
            "wall_time_s": self.wall_time_s,
            "log": str(self.log_path) if self.log_path else None,
        }
