"""Rigid-body dynamics of the vehicle for hardware-in-the-loop runs (Fossen's 6-DOF marine-craft model).

    M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau_thrusters
    p_dot = R nu_1,  R_dot = R [nu_2]x                    (world NED, body <v>: x fwd, y stbd, z down)

* M = M_RB + M_A: rigid-body mass and inertia (about the centre of gravity, moved to the body origin) plus
  the diagonal added mass.
* C(nu): Coriolis and centripetal terms of M_RB and M_A, in the skew-symmetric form
  C = [[0, -S(M11 nu1 + M12 nu2)], [-S(M11 nu1 + M12 nu2), -S(M21 nu1 + M22 nu2)]].
* D(nu) = D_lin + D_quad |nu| (diagonal, linear and quadratic damping).
* g(eta): weight at the centre of gravity and buoyancy at the centre of buoyancy (restoring forces).
* tau: the thrusters, each a force along its direction at its position; thrust from the propeller speed
  through the vehicle file's thrust-speed curve (piecewise linear, as in the vehicle YAML).

Parameters come from the vehicle description (config/vehicle_single.yaml, sections dynamics and thrusters).
The arm is not simulated dynamically here: its mass is part of the lumped vehicle mass (the joints are
first-order velocity drives, see drives.py). Integration: classical RK4 on (p, R, nu) with the attitude
propagated by the exponential map, fixed step, deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..rotations import rot_to_quat  # noqa: F401 - part of this module's API
from .vehicle_file import VehicleFile, read_vehicle_file, rpy_to_rot  # noqa: F401 - rpy_to_rot is part of this module's API


def _cross(a, b) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def exp_so3(w: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(w))
    K = skew(w)
    if th < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + np.sin(th) / th * K + (1.0 - np.cos(th)) / th**2 * (K @ K)


@dataclass
class Thruster:
    name: str
    position: np.ndarray
    direction: np.ndarray
    curve_speed: np.ndarray
    curve_thrust: np.ndarray
    time_constant: float = 0.0

    def thrust(self, speed: float) -> float:
        """Static thrust [N] at propeller speed [rad/s]; clamped at the ends of the curve."""
        if not np.isfinite(speed):
            return 0.0
        return float(np.interp(speed, self.curve_speed, self.curve_thrust))


@dataclass
class DynamicsParameters:
    mass: float
    inertia: np.ndarray  # 3x3 about the centre of gravity, on <v>
    added_mass: np.ndarray  # 6
    linear_damping: np.ndarray  # 6
    quadratic_damping: np.ndarray  # 6
    weight: float
    buoyancy: float
    r_g: np.ndarray
    r_b: np.ndarray
    thrusters: list[Thruster] = field(default_factory=list)

    @staticmethod
    def from_yaml(path: str | Path) -> DynamicsParameters:
        """Sections dynamics and thrusters of a vehicle file (read and checked by vehicle_file)."""
        return DynamicsParameters.from_vehicle_file(read_vehicle_file(path))

    @staticmethod
    def from_vehicle_file(vf: VehicleFile) -> DynamicsParameters:
        d = vf.dynamics
        if d is None:
            vf.fail("dynamics", "missing (needed by the HIL vehicle simulator)")
        thrusters = [
            Thruster(t.name, t.position, t.direction, t.curve_speed, t.curve_thrust, t.time_constant)
            for t in vf.thrusters
        ]
        return DynamicsParameters(
            mass=d.mass,
            inertia=d.inertia,
            added_mass=d.added_mass,
            linear_damping=d.linear_damping,
            quadratic_damping=d.quadratic_damping,
            weight=d.weight,
            buoyancy=d.buoyancy,
            r_g=d.centre_of_gravity,
            r_b=d.centre_of_buoyancy,
            thrusters=thrusters,
        )


class VehicleDynamics:
    """State: position p (world NED), rotation R = wRv, body twist nu = [v; omega]."""

    def __init__(self, params: DynamicsParameters, position=None, rotation=None, velocity=None):
        self.params = params
        m, rg = params.mass, params.r_g
        S = skew(rg)
        M_rb = np.zeros((6, 6))
        M_rb[:3, :3] = m * np.eye(3)
        M_rb[:3, 3:] = -m * S
        M_rb[3:, :3] = m * S
        M_rb[3:, 3:] = params.inertia - m * S @ S  # parallel-axis theorem to the body origin
        self.M = M_rb + np.diag(params.added_mass)
        self.M_inv = np.linalg.inv(self.M)
        # Thruster configuration matrix: column i = [d_i; r_i x d_i].
        n = len(params.thrusters)
        self.T = np.zeros((6, n))
        for i, t in enumerate(params.thrusters):
            self.T[:3, i] = t.direction
            self.T[3:, i] = np.cross(t.position, t.direction)
        self.p = np.zeros(3) if position is None else np.asarray(position, dtype=float).copy()
        self.R = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float).copy()
        self.nu = np.zeros(6) if velocity is None else np.asarray(velocity, dtype=float).copy()
        self.nav_position_bias = np.zeros(3)  # navigation error (navigation()), world frame [m]
        self.nav_position_drift = np.zeros(3)  # [m/s]
        self.t = 0.0

    @property
    def num_thrusters(self) -> int:
        return self.T.shape[1]

    def thrusts(self, speeds) -> np.ndarray:
        return np.array([t.thrust(float(s)) for t, s in zip(self.params.thrusters, speeds)])

    def thruster_wrench(self, speeds) -> np.ndarray:
        return self.T @ self.thrusts(speeds)

    def coriolis(self, nu: np.ndarray) -> np.ndarray:
        M = self.M
        a = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
        b = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
        C = np.zeros((6, 6))
        C[:3, 3:] = -skew(a)
        C[3:, :3] = -skew(a)
        C[3:, 3:] = -skew(b)
        return C

    def damping(self, nu: np.ndarray) -> np.ndarray:
        return (self.params.linear_damping + self.params.quadratic_damping * np.abs(nu)) * nu

    def restoring(self, R: np.ndarray) -> np.ndarray:
        """Generalised force of weight and buoyancy on <v> (right-hand side)."""
        pr = self.params
        fg = R[2] * pr.weight  # R^T [0, 0, W]
        fb = R[2] * -pr.buoyancy
        return np.concatenate([fg + fb, _cross(pr.r_g, fg) + _cross(pr.r_b, fb)])

    def acceleration(self, R: np.ndarray, nu: np.ndarray, tau: np.ndarray) -> np.ndarray:
        rhs = tau + self.restoring(R) - self.coriolis(nu) @ nu - self.damping(nu)
        return self.M_inv @ rhs

    def step(self, dt: float, tau: np.ndarray) -> None:
        """Advance by dt under a constant wrench tau (RK4; attitude on SO(3) through the exponential map)."""
        tau = np.asarray(tau, dtype=float)
        if not np.all(np.isfinite(tau)):
            raise ValueError("non-finite wrench")
        p0, R0, nu0 = self.p, self.R, self.nu

        def f(p, R, nu):
            return R @ nu[:3], nu[3:], self.acceleration(R, nu, tau)

        k1 = f(p0, R0, nu0)
        s2 = (p0 + 0.5 * dt * k1[0], R0 @ exp_so3(0.5 * dt * k1[1]), nu0 + 0.5 * dt * k1[2])
        k2 = f(*s2)
        s3 = (p0 + 0.5 * dt * k2[0], R0 @ exp_so3(0.5 * dt * k2[1]), nu0 + 0.5 * dt * k2[2])
        k3 = f(*s3)
        s4 = (p0 + dt * k3[0], R0 @ exp_so3(dt * k3[1]), nu0 + dt * k3[2])
        k4 = f(*s4)
        self.p = p0 + dt / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        w = dt / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        self.R = R0 @ exp_so3(w)
        u, _, vt = np.linalg.svd(self.R)  # keep R orthonormal
        self.R = u @ vt
        self.nu = nu0 + dt / 6.0 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
        self.t += dt

    def step_speeds(self, dt: float, speeds, substeps: int = 1) -> None:
        tau = self.thruster_wrench(speeds)
        for _ in range(substeps):
            self.step(dt / substeps, tau)

    def energy(self) -> float:
        return 0.5 * float(self.nu @ self.M @ self.nu)

    def navigation(self, t: float, seq: int, agent_id: int = 0):
        """The state as a uvms_msgs.navigation_t: no noise, no delay; the position is off by
        nav_position_bias + nav_position_drift t (world frame, zero by default), the navigation error
        of the cooperative scenarios (config/coop_2.yaml, agents[].nav_position_bias_m)."""
        from uvms_msgs import navigation_t

        m = navigation_t()
        m.utime = int(round(t * 1e6))
        m.agent_id = agent_id
        m.seq = seq
        p = self.p + self.nav_position_bias + self.nav_position_drift * t
        m.pose.position = [float(x) for x in p]
        m.pose.orientation = [float(x) for x in rot_to_quat(self.R)]
        m.velocity = [float(x) for x in self.nu]
        m.valid = True
        return m
