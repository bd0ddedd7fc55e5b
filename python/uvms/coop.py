"""Cooperative transport by N >= 2 UVMS agents (paper section IV, eqs. 8-14), over the C++ scenario
runner.

Each agent is its own controller (own model, own object-pose estimate, own hierarchy) running one of
the two cooperative laws (``paper``: the two-run scheme of the paper's eqs. 11-14; ``constrained``: a
one-run proposal re-tuned by a second iCAT solve under the cooperation constraint, config/README.md);
the agents exchange only encoded LCM messages (six numbers plus agent id and sequence number per
cycle for the paper's policy, seven with mu, 28 for the extended policy, one scale factor, and the
vehicle position every position_period), in this process over LCM memq:// or over the link model
(``LinkModel``: a tether, optical or acoustic link with air time, latency, losses and TDMA slots;
config/README.md, "Inter-vehicle link").

    run = CoopRun(agents=2, policy="weighted", law="constrained", log_path="out/log.lcm")
    run = CoopRun(agents=2, link="acoustic", loss=0.3)   # a named link profile, one number overridden
    run.run()
    summary = run.summary()      # the summary.json content
    run.write(out_dir)           # summary.json, plots per agent and of the cooperation (from the log)
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._core import coop as _coop
from .paths import config_dir, resolve_config
from .sim import goal_matrix

Scenario = _coop.Scenario
Exchange = _coop.Exchange
encoded_size = _coop.encoded_size
scale_encoded_size = _coop.scale_encoded_size
position_encoded_size = _coop.position_encoded_size
combine = _coop.combine
admissible_subspace = _coop.admissible_subspace
LinkParams = _coop.LinkParams
LinkModel = _coop.LinkModel
ExchangeSchedule = _coop.ExchangeSchedule
link_profile = _coop.link_profile
link_profile_names = _coop.link_profile_names
link_paced_duration = _coop.link_paced_duration
MAX_PACED_DURATION_S = _coop.MAX_PACED_DURATION_S
schedule_for = _coop.schedule_for
air_time = _coop.air_time

POLICIES = ("mean", "weighted", "projected")
LAWS = tuple(_coop.LAWS)
SHIPPED = {2: "coop_2.yaml", 3: "coop_3.yaml"}
#: coop::CoopMode in its order (cpp/include/uvms/coop/agent.hpp), the names of daemon_status_t.coop_mode
COOP_MODES = ("cooperating", "fading_out", "holding_object", "fading_in")


def link_options(
    link: str | None = None,
    latency: float | None = None,
    loss: float | None = None,
    bitrate: float | None = None,
    seed: int | None = None,
) -> dict[str, Any]:
    """The Scenario keyword arguments (ScenarioOptions link_*) of a link profile and the numbers that
    override it; None keeps the scenario YAML's (or the profile's) value. ValueError names the option."""
    if link is not None and link not in link_profile_names():
        raise ValueError(f"unknown link profile '{link}' (known: {', '.join(link_profile_names())})")
    if latency is not None and not (math.isfinite(latency) and latency >= 0.0):
        raise ValueError(f"latency must be a finite number of seconds >= 0, got {latency}")
    if loss is not None and not (0.0 <= loss < 1.0):
        raise ValueError(f"loss must be a probability in [0, 1), got {loss}")
    if bitrate is not None and not (math.isfinite(bitrate) and bitrate >= 0.0):
        raise ValueError(f"bitrate must be a finite number of bit/s >= 0 (0: unlimited), got {bitrate}")
    if seed is not None and seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    kw = {
        "link_profile": link,
        "link_latency_s": latency,
        "link_loss": loss,
        "link_bitrate_bps": bitrate,
        "link_seed": seed,
    }
    return {k: v for k, v in kw.items() if v is not None}


def scenario_config(agents: int) -> Path:
    """Scenario YAML shipped for `agents` vehicles (2 or 3)."""
    if agents not in SHIPPED:
        raise ValueError(
            f"no shipped scenario for {agents} agents (shipped: {sorted(SHIPPED)}); pass --config"
        )
    return config_dir() / SHIPPED[agents]


def _finite_or_none(x: float) -> float | None:
    """JSON has no NaN: an undefined figure (e.g. never below 1 cm) is null."""
    return float(x) if np.isfinite(x) else None


def _first_inside(t: np.ndarray, inside: np.ndarray) -> float | None:
    if not inside.size or not inside[-1]:
        return None
    outside = np.nonzero(~inside)[0]
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(t[k])


class CoopRun:
    """One cooperative run: the C++ Scenario plus summary and plots."""

    def __init__(
        self,
        agents: int = 2,
        policy: str | None = None,
        config: str | os.PathLike | None = None,
        law: str | None = None,
        goal: Sequence[float] | None = None,
        dt: float | None = None,
        duration: float | None = None,
        log_path: str | os.PathLike | None = None,
        link: str | None = None,
        latency: float | None = None,
        loss: float | None = None,
        bitrate: float | None = None,
        seed: int | None = None,
        link_paced: bool = False,
    ) -> None:
        """link: a named link profile (link_profile_names()); latency [s], loss [0, 1), bitrate [bit/s,
        0 unlimited] and seed override single numbers of it. None everywhere: the scenario YAML's.
        link_paced: the run lasts the duration (given or the YAML's) divided by the link's stale gain
        (link_paced_duration), so that a slow link has the time the mission needs over it."""
        if agents < 2:
            raise ValueError(f"at least 2 agents are needed, got {agents}")
        if policy is not None and policy not in POLICIES:
            raise ValueError(f"unknown policy '{policy}' (known: {', '.join(POLICIES)})")
        if law is not None and law not in LAWS:
            raise ValueError(f"unknown law '{law}' (known: {', '.join(LAWS)})")
        if config is not None and Path(config).is_dir():  # a directory with the shipped file names
            config = resolve_config(config, SHIPPED.get(agents, f"coop_{agents}.yaml"))
        self.config = Path(config) if config is not None else scenario_config(agents)
        self.log_path = Path(log_path) if log_path is not None else None
        link_kw = link_options(link, latency, loss, bitrate, seed)
        self.scenario = Scenario(
            str(self.config),
            agents=agents,
            policy=policy,
            law=law,
            dt=dt,
            duration=duration,
            goal=goal_matrix(goal) if goal is not None else None,
            log_path=str(self.log_path) if self.log_path is not None else None,
            link_paced=link_paced,
            **link_kw,
        )
        self.wall_time_s: float | None = None
        self.log_time_s: float | None = None  # finishing the log after the run

    @property
    def agent_ids(self) -> list[int]:
        return list(self.scenario.agent_ids)

    def run(self, progress=None, chunks: int = 200) -> None:
        s = self.scenario
        start = time.perf_counter()
        step = max(1, s.total_steps // chunks)
        while not s.done:
            s.run(step)
            if progress is not None:
                progress(s.steps_done, s.total_steps)
        self.wall_time_s = time.perf_counter() - start
        start = time.perf_counter()
        s.finish_log()
        self.log_time_s = time.perf_counter() - start

    def records(self) -> list[dict[str, Any]]:
        return [self.scenario.records(i) for i in range(self.scenario.num_agents)]

    def agent_metrics(self) -> list[dict[str, Any]]:
        """Per-agent figures of the run (C++ AgentMetrics, cpp/include/uvms/sim/coop_scenario.hpp)."""
        return [self.scenario.agent_metrics(i) for i in range(self.scenario.num_agents)]

    def summary(self) -> dict[str, Any]:
        """summary.json: per-agent final errors (each from its own estimate), the per-agent figures of
        the law comparison (README, "Cooperative laws") and the cooperation metrics, plus the
        single-vehicle keys evaluated over all agents (worst case)."""
        s = self.scenario
        m = s.metrics
        recs = self.records()
        if not recs or recs[0]["steps"] == 0:
            raise ValueError("summary: the run has no cycle")
        ids = [str(r["id"]) for r in recs]
        ep = {i: float(np.linalg.norm(r["position_error"][-1])) for i, r in zip(ids, recs)}
        eo = {i: float(np.linalg.norm(r["orientation_error"][-1])) for i, r in zip(ids, recs)}
        t = recs[0]["t"]
        inside = np.ones(t.size, dtype=bool)
        tilt_max = 0.0
        ydot_step = 0.0
        margin = np.inf
        for r in recs:
            inside &= (np.linalg.norm(r["position_error"], axis=1) <= s.goal_tolerance_m) & (
                np.linalg.norm(r["orientation_error"], axis=1) <= s.goal_tolerance_rad
            )
            tilt_max = max(tilt_max, float(r["tilt"].max()))
            y = np.hstack([r["qdot"], r["vehicle_velocity"]])
            prev = np.vstack([np.zeros((1, y.shape[1])), y[:-1]])
            ydot_step = max(ydot_step, float(np.linalg.norm(y - prev, axis=1).max()))
            margin = min(margin, float(np.minimum(r["q"] - r["q_min"], r["q_max"] - r["q"]).min()))
        xc = recs[0]["xc"]
        am = {i: a for i, a in zip(ids, self.agent_metrics())}

        def per_agent(key: str) -> dict[str, float | None]:
            return {i: _finite_or_none(a[key]) for i, a in am.items()}

        out: dict[str, Any] = {
            "scenario": "coop",
            "agents": [int(i) for i in ids],
            "policy": s.policy,
            "law": s.law,
            "final_position_error_m": ep,
            "final_orientation_error_rad": eo,
            # per agent: see AgentMetrics in cpp/include/uvms/sim/coop_scenario.hpp for the definitions
            "time_to_1cm_s": per_agent("time_to_1cm_s"),
            "mean_speed_mps": per_agent("mean_speed_mps"),
            "mean_ref_speed_mps": per_agent("mean_ref_speed_mps"),
            "speed_ratio": per_agent("speed_ratio"),
            "min_joint_margin_rad": per_agent("min_joint_margin_rad"),
            "max_tilt_rad": per_agent("max_tilt_rad"),
            "max_safety_row_violation": per_agent("max_safety_row_violation"),
            "safety_row_violation_at": {i: a["violation"] for i, a in am.items()},
            "final_safety_activations": {
                i: {name: [float(x) for x in v] for name, v in a["final_safety_activations"].items()}
                for i, a in am.items()
            },
            "max_object_twist_mismatch": float(m["max_object_twist_mismatch"]),
            "max_estimate_drift_m": float(m["max_estimate_drift_m"]),
            "max_estimate_drift_rad": float(m["max_estimate_drift_rad"]),
            "min_vehicle_distance_m": float(m["min_vehicle_distance_m"]),
            "vvd_min_distance_m": float(m["vvd_min_distance_m"]),
            "bytes_per_exchange_message": int(m["bytes_per_exchange_message"]),
            "bytes_per_scale_message": int(m["bytes_per_scale_message"]),
            "bytes_per_position_message": int(m["bytes_per_position_message"]),
            "exchange_messages_logged": int(m["exchange_messages_logged"]),
            "max_common_velocity_step": float(m["max_xc_step"]),
            "max_projection_halves_mismatch": float(m["max_halves_mismatch"]),
            "min_common_scale": float(m["min_scale"]),
            "final_common_velocity_norm": float(np.linalg.norm(xc[-1])),
            "exchange": {i: r["exchange"] for i, r in zip(ids, recs)},
            "link_counters": {i: r["link"] for i, r in zip(ids, recs)},
            "final_mode": {i: COOP_MODES[int(r["mode"][-1])] for i, r in zip(ids, recs)},
            **self._link_figures(am),
            # single-vehicle keys, over all agents (the per-agent min_joint_margin_rad / max_tilt_rad above)
            "min_joint_margin_all_rad": margin,
            "max_tilt_all_rad": tilt_max,
            "max_tilt_after_2s_rad": float(m["max_tilt_after_2s_rad"]),
            "tilt_bound_rad": _finite_or_none(s.tilt_bound),
            "max_velocity_step": ydot_step,
            "time_to_goal_s": _first_inside(t, inside),
            "reached": bool(inside[-1]),
            "steps": int(recs[0]["steps"]),
            "dt": float(s.dt),
            "wall_time_s": self.wall_time_s,
            "failed_cycles": int(m["failed_cycles"]),
        }
        return out

    def _link_figures(self, am: dict[str, dict[str, Any]]) -> dict[str, Any]:
        """The link and what it did to the cooperation (README, "Cooperation over a real link")."""
        s = self.scenario
        m = s.metrics
        return {
            "link": dict(s.link_description()),
            "time_in_hold_s": {i: float(a["time_in_hold_s"]) for i, a in am.items()},
            "bytes_sent": {i: int(a["bytes_sent"]) for i, a in am.items()},
            "max_object_stretch_m": float(m["max_object_stretch_m"]),
            "estimate_disagreement_m": float(m["final_estimate_disagreement_m"]),
            "max_estimate_disagreement_m": float(m["max_estimate_disagreement_m"]),
        }

    def write(
        self, out_dir: str | os.PathLike, plots: bool = True, say: Callable[[str], None] | None = None
    ) -> tuple[Path, list[Path]]:
        """Writes summary.json and (optionally) the plots into out_dir; returns (summary path, plots).

        The plots are drawn from the run's log (uvms.plot.plot_log: the cooperation figures and every
        agent's), so ``uvmsctl plot`` redraws the same files; without a log there are none.
        say(text) is told what is being done."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        summ = self.summary()
        p = out / "summary.json"
        p.write_text(json.dumps(summ, indent=2) + "\n")
        files: list[Path] = []
        if plots and self.log_path is not None and self.log_path.is_file():
            from . import plot

            start = time.perf_counter()
            if say is not None:
                say(f"drawing the plots from {self.log_path} ({os.cpu_count() or 1} processes) ...")
            files = plot.plot_log(self.log_path, out, d_m=summ["vvd_min_distance_m"])
            if say is not None:
                say(f"drew {len(files)} plots in {time.perf_counter() - start:.1f} s")
        return p, files
