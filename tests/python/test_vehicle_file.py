"""The Python reader of the vehicle file (uvms.hil.vehicle_file) against the C++ one (UvmsModel, through
uvms._core): the same values from the shipped files, and the same key named for the same hostile edit."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from uvms._core import model as um
from uvms.hil.vehicle import DynamicsParameters
from uvms.hil.vehicle_file import read_vehicle_file

CONFIG = Path(__file__).resolve().parents[2] / "config"


@pytest.mark.parametrize("name", ["vehicle_single.yaml", "vehicle_dual.yaml"])
def test_same_values_as_the_cpp_reader(name):
    vf = read_vehicle_file(CONFIG / name)
    m = um.UvmsModel.from_yaml(str(CONFIG / name))
    assert vf.name == m.name
    assert len(vf.arms) == m.num_arms
    for a, b in zip(vf.arms, m.arms):
        assert a.name == b.name
        np.testing.assert_allclose(a.mount, b.vTb, atol=1e-15)
        np.testing.assert_allclose(a.tool, b.eTt, atol=1e-15)
    np.testing.assert_allclose(vf.start, m.start_pose, atol=1e-15)
    d, e = vf.dynamics, m.dynamics
    assert d.mass == e.mass and d.weight == e.weight and d.buoyancy == e.buoyancy
    np.testing.assert_array_equal(d.inertia, e.inertia)
    np.testing.assert_array_equal(d.added_mass, e.added_mass)
    np.testing.assert_array_equal(d.centre_of_buoyancy, e.centre_of_buoyancy)
    assert len(vf.thrusters) == len(m.thrusters) == 8
    for t, u in zip(vf.thrusters, m.thrusters):
        assert t.name == u.name
        np.testing.assert_allclose(t.direction, u.direction, atol=1e-15)
        np.testing.assert_array_equal(t.curve_thrust, u.curve_thrust)


EDITS = [
    (r"^  mass: 170", "  mass: 170\n  mass: 171", "dynamics.mass: duplicate key (lines 31 and 32)"),
    (r"^thrusters:(.|\n)*", "thrusters: []\n", "thrusters: must not be empty"),
    (r"position: \[-1\.5139790830491024,", "position: [1e308,", "start.position[0]: absurd value"),
    (r"position: \[-1\.5139790830491024,", "position: [2e5,", "start.position[0]: must be in"),
    (r"^  weight: 1667.7", "  weight: .nan", "dynamics.weight: must be finite"),
    (r"^  weight: 1667.7", "  weigth: 1667.7", "dynamics.weight: missing required key"),
    (r"^name:", "colour: red\nname:", "colour: unknown key"),
    (
        r"^dynamics:",
        "velocity_controller: {bandwidth: 1.5, kpp: 1}\ndynamics:",
        "velocity_controller.kpp: unknown key",
    ),
    (r"xyz: \[0\.6, 0\.0, 0\.5\]", "xyz: [600, 0.0, 0.5]", "arms[0].mount.xyz[0]: must be in [-100, 100]"),
    (
        r"max_thrust_forward: 51\.5025",
        "max_thrust_forward: 5150",
        "thrusters[0].curve.thrust: does not reach",
    ),
    (r"time_constant: 0\.1", "time_constant: -0.1", "thrusters[0].time_constant: must be >= 0 (got -0.1)"),
    (
        r"added_mass: \[16\.365,",
        "added_mass: [-16.365,",
        "dynamics.added_mass[0]: must be >= 0 (got -16.365)",
    ),
    (r"half_fov: 0\.52", "half_fov: 1.6", "cameras[0].half_fov: must be < pi/2 rad"),
    (r"q0: \[0\.0, 0\.9,", "q0: [0.0, 1e10,", "arms[0].q0[1]: absurd value"),
]


@pytest.mark.parametrize("pattern, replacement, message", EDITS)
def test_same_errors_as_the_cpp_reader(tmp_path, pattern, replacement, message):
    for f in ("arm7.urdf",):
        shutil.copy(CONFIG / f, tmp_path / f)
    text, n = re.subn(pattern, replacement, (CONFIG / "vehicle_single.yaml").read_text(), count=1, flags=re.M)
    assert n == 1
    path = tmp_path / "vehicle_single.yaml"
    path.write_text(text)
    with pytest.raises(ValueError) as py_err:
        read_vehicle_file(path)
    with pytest.raises(ValueError) as cpp_err:
        um.UvmsModel.from_yaml(str(path))
    for e in (py_err, cpp_err):
        assert str(e.value).startswith(f"{path}: "), str(e.value)
        assert message in str(e.value), str(e.value)


def test_velocity_controller_section_is_part_of_the_file(tmp_path):
    shutil.copy(CONFIG / "arm7.urdf", tmp_path / "arm7.urdf")
    path = tmp_path / "v.yaml"
    path.write_text((CONFIG / "vehicle_single.yaml").read_text() + "velocity_controller: {bandwidth: 1.5}\n")
    assert len(read_vehicle_file(path).thrusters) == 8
    assert um.UvmsModel.from_yaml(str(path)).nq == 7


def test_dynamics_reader_needs_the_section(tmp_path):
    path = tmp_path / "v.yaml"
    path.write_text("name: x\n")
    with pytest.raises(ValueError, match=r"v\.yaml: dynamics: missing"):
        DynamicsParameters.from_yaml(path)
