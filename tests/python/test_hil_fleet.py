"""`uvmsctl hil coop`: N uvmsd against N simulated vehicles on one lockstep clock (uvms.hil.fleet).

Started here, in the machine's default network namespace, the command must put itself into a private
one (LCM udpm and the userspace CAN buses never reach the host network). The longer fleet run with its
checks is the HIL suite's `fleet` test (tests/hil/hil_suite.py)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("UVMS_BUILD_DIR", ROOT / "build" / "skbuild"))
UVMSD = BUILD / "cpp" / "apps" / "uvmsd"


def uvmsctl(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = f"{BUILD / 'msgs' / 'python'}:{ROOT / 'python'}:{env.get('PYTHONPATH', '')}"
    env.pop("UVMS_HIL_NETNS", None)
    return subprocess.run(
        [sys.executable, "-m", "uvms.cli", "hil", "coop", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=ROOT,
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (["--agents", "1"], "--agents must be >= 2"),
        (["--kill-agent", "2"], "--kill-agent and --kill-at go together"),
        (["--kill-at", "2"], "--kill-agent and --kill-at go together"),
        (["--kill-agent", "2", "--kill-at", "2", "--restart-at", "1"], "--restart-at needs --kill-at before"),
    ],
)
def test_usage_errors(tmp_path, args, message):
    p = uvmsctl("--out", str(tmp_path), *args)
    assert p.returncode == 2, p.stderr
    assert message in p.stderr


def test_unknown_kill_agent(tmp_path):
    p = uvmsctl("--out", str(tmp_path), "--kill-agent", "7", "--kill-at", "1", "--uvmsd", str(UVMSD))
    assert p.returncode == 2, p.stderr
    assert "--kill-agent 7: agents are [1, 2]" in p.stderr


def test_start_states_from_the_scenario():
    """Every vehicle starts where its arm at q0 holds the object at object_start with its grasp: the C++
    scenario's start state, checked through the HIL's own numpy kinematics."""
    from uvms.hil.fleet import fleet_scenario, grasp_frame
    from uvms.hil.runner import CONFIG, ArmKinematics

    scen = fleet_scenario(2)
    assert [a.agent_id for a in scen.agents] == [1, 2]
    assert [a.grasp_yaw_deg for a in scen.agents] == [0.0, 180.0]
    arm = ArmKinematics.from_vehicle_yaml(CONFIG / "vehicle_single.yaml")
    for a in scen.agents:
        np.testing.assert_allclose(a.q0, arm.q0)
        wTt = a.wTv @ arm.vehicle_to_tool(a.q0)
        np.testing.assert_allclose(wTt, grasp_frame(scen.object_start, a.grasp_yaw_deg), atol=1e-9)
    # Vehicle b faces vehicle a across the object.
    ya, yb = (a.wTv[:3, 0] for a in scen.agents)
    assert ya @ yb == pytest.approx(-1.0, abs=1e-9)


def test_two_daemons_one_clock_kill(tmp_path):
    assert UVMSD.exists(), f"uvmsd not built at {UVMSD}"
    out = tmp_path / "run"
    p = uvmsctl(
        "--out",
        str(out),
        "--duration",
        "4",
        "--goal",
        "0.3",
        "0.2",
        "0.1",
        "5",
        "0",
        "0",
        "--kill-agent",
        "2",
        "--kill-at",
        "3",
        "--config",
        str(ROOT / "config" / "uvmsd_hil.yaml"),
        "--quiet",
    )
    assert p.returncode == 0, p.stderr[-3000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["mode"] == "independent" and s["backend"] == "udpmc"
    assert set(s["agents"]) == {"1", "2"}
    a1, a2 = s["agents"]["1"], s["agents"]["2"]
    assert a1["can_bus"] != a2["can_bus"]
    assert a2["killed_at_s"] == pytest.approx(3.0) and a1["killed_at_s"] is None
    assert a1["cycle_allocations"] == 0 and a2["cycle_allocations"] == 0
    assert s["steps"] == 200 and s["sim_time_s"] == pytest.approx(4.0)
    # Agent 1 published every cycle (t = 0 and one per tick), agent 2 until its kill.
    assert a1["cycles_reported"] == 201
    assert 140 <= a2["cycles_reported"] <= 152
    assert s["daemon_exit_status"]["1"] == 0 and s["daemon_exit_status"]["2"] == -9
    for k in ("final_position_error_m", "time_to_1cm_s", "min_joint_margin_rad", "max_tilt_rad"):
        assert k in a1
    assert s["max_commanded_twist_mismatch"] >= 0 and s["max_realised_twist_mismatch"] > 0
    # The LCM log holds every daemon's and the simulator's messages of the run.
    import lcm

    channels = {ev.channel for ev in lcm.EventLog(str(out / "log.lcm"), "r")}
    for ch in ("UVMS_STATE_1", "UVMS_STATE_2", "UVMS_NAV_1", "UVMS_NAV_2", "UVMS_CLOCK", "UVMS_CLOCK_ACK"):
        assert ch in channels, sorted(channels)
    for agent in (1, 2):
        cfg = (out / f"agent{agent}" / "uvmsd.yaml").read_text()
        assert f"agent_id: {agent}" in cfg


def test_agent_configs_are_valid_daemon_configurations(tmp_path):
    """The generated per-agent files: own agent id and `_<id>` channels, the clock channels shared,
    paths absolute, telemetry every cycle, and uvmsd --check-config accepts them."""
    import yaml
    from uvms.hil.fleet import write_agent_config
    from uvms.hil.runner import CONFIG

    template = yaml.safe_load((CONFIG / "uvmsd_hil.yaml").read_text())
    for agent in (1, 2):
        path = write_agent_config(CONFIG / "uvmsd_hil.yaml", tmp_path / f"a{agent}", agent)
        cfg = yaml.safe_load(path.read_text())
        assert cfg["agent_id"] == agent
        ch = cfg["lcm"]["channels"]
        for key, name in template["lcm"]["channels"].items():
            assert ch[key] == (name if key in ("clock", "clock_ack") else f"{name}_{agent}")
        assert Path(cfg["mission"]).is_absolute() and Path(cfg["mission"]).is_file()
        assert cfg["lcm"]["telemetry_rate_hz"] == cfg["loop"]["rate_hz"]
        r = subprocess.run([str(UVMSD), "--check-config", str(path)], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert f"agent {agent}" in r.stdout


def test_max_pairwise_difference():
    from uvms.hil.fleet import max_pairwise_difference

    a, b, c = np.zeros(6), np.r_[1.0, 0, 0, 0, 0, 0], np.r_[0, 0, 0, 0, 0, 3.0]
    assert max_pairwise_difference([a]) == 0.0
    assert max_pairwise_difference([a, b, c]) == pytest.approx(np.sqrt(10.0))


FLEET_TWICE = r"""
import json, sys
from uvms.hil.fleet import HilFleet, fleet_scenario
out = []
for run in range(2):
    f = HilFleet(fleet_scenario(2), sys.argv[2] + f"/run{run}", uvmsd=sys.argv[1], log=False)
    f.start()
    f.run(2.5, tol_m=0.0, tol_rad=0.0)
    out.append({str(v.agent_id): {"p": v.vehicle.p.tolist(), "q": v.joint_positions().tolist(),
                                  "mode": v.mode, "cycles": v.status.cycles} for v in f.vehicles})
    out[-1]["t"] = f.t
    f.stop()
print(json.dumps(out))
"""


def test_fleet_runs_are_reproducible(tmp_path):
    """Two daemons on one lockstep clock: the interleaving is fixed, so two runs are bit-identical."""
    assert UVMSD.exists(), f"uvmsd not built at {UVMSD}"
    env = dict(os.environ)
    env["PYTHONPATH"] = f"{BUILD / 'msgs' / 'python'}:{ROOT / 'python'}:{env.get('PYTHONPATH', '')}"
    net = 'ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec "$@"'
    p = subprocess.run(
        [
            "unshare",
            "-n",
            "sh",
            "-c",
            net,
            "sh",
            sys.executable,
            "-c",
            FLEET_TWICE,
            str(UVMSD),
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    a, b = json.loads(p.stdout.strip().splitlines()[-1])
    assert a == b
    assert a["t"] == pytest.approx(2.5)
    for agent in ("1", "2"):
        assert a[agent]["mode"] == "RUN" and a[agent]["cycles"] == 125
    assert a["1"]["p"] != a["2"]["p"]  # two vehicles, two trajectories


def test_commanded_stretch_integrates_the_difference_of_the_commands():
    from types import SimpleNamespace

    from uvms.hil.fleet import commanded_stretch

    t = [0.02 * k for k in range(100)]
    same = [[0.1, 0.0, 0.0, 0.0, 0.0, 0.3]] * 100
    faster = [[0.1, 0.0, 0.0, 0.0, 0.0, 0.3]] * 50 + [[0.1, 0.01, 0.0, 0.5, 0.0, 0.0]] * 50
    recs = {1: SimpleNamespace(t=t, tool_twist=same), 2: SimpleNamespace(t=t, tool_twist=faster)}
    # 50 cycles of 0.02 s at 1 cm/s apart (the angular part is not a stretch): 1 cm.
    assert commanded_stretch(recs, 0.02) == pytest.approx(0.01)
    # The drift's largest value, not its end: agent 2 back at the same speed, then slower.
    back = faster[:75] + [[0.1, -0.01, 0.0, 0.0, 0.0, 0.0]] * 25
    assert commanded_stretch({1: recs[1], 2: SimpleNamespace(t=t, tool_twist=back)}, 0.02) == pytest.approx(
        5e-3
    )
    # Only the cycles that both reported; one daemon alone stretches nothing.
    assert commanded_stretch({1: recs[1], 2: SimpleNamespace(t=t[:50], tool_twist=faster[:50])}, 0.02) == 0.0
    assert commanded_stretch({1: recs[1]}, 0.02) == 0.0
