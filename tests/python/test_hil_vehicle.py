"""Rigid-body vehicle dynamics of the HIL simulator (uvms.hil.vehicle)."""

from pathlib import Path

import numpy as np
import pytest
from uvms.hil.vehicle import DynamicsParameters, VehicleDynamics, exp_so3, rot_to_quat, rpy_to_rot

CONFIG = Path(__file__).resolve().parents[2] / "config"


@pytest.fixture(scope="module")
def params():
    return DynamicsParameters.from_yaml(CONFIG / "vehicle_single.yaml")


def test_mass_matrix_is_symmetric_positive_definite(params):
    v = VehicleDynamics(params)
    assert np.allclose(v.M, v.M.T)
    assert np.all(np.linalg.eigvalsh(v.M) > 0)
    assert v.M[0, 0] == pytest.approx(params.mass + params.added_mass[0])
    assert v.num_thrusters == 8


def test_coriolis_does_no_work(params):
    v = VehicleDynamics(params)
    rng = np.random.default_rng(1)
    for _ in range(20):
        nu = rng.normal(size=6)
        assert abs(nu @ v.coriolis(nu) @ nu) < 1e-9 * (1 + np.linalg.norm(nu) ** 2 * 1e3)
        C = v.coriolis(nu)
        assert np.allclose(C, -C.T)


def test_energy_is_conserved_without_damping_and_restoring(params):
    p = DynamicsParameters(**{**params.__dict__})
    p.linear_damping = np.zeros(6)
    p.quadratic_damping = np.zeros(6)
    p.buoyancy = p.weight
    p.r_b = p.r_g.copy()  # restoring forces cancel exactly
    v = VehicleDynamics(p, velocity=[0.3, -0.1, 0.05, 0.1, -0.2, 0.3])
    e0 = v.energy()
    for _ in range(1000):
        v.step(0.01, np.zeros(6))
    assert v.energy() == pytest.approx(e0, rel=1e-6)
    assert np.allclose(v.R.T @ v.R, np.eye(3), atol=1e-12)


def test_positive_buoyancy_rises_at_the_terminal_heave_speed(params):
    v = VehicleDynamics(params)
    for _ in range(3000):  # 30 s
        v.step(0.01, np.zeros(6))
    excess = params.buoyancy - params.weight  # > 0: the vehicle rises (z up is negative in NED)
    dl, dq = params.linear_damping[2], params.quadratic_damping[2]
    w = (-dl + np.sqrt(dl * dl + 4 * dq * excess)) / (2 * dq)
    assert v.nu[2] == pytest.approx(-w, rel=0.02)
    assert v.p[2] < 0
    # The centre of buoyancy is above the centre of gravity: the vehicle stays nearly level. The net
    # buoyancy acts 0.16 m ahead of the body origin where the heave damping acts: the pitch that balances
    # it on the metacentric stiffness W (z_g - z_b) is (B - W) x_b / (W (z_g - z_b)) ~ 0.012 rad.
    expected = excess * params.r_b[0] / (params.weight * (params.r_g[2] - params.r_b[2]))
    assert np.arccos(np.clip(v.R[2, 2], -1, 1)) == pytest.approx(expected, rel=0.1)


def test_restoring_moment_rights_a_tilted_vehicle(params):
    v = VehicleDynamics(params, rotation=rpy_to_rot(0.3, 0.0, 0.0))
    g = v.restoring(v.R)
    assert g[3] < 0, "a positive roll gives a negative (righting) roll moment"
    for _ in range(4000):
        v.step(0.01, np.zeros(6))
    roll = np.arctan2(v.R[2, 1], v.R[2, 2])
    assert abs(roll) < 0.03


def test_surge_force_reaches_the_damping_balance(params):
    v = VehicleDynamics(params)
    F = 60.0
    hold = -v.restoring(v.R)  # cancel the net buoyancy so that only surge is excited
    for _ in range(3000):
        v.step(0.01, np.array([F, 0, 0, 0, 0, 0]) + hold * np.array([0, 0, 1, 0, 0, 0]))
    dl, dq = params.linear_damping[0], params.quadratic_damping[0]
    u = (-dl + np.sqrt(dl * dl + 4 * dq * F)) / (2 * dq)
    assert v.nu[0] == pytest.approx(u, rel=0.03)
    assert abs(v.nu[1]) < 1e-3 and abs(v.nu[5]) < 1e-3


def test_thruster_wrench_follows_the_layout(params):
    v = VehicleDynamics(params)
    names = [t.name for t in params.thrusters]
    speeds = np.zeros(8)
    for i, n in enumerate(names):  # all four horizontal thrusters forward: pure surge
        if n.startswith("h_"):
            speeds[i] = 200.0
    tau = v.thruster_wrench(speeds)
    assert tau[0] > 0
    assert np.allclose(tau[[1, 2, 3, 4, 5]], 0, atol=1e-9)
    assert params.thrusters[0].thrust(380.0) == pytest.approx(51.5025)
    assert params.thrusters[0].thrust(1e6) == pytest.approx(51.5025), "clamped at the curve's end"
    assert params.thrusters[0].thrust(float("nan")) == 0.0


def test_attitude_integration_matches_the_exponential_map(params):
    p = DynamicsParameters(**{**params.__dict__})
    p.linear_damping = np.zeros(6)
    p.quadratic_damping = np.zeros(6)
    p.buoyancy = p.weight
    p.r_g = np.zeros(3)
    p.r_b = np.zeros(3)
    p.inertia = np.diag(np.diag(p.inertia))  # principal axes: a pure yaw rate is a steady rotation
    v = VehicleDynamics(p, velocity=[0, 0, 0, 0, 0, 0.2])
    for _ in range(500):
        v.step(0.01, np.zeros(6))
    assert np.allclose(v.R, exp_so3(np.array([0, 0, 1.0])), atol=1e-6)


def test_navigation_message(params):
    v = VehicleDynamics(params, position=[1, 2, 3], rotation=rpy_to_rot(0.1, -0.2, 0.3), velocity=[0.1] * 6)
    m = v.navigation(1.5, 7, agent_id=0)
    assert m.utime == 1500000 and m.seq == 7 and m.valid
    q = np.array(m.pose.orientation)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert np.allclose(q, rot_to_quat(v.R))
    data = m.encode()
    assert type(m).decode(data).pose.position == pytest.approx([1, 2, 3])


def test_bad_vehicle_file_is_rejected(tmp_path):
    f = tmp_path / "v.yaml"
    f.write_text("name: x\n")
    with pytest.raises(ValueError, match="dynamics"):
        DynamicsParameters.from_yaml(f)
