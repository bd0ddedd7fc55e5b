"""uvmsctl: `sim single` acceptance (issue 3), other goals, unreachable and rejected goals/starts,
argument validation, `plot` from a log, `sim dual` (issue 4) and `sim coop` registration."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from uvms import cli, summary

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SINGLE_PLOTS = {"activations.png", "velocities.png", "object_error.png", "paths_3d.png"}
DUAL_PLOTS = SINGLE_PLOTS | {"activations_joint_limits.png", "activations_other.png", "closed_chain.png"}


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *(["-S"] if sys.flags.no_site else []), "-m", "uvms.cli", *args],
        capture_output=True,
        text=True,
        timeout=900,
    )


def pngs(d: Path) -> set[str]:
    out = set()
    for p in d.glob("*.png"):
        data = p.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000, p
        out.add(p.name)
    return out


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    out = tmp_path_factory.mktemp("single")
    r = run_cli("sim", "single", "--out", str(out), "--goal", "8", "5", "1", "30", "0", "0")
    assert r.returncode == 0, r.stderr
    return out, r


def test_single_acceptance(shipped):
    out, r = shipped
    s = json.loads((out / "summary.json").read_text())
    assert tuple(s) == summary.SINGLE_KEYS  # exactly the issue-3 keys
    assert s["reached"] is True
    assert s["final_position_error_m"] <= 0.01
    assert s["final_orientation_error_rad"] <= 0.01
    assert s["min_joint_margin_rad"] > 0.0
    rec = summary.read_log(str(out / "log.lcm"))
    assert s["max_tilt_after_2s_rad"] <= rec.info.tilt_max_rad
    assert s["steps"] == 12000 and s["dt"] == 0.01 and s["wall_time_s"] > 0
    assert 0 < s["time_to_goal_s"] <= 120
    # phase switch present in the log and visible in the activation plot's data
    switches = rec.switch_times()
    assert [(a, b) for _t, a, b in switches] == [("TRANSPORT", "POSITIONING")]
    ts = switches[0][0]
    k = int(np.searchsorted(rec.t, ts))
    ccp = rec.tasks["camera_positioning"].level_activation
    cct = rec.tasks["camera_transport"].level_activation
    assert ccp[k - 1] == 0 and cct[k - 1] == 1
    assert ccp[k + 150] == pytest.approx(1) and cct[k + 150] == pytest.approx(0)
    assert 0 < ccp[k + 50] < 1  # smooth ramp, T_tr = 1 s
    assert pngs(out) == SINGLE_PLOTS
    assert "phase switch TRANSPORT -> POSITIONING" in r.stdout
    assert "goal reached" in r.stdout


def test_velocity_step_halves_with_dt(shipped, tmp_path):
    out, _r = shipped
    r = run_cli("sim", "single", "--out", str(tmp_path), "--dt", "0.005", "--no-plots", "--quiet")
    assert r.returncode == 0, r.stderr
    s1 = json.loads((out / "summary.json").read_text())
    s2 = json.loads((tmp_path / "summary.json").read_text())
    assert s2["steps"] == 24000
    assert s2["max_velocity_step"] / s1["max_velocity_step"] == pytest.approx(0.5, abs=0.1)
    # the switching window alone
    windows = []
    for d in (out, tmp_path):
        rec = summary.read_log(str(d / "log.lcm"))
        ts = rec.switch_times()[0][0]
        steps = summary.velocity_steps(rec)
        w = (rec.t >= ts) & (rec.t < ts + 1.1)
        windows.append(steps[w].max())
    assert windows[1] / windows[0] == pytest.approx(0.5, abs=0.1)


def test_no_transition_baseline_jumps(shipped, tmp_path):
    out, _r = shipped
    r = run_cli("sim", "single", "--out", str(tmp_path), "--no-transition", "--duration", "40", "--no-plots")
    assert r.returncode == 0, r.stderr
    base = json.loads((tmp_path / "summary.json").read_text())
    smooth = json.loads((out / "summary.json").read_text())
    assert base["max_velocity_step"] > 3 * smooth["max_velocity_step"]


@pytest.mark.parametrize("goal", [("-4", "3", "2", "0", "0", "45"), ("6", "-6", "0.5", "-20", "0", "-30")])
def test_other_reachable_goals(tmp_path, goal):
    r = run_cli("sim", "single", "--out", str(tmp_path), "--goal", *goal, "--no-plots", "--quiet")
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["reached"] is True
    assert s["final_position_error_m"] <= 0.01 and s["final_orientation_error_rad"] <= 0.01
    assert s["min_joint_margin_rad"] > 0
    assert s["max_tilt_after_2s_rad"] <= 0.2
    rec = summary.read_log(str(tmp_path / "log.lcm"))
    assert np.allclose(rec.info.goal_position, [float(v) for v in goal[:3]])
    assert len(rec.switch_times()) == 1


@pytest.mark.parametrize(
    "goal, why",
    [
        # object upside down: higher-priority tasks stop it short of the goal
        (("8", "5", "1", "180", "0", "0"), "stalled, higher-priority tasks still active"),
        (("300", "0", "1", "0", "0", "0"), "still approaching"),  # too far for 120 s at <= 0.25 m/s
    ],
)
def test_unreachable_goal_ends_with_reached_false(tmp_path, goal, why):
    r = run_cli("sim", "single", "--out", str(tmp_path), "--goal", *goal, "--no-plots", "--quiet")
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["reached"] is False and s["time_to_goal_s"] is None
    assert s["final_position_error_m"] > 0.01 or s["final_orientation_error_rad"] > 0.01
    assert "goal NOT reached" in r.stderr and why in r.stderr
    assert all(math.isfinite(v) for v in (s["final_position_error_m"], s["max_velocity_step"]))


def test_strict_exit_status(tmp_path):
    """--strict makes a run that ends short of its goal exit 3; a reached goal still exits 0."""
    args = ("sim", "single", "--no-plots", "--quiet", "--strict", "--duration", "2")
    r = run_cli(*args, "--out", str(tmp_path / "short"))
    assert r.returncode == 3 and "goal NOT reached" in r.stderr, r.stderr
    assert json.loads((tmp_path / "short" / "summary.json").read_text())["reached"] is False
    r = run_cli(
        "sim", "coop", "--no-plots", "--quiet", "--strict", "--duration", "2", "--out", str(tmp_path / "c")
    )
    assert r.returncode == 3 and "goal NOT reached" in r.stderr, r.stderr


def test_limit_violating_start_is_rejected(tmp_path):
    cfg_dir = Path(__file__).resolve().parents[2] / "config"
    mission = (cfg_dir / "mission_single.yaml").read_text()
    vehicle = (cfg_dir / "vehicle_single.yaml").read_text()
    (tmp_path / "arm7.urdf").write_text((cfg_dir / "arm7.urdf").read_text())
    # start posture with joint 2 beyond its URDF limit (2.09 rad)
    vehicle = vehicle.replace("q0: [0.0, 0.9, 0.0,", "q0: [0.0, 2.2, 0.0,", 1)
    assert "q0: [0.0, 2.2" in vehicle
    (tmp_path / "vehicle_single.yaml").write_text(vehicle)
    (tmp_path / "mission_single.yaml").write_text(mission)
    r = run_cli(
        "sim", "single", "--out", str(tmp_path / "o"), "--config", str(tmp_path / "mission_single.yaml")
    )
    assert r.returncode == 1
    assert "uvmsctl: error:" in r.stderr and ("limit" in r.stderr)
    assert not (tmp_path / "o" / "summary.json").exists()


@pytest.mark.parametrize(
    "args, msg",
    [
        (["--dt", "0"], "must be a finite number > 0"),
        (["--dt", "-0.01"], "must be a finite number > 0"),
        (["--duration", "abc"], "is not a number"),
        (["--goal", "1", "2", "3"], "expected 6 arguments"),
        (["--goal", "1", "2", "nan", "0", "0", "0"], "must be finite"),
        (["--config", "/nonexistent.yaml"], "does not exist"),
    ],
)
def test_argument_validation(tmp_path, args, msg):
    r = run_cli("sim", "single", "--out", str(tmp_path), *args)
    assert r.returncode != 0
    assert msg in r.stderr


def test_scenario_and_config_must_agree(tmp_path):
    dual = Path(__file__).resolve().parents[2] / "config" / "mission_dual.yaml"
    r = run_cli("sim", "single", "--out", str(tmp_path), "--config", str(dual), "--duration", "1")
    assert r.returncode == 1 and "needs 1" in r.stderr


def test_missing_out_is_a_usage_error():
    r = run_cli("sim", "single")
    assert r.returncode == 2 and "--out" in r.stderr


def test_plot_redraws_from_the_log(shipped, tmp_path):
    out, _r = shipped
    r = run_cli("plot", str(out / "log.lcm"), "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert pngs(tmp_path) == SINGLE_PLOTS
    r = run_cli("plot", str(tmp_path / "missing.lcm"), "--out", str(tmp_path))
    assert r.returncode == 1 and "does not exist" in r.stderr


def test_summary_command_matches_summary_json(shipped):
    out, _r = shipped
    r = run_cli("summary", str(out / "log.lcm"))
    assert r.returncode == 0, r.stderr
    a = json.loads(r.stdout)
    b = json.loads((out / "summary.json").read_text())
    a.pop("wall_time_s")
    b.pop("wall_time_s")
    assert a == b


def test_dual_acceptance(tmp_path):
    r = run_cli("sim", "dual", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert tuple(s) == summary.SINGLE_KEYS + summary.DUAL_KEYS
    assert s["reached"] is True
    assert s["final_position_error_m"] <= 0.01 and s["final_orientation_error_rad"] <= 0.01
    assert s["max_closed_chain_error_m"] <= 1e-3 and s["max_closed_chain_error_rad"] <= 1e-3
    assert s["max_grasp_constraint_residual"] <= 1e-6
    assert s["min_joint_margin_rad"] > 0 and s["max_tilt_after_2s_rad"] <= 0.2
    assert pngs(tmp_path) == DUAL_PLOTS
    rec = summary.read_log(str(tmp_path / "log.lcm"))
    assert rec.info.arm_dof == (7, 7) and rec.q.shape == (12000, 14)


def _choices(parser):
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices


def test_every_command_group_is_registered():
    commands = _choices(cli.build_parser())
    assert {"sim", "hil", "mission", "demo", "plot", "summary", "check-config", "keys"} <= set(commands)
    assert set(_choices(commands["sim"])) == {"single", "dual", "coop"}
    assert set(_choices(commands["hil"])) == {"coop"}


def test_version():
    import uvms

    r = run_cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"uvmsctl (uvms) {uvms.__version__}"


def test_progress_bar_only_on_a_terminal(tmp_path):
    import os
    import pty

    cmd = [sys.executable, *(["-S"] if sys.flags.no_site else []), "-m", "uvms.cli"]
    args = ["sim", "single", "--out", str(tmp_path), "--duration", "5", "--no-plots"]
    pid, fd = pty.fork()
    if pid == 0:  # child: stdout is the pty
        os.execv(cmd[0], cmd + args)
    chunks = []
    while True:
        try:
            data = os.read(fd, 4096)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    _, status = os.waitpid(pid, 0)
    out = b"".join(chunks).decode(errors="replace")
    assert os.WEXITSTATUS(status) == 0, out
    assert "\r[" in out and "100.0%" in out
    r = run_cli(*args)  # not a terminal: no bar (plain lines every few seconds: test_progress.py)
    assert r.returncode == 0 and "\r" not in r.stdout
