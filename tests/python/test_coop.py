"""uvms.coop from Python: message sizes, cross-language codec, validation, policies, `uvmsctl sim coop`."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from uvms import coop
from uvms.cli import main

lcm = pytest.importorskip("lcm")  # a declared dependency: import errors are real failures below
from uvms_msgs import coop_scale_t, coop_twist_ext_t, coop_twist_mu_t, coop_twist_t  # noqa: E402


def test_encoded_sizes_are_the_papers_payload():
    # 8-byte LCM fingerprint + int16 agent id + int32 sequence number + k doubles.
    assert coop.encoded_size("mean") == 8 + 2 + 4 + 6 * 8 == 62
    assert coop.encoded_size("weighted") == 8 + 2 + 4 + 7 * 8 == 70
    assert coop.encoded_size("projected") == 8 + 2 + 4 + 28 * 8 == 238
    assert coop.scale_encoded_size() == 22
    m = coop_twist_t()
    assert len(m.encode()) == 62
    assert len(coop_twist_mu_t().encode()) == 70
    assert len(coop_twist_ext_t().encode()) == 238
    assert len(coop_scale_t().encode()) == 22


def test_python_and_cpp_codecs_interoperate():
    ex = coop.Exchange("BAR", 2, [1], "weighted")
    m = coop_twist_mu_t()
    m.agent_id, m.seq, m.xdot, m.mu = 1, 4, [0.1, -0.2, 0.3, 0.01, 0.02, -0.03], 0.25
    assert ex.receive(ex.twist_channel, m.encode()) == "accepted"
    got = ex.gather(4, np.zeros(6), 1.0)
    assert [g["agent_id"] for g in got] == [1, 2]
    assert np.array_equal(got[0]["xdot"], np.array(m.xdot))  # bit-exact
    assert got[0]["mu"] == 0.25
    # C++-encoded bytes decode in Python.
    a = coop.Exchange("BAR", 1, [2], "projected")
    H = np.diag([1.0, 1.0, 1.0, 0.5, 0.5, 0.0])
    data = a.pack_proposal(7, np.arange(6) * 0.1, 0.3, H)
    d = coop_twist_ext_t.decode(data)
    assert d.agent_id == 1 and d.seq == 7 and d.mu == 0.3
    assert list(d.xdot) == list(np.arange(6) * 0.1)
    assert d.h_upper[0] == 1.0 and d.h_upper[-1] == 0.0 and len(d.h_upper) == 21
    s = coop_scale_t.decode(a.pack_scale(7, 0.5))
    assert (s.agent_id, s.seq, s.scale) == (1, 7, 0.5)


def test_bad_messages_rejected_and_counted():
    ex = coop.Exchange("BAR", 2, [1, 3], "weighted")
    good = coop_twist_mu_t()
    good.agent_id, good.seq, good.xdot, good.mu = 1, 5, [0.0] * 6, 1.0
    b = good.encode()
    assert ex.receive(ex.twist_channel, b[:-1]) == "truncated"
    assert ex.receive(ex.twist_channel, b + b"\x00") == "malformed"
    assert ex.receive(ex.twist_channel, b"\x01\x02\x03") == "truncated"
    assert ex.receive(ex.twist_channel, coop_twist_t().encode()) == "malformed"  # wrong type
    assert ex.receive("COOP_CRATE_TWIST_MU", b) == "unknown_channel"  # another object
    assert ex.receive(ex.twist_channel, b) == "accepted"
    assert ex.receive(ex.twist_channel, b) == "duplicate"
    good.seq = 4
    assert ex.receive(ex.twist_channel, good.encode()) == "out_of_order"
    good.seq, good.agent_id = 6, 9
    assert ex.receive(ex.twist_channel, good.encode()) == "foreign_agent"
    good.agent_id, good.xdot = 1, [math.nan, 0, 0, 0, 0, 0]
    assert ex.receive(ex.twist_channel, good.encode()) == "non_finite"
    good.xdot, good.mu = [0.0] * 6, -1.0
    assert ex.receive(ex.twist_channel, good.encode()) == "invalid_value"
    c = ex.counters
    assert c["accepted"] == 1
    assert c["rejected"] == 10
    with pytest.raises(ValueError):
        ex.pack_proposal(0, np.array([math.nan, 0, 0, 0, 0, 0]), 1.0, np.eye(6))
    with pytest.raises(ValueError):
        coop.Exchange("BAR", 2, [2], "weighted")  # self in the partner set
    with pytest.raises(ValueError):
        coop.Exchange("BAR", 2, [1], "median")


def test_policies_checks_19_20():
    rng = np.random.default_rng(0)
    xa, xb = rng.normal(size=6), rng.normal(size=6)
    xc, _ = coop.combine("mean", [xa, xb])
    xc2, _ = coop.combine("mean", [xb, xa])
    assert np.array_equal(xc, xc2) and np.allclose(xc, (xa + xb) / 2, atol=1e-15)
    mu0 = 1e-3
    mb = mu0 + np.linalg.norm(xa - xb)
    xc, _ = coop.combine("weighted", [xa, xb], [mu0, mb])  # agent a unconstrained: xdot_a* = xref
    assert np.linalg.norm((xc - xb) - mu0 / (mu0 + mb) * (xa - xb)) <= 1e-12
    # Projection on the intersection of two 4-D subspaces sharing 2 directions.
    Q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    Ha = Q[:, [0, 1, 2, 3]] @ Q[:, [0, 1, 2, 3]].T
    Hb = Q[:, [0, 1, 4, 5]] @ Q[:, [0, 1, 4, 5]].T
    P = Q[:, [0, 1]] @ Q[:, [0, 1]].T
    xc, halves = coop.combine("projected", [xa, xb], [0.3, 0.7], [Ha, Hb])
    xhat = 0.3 * xa + 0.7 * xb
    assert np.linalg.norm(halves[:, 0] - halves[:, 1]) <= 1e-9
    assert np.linalg.norm(xc - P @ xhat) <= 1e-9
    H = coop.admissible_subspace(Ha)
    assert np.allclose(H, Ha, atol=1e-12)


def test_cli_coop_short_run_writes_outputs(tmp_path):
    out = tmp_path / "coop"
    rc = main(
        [
            "sim",
            "coop",
            "--agents",
            "3",
            "--policy",
            "projected",
            "--out",
            str(out),
            "--duration",
            "4",
            "--quiet",
        ]
    )
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    for key in (
        "final_position_error_m",
        "final_orientation_error_rad",
        "max_object_twist_mismatch",
        "max_estimate_drift_m",
        "min_vehicle_distance_m",
        "bytes_per_exchange_message",
        "min_joint_margin_rad",
        "max_tilt_after_2s_rad",
        "max_velocity_step",
        "reached",
        "steps",
        "dt",
    ):
        assert key in s, key
    assert set(s["final_position_error_m"]) == {"1", "2", "3"}
    assert s["bytes_per_exchange_message"] == 238
    assert s["steps"] == 400
    assert s["max_object_twist_mismatch"] <= 1e-9
    # proposal, scale and (position_period = dt in the shipped scenarios) position, per agent and cycle,
    # and the object estimate every estimate_period (1 s: 4 per agent in the 4 s run)
    assert s["exchange_messages_logged"] == 3 * 3 * 400 + 3 * 4
    assert (out / "log.lcm").is_file()
    for f in ("object_path.png", "cooperation.png", "agent_1/velocities.png", "agent_3/object_error.png"):
        assert (out / f).is_file(), f
    # The merged log holds every agent and every exchanged message.
    chans = {}
    for ev in lcm.EventLog(str(out / "log.lcm"), "r"):
        chans[ev.channel] = chans.get(ev.channel, 0) + 1
    assert chans["COOP_BAR_TWIST_EXT"] == 3 * 400 and chans["COOP_BAR_SCALE"] == 3 * 400
    assert chans["COOP_BAR_POS"] == 3 * 400
    assert all(chans[f"UVMS_STATE_{i}"] == 400 for i in (1, 2, 3))


def test_cli_coop_law_writes_the_comparison_keys(tmp_path):
    out = tmp_path / "law"
    args = ["sim", "coop", "--agents", "2", "--law", "constrained", "--out", str(out), "--duration", "3"]
    assert main(args + ["--no-plots", "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["law"] == "constrained"
    for key in (
        "time_to_1cm_s",
        "min_joint_margin_rad",
        "max_tilt_rad",
        "max_safety_row_violation",
        "final_safety_activations",
        "speed_ratio",
    ):
        assert set(s[key]) == {"1", "2"}, key
    assert all(v is None for v in s["time_to_1cm_s"].values())  # 3 s: still metres from the goal
    assert set(s["final_safety_activations"]["1"]) == {
        "joint_limits",
        "manipulability",
        "horizontal_attitude",
        "vehicle_distance",
    }
    assert len(s["final_safety_activations"]["1"]["joint_limits"]) == 7
    assert all(0.0 <= v <= 1.0 for v in s["max_tilt_rad"].values())
    assert all(v >= 0.0 for v in s["max_safety_row_violation"].values())
    assert s["bytes_per_position_message"] == 46
    paper = tmp_path / "paper"
    assert (
        main(
            ["sim", "coop", "--law", "paper", "--out", str(paper), "--duration", "3", "--no-plots", "--quiet"]
        )
        == 0
    )
    p = json.loads((paper / "summary.json").read_text())
    assert p["law"] == "paper"
    assert p["final_position_error_m"] != s["final_position_error_m"]


def test_cli_coop_errors(tmp_path, capsys):
    assert main(["sim", "coop", "--agents", "5", "--out", str(tmp_path / "x"), "--quiet"]) == 1
    assert "no shipped scenario" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["sim", "coop", "--policy", "median", "--out", str(tmp_path / "y")])
    with pytest.raises(SystemExit):
        main(["sim", "coop", "--law", "one_run", "--out", str(tmp_path / "z")])


@pytest.mark.parametrize("agents", [2, 3])
def test_shipped_scenarios_acceptance(tmp_path, agents):
    """Checks 16-18 through the user's command (the README's main job for 2 agents)."""
    out = tmp_path / f"coop{agents}"
    assert main(["sim", "coop", "--agents", str(agents), "--out", str(out), "--no-plots", "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == 15000 and s["dt"] == 0.01
    assert all(v <= 0.01 for v in s["final_position_error_m"].values())
    assert all(v <= 0.01 for v in s["final_orientation_error_rad"].values())
    assert s["reached"] is True
    assert s["max_object_twist_mismatch"] <= 1e-9
    assert s["max_estimate_drift_m"] <= 0.01
    assert s["min_vehicle_distance_m"] >= s["vvd_min_distance_m"] - 0.05
    assert s["max_tilt_after_2s_rad"] <= s["tilt_bound_rad"] + 0.02
    assert all(v > 0.03 for v in s["min_joint_margin_rad"].values())
    assert s["bytes_per_exchange_message"] == 70
    assert all(e["rejected"] == 0 and e["held"] == 0 for e in s["exchange"].values())


def test_safety_figures_from_telemetry_match_the_simulation(tmp_path):
    # The HIL fleet computes the safety-row figures of summary.json from the daemons' task_state_t
    # (uvms.summary.safety_row_figures); the simulation computes them in C++ (AgentMetrics). From the
    # simulation's own log, the two must agree: the same definition, two implementations.
    from uvms.summary import read_log, safety_row_figures, transport_speeds

    out = tmp_path / "run"
    assert main(["sim", "coop", "--out", str(out), "--duration", "15", "--no-plots", "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    for agent in ("1", "2"):
        rec = read_log(str(out / "log.lcm"), int(agent))
        assert any(r.inequality for r in rec.tasks.values()) and not rec.tasks["object"].inequality
        fig = safety_row_figures(rec.tasks, rec.t)
        assert s["max_safety_row_violation"][agent] > 0.0  # so the comparison can fail
        assert fig["max_safety_row_violation"] == pytest.approx(
            s["max_safety_row_violation"][agent], rel=1e-9
        )
        assert fig["violation"]["task"] == s["safety_row_violation_at"][agent]["task"]
        assert fig["violation"]["row"] == s["safety_row_violation_at"][agent]["row"]
        for name, act in s["final_safety_activations"][agent].items():
            assert fig["final_safety_activations"][name] == pytest.approx(act, abs=1e-12), name
        speeds = transport_speeds(rec.tool_twist, rec.tasks)
        assert speeds["speed_ratio"] == pytest.approx(s["speed_ratio"][agent], rel=1e-6)


def test_safety_row_figures_definition():
    # One inequality row with activation 1 and reference +0.1 moving at -0.3: violation 0.3 at t = 1;
    # the same row at activation 0.4 (below 0.5) or with reference 0 does not count.
    from uvms.summary import TaskRecord, safety_row_figures

    n = 4
    vel = np.array([[0.0], [-0.3], [-0.5], [-0.9]])
    act = np.array([[1.0], [1.0], [0.4], [1.0]])
    ref = np.array([[0.1], [0.1], [0.1], [0.0]])
    rec = TaskRecord(
        "jl", "joint_limits", "JL", act, np.ones(n), ref, np.zeros((n, 1)), np.zeros((n, 1)), vel, True
    )
    eq = TaskRecord(
        "obj", "object_pose", "OBJ", act, np.ones(n), ref, np.zeros((n, 1)), np.zeros((n, 1)), vel, False
    )
    fig = safety_row_figures({"jl": rec, "obj": eq}, np.arange(n) * 0.5)
    assert fig["max_safety_row_violation"] == pytest.approx(0.3)
    assert fig["violation"] == {"value": pytest.approx(0.3), "task": "jl", "row": 0, "t": 0.5}
    assert fig["final_safety_activations"] == {"jl": [1.0]}
