"""Python bindings of the UVMS kinematic model (uvms._core.model)."""

import pathlib

import numpy as np
import pytest
from uvms._core import model as um

CONFIG = pathlib.Path(__file__).resolve().parents[2] / "config"


@pytest.fixture(scope="module")
def single():
    return um.UvmsModel.from_yaml(str(CONFIG / "vehicle_single.yaml"))


def test_load_and_shapes(single):
    assert single.num_arms == 1 and single.nq == 7 and single.dof == 13 and single.vehicle_column == 7
    assert single.arm(0).joint_names[0] == "arm_joint1"
    assert [c.name for c in single.cameras] == ["transport", "positioning"]
    assert single.q0.shape == (7,)
    assert single.start_pose.shape == (4, 4)
    assert single.has_dynamics and single.dynamics.mass > 0
    assert len(single.thrusters) == 8
    data = um.UvmsData(single)
    um.update_kinematics(single, data)
    a = data.arm(0)
    assert a.J.shape == (6, 7) and a.S.shape == (6, 6) and a.Jt.shape == (6, 13) and a.bJe.shape == (6, 7)
    assert data.camera(1).J.shape == (6, 13)
    # shipped start: object at the world origin, world-aligned
    np.testing.assert_allclose(a.wTt, np.eye(4), atol=1e-12)


def test_jacobian_matches_finite_differences(single):
    rng = np.random.default_rng(3)
    state = um.UvmsState(single)
    state.q = rng.uniform(single.q_min, single.q_max)
    T = um.make_transform(rng.normal(size=3), rng.normal(size=3))
    state.wTv = T
    data = um.UvmsData(single)
    um.update_kinematics(single, data, state)
    Jt = data.arm(0).Jt.copy()
    h = 1e-6
    fd = np.zeros((6, 13))
    for k in range(13):
        poses = []
        for sgn in (1, -1):
            s = um.UvmsState(single, state.q, state.wTv)
            ydot = np.zeros(13)
            ydot[k] = sgn
            um.integrate(single, s, ydot, h)  # one exact coordinate step
            um.update_kinematics(single, data, s)
            poses.append(data.arm(0).wTt)
        fd[:, k] = um.cartesian_error(poses[1], poses[0]) / (2 * h)
    assert np.linalg.norm(fd - Jt) / np.linalg.norm(Jt) < 1e-6


def test_config_errors_are_value_errors(tmp_path):
    text = (CONFIG / "vehicle_single.yaml").read_text().replace("base_link: arm_base", "base_link: nosuch")
    with pytest.raises(
        ValueError, match=r"bad\.yaml: arms\[0\]\.urdf: .*'nosuch' \(base link\) does not exist"
    ):
        um.UvmsModel.from_yaml_string(text, "bad.yaml", str(CONFIG))
    with pytest.raises(ValueError, match="cannot open"):
        um.UvmsModel.from_yaml(str(tmp_path / "missing.yaml"))
    with pytest.raises(ValueError, match="unsupported type 'prismatic'"):
        urdf = tmp_path / "p.urdf"
        urdf.write_text((CONFIG / "arm7.urdf").read_text().replace('"revolute"', '"prismatic"', 1))
        um.load_urdf_chain(str(urdf), "arm_base", "arm_flange")


def test_bad_state_raises(single):
    data = um.UvmsData(single)
    s = um.UvmsState(single)
    q = s.q.copy()
    q[0] = np.nan
    s.q = q
    with pytest.raises(ValueError, match="non-finite"):
        um.update_kinematics(single, data, s)
    with pytest.raises(ValueError, match="non-finite"):
        um.integrate(single, um.UvmsState(single), np.full(13, np.nan), 0.01)
    with pytest.raises(ValueError):
        s.wTv = np.zeros((4, 4))


def test_dual_closed_chain_and_lie():
    dual = um.UvmsModel.from_yaml(str(CONFIG / "vehicle_dual.yaml"))
    d = um.UvmsData(dual)
    um.update_kinematics(dual, d)
    assert dual.dof == 20
    assert np.linalg.norm(um.closed_chain_error(d)) < 1e-12
    R1 = um.exp_so3(np.array([0.1, -0.2, 0.3]))
    R2 = um.exp_so3(np.array([0.0, 0.0, 0.5])) @ R1
    np.testing.assert_allclose(um.versor_lemma(R1, R2), [0, 0, 0.5], atol=1e-12)
    np.testing.assert_allclose(um.saturate(np.array([1.0, -4.0]), 2.0), [0.5, -2.0])
    np.testing.assert_allclose(um.Phi(np.ones(3)) @ um.Phi(-np.ones(3)), np.eye(6), atol=1e-15)


def test_vehicle_pose_for_tool_pose(single):
    goal = um.make_transform(np.array([8.0, 5.0, 1.0]), np.array([np.pi / 6, 0.0, 0.0]))
    wTv = um.vehicle_pose_for_tool_pose(single, single.q0, goal)
    data = um.UvmsData(single)
    um.update_kinematics(single, data, um.UvmsState(single, single.q0, wTv))
    np.testing.assert_allclose(data.arm(0).wTt, goal, atol=1e-12)
    np.testing.assert_allclose(
        um.vehicle_pose_for_tool_pose(single, single.q0, np.eye(4)), single.start_pose, atol=1e-12
    )
    with pytest.raises(ValueError, match="arm index"):
        um.vehicle_pose_for_tool_pose(single, single.q0, goal, 3)
