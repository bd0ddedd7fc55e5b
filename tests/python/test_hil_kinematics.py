"""The HIL runner's own forward kinematics (uvms.hil.runner, numpy from the URDF and the vehicle file),
the independent reference of the HIL tests' object errors: per arm it must equal the C++ model (KDL
chain, uvms._core.model) and, for the dual-arm vehicle, give the closed chain of the bar."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from uvms._core import model as um
from uvms.hil.runner import ArmKinematics, joint_drive_list, mean_pose, rotation_angle
from uvms.hil.vehicle import exp_so3

CONFIG = Path(__file__).resolve().parents[2] / "config"


@pytest.mark.parametrize("vehicle", ["vehicle_single.yaml", "vehicle_dual.yaml"])
def test_every_arm_matches_the_cpp_model(vehicle):
    arms = ArmKinematics.all_from_vehicle_yaml(CONFIG / vehicle)
    model = um.UvmsModel.from_yaml(str(CONFIG / vehicle))
    assert len(arms) == model.num_arms
    data = um.UvmsData(model)
    rng = np.random.default_rng(5)
    for _ in range(20):
        state = um.UvmsState(model)
        state.q = rng.uniform(model.q_min, model.q_max)
        state.wTv = um.make_transform(rng.normal(size=3), 0.3 * rng.normal(size=3))
        um.update_kinematics(model, data, state)
        k = 0
        for i, arm in enumerate(arms):
            n = len(arm.q0)
            T = state.wTv @ arm.vehicle_to_tool(state.q[k : k + n])
            np.testing.assert_allclose(T, data.arm(i).wTt, atol=1e-12)
            k += n


def test_dual_arm_closed_chain_at_the_start():
    a, b = ArmKinematics.all_from_vehicle_yaml(CONFIG / "vehicle_dual.yaml")
    assert (a.name, b.name) == ("a", "b")
    Ta, Tb = a.start_pose @ a.vehicle_to_tool(a.q0), b.start_pose @ b.vehicle_to_tool(b.q0)
    assert np.linalg.norm(Ta[:3, 3] - Tb[:3, 3]) < 1e-9
    assert rotation_angle(Ta[:3, :3].T @ Tb[:3, :3]) < 1e-7
    np.testing.assert_allclose(mean_pose([Ta, Tb]), np.eye(4), atol=1e-9)  # the bar centre at the origin


def test_mean_pose_is_the_midpoint_and_the_middle_rotation():
    R = exp_so3(np.array([0.2, -0.1, 0.4]))
    d = exp_so3(np.array([0.0, 0.0, 1e-3]))
    Ta, Tb = np.eye(4), np.eye(4)
    Ta[:3, :3], Tb[:3, :3] = R @ d, R @ d.T
    Ta[:3, 3], Tb[:3, 3] = [1.0, 2.0, 3.0], [1.0, 2.0, 3.002]
    M = mean_pose([Ta, Tb])
    np.testing.assert_allclose(M[:3, 3], [1.0, 2.0, 3.001], atol=1e-15)
    np.testing.assert_allclose(M[:3, :3], R, atol=1e-12)
    assert abs(np.linalg.det(M[:3, :3]) - 1.0) < 1e-12


def test_joint_drive_list_orders_the_buses_as_the_vehicle_file():
    single = yaml.safe_load((CONFIG / "uvmsd_hil.yaml").read_text())["can"]
    assert [j["node_id"] for j in joint_drive_list(single, ["arm"])] == list(range(1, 8))
    dual = yaml.safe_load((CONFIG / "uvmsd_dual_hil.yaml").read_text())["can"]
    ids = list(range(1, 8)) + list(range(21, 28))
    assert [j["node_id"] for j in joint_drive_list(dual, ["a", "b"])] == ids
    dual["arms"].reverse()  # the configuration may list the arms in any order
    assert [j["node_id"] for j in joint_drive_list(dual, ["a", "b"])] == ids


def test_the_daemons_dual_mission_is_mission_dual_with_the_drift_fix():
    """config/mission_dual_uvmsd.yaml (uvmsd_dual*.yaml) = mission_dual.yaml with k_c = 1/s only."""
    paper = yaml.safe_load((CONFIG / "mission_dual.yaml").read_text())
    daemon = yaml.safe_load((CONFIG / "mission_dual_uvmsd.yaml").read_text())
    assert paper["tasks"][0]["type"] == "rigid_grasp" and paper["tasks"][0]["drift_gain"] == 0.0
    assert daemon["tasks"][0]["drift_gain"] == 1.0
    daemon["tasks"][0]["drift_gain"] = 0.0
    assert daemon == paper
    for f in ("uvmsd_dual.yaml", "uvmsd_dual_hil.yaml"):
        assert yaml.safe_load((CONFIG / f).read_text())["mission"] == "mission_dual_uvmsd.yaml"
