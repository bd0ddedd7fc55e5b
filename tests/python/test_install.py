"""`cmake --install` of the daemon component (issue 5): uvmsd, the systemd unit naming the prefix given at
install time, the configuration in etc/uvms that validates with the installed binary, and the examples."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("UVMS_BUILD_DIR", ROOT / "build" / "skbuild"))


def test_cmake_install_puts_daemon_unit_and_configs_in_place(tmp_path):
    prefix = "/opt/uvms-test"
    dest = tmp_path / "root"
    subprocess.run(
        ["cmake", "--install", str(BUILD), "--component", "daemon", "--prefix", prefix],
        env={**os.environ, "DESTDIR": str(dest)},
        check=True,
        capture_output=True,
    )
    top = dest / prefix.lstrip("/")
    uvmsd = top / "bin" / "uvmsd"
    assert os.access(uvmsd, os.X_OK), f"{uvmsd} not installed"
    unit = (top / "lib" / "systemd" / "system" / "uvmsd.service").read_text()
    assert f"ExecStart={prefix}/bin/uvmsd --config {prefix}/etc/uvms/uvmsd.yaml" in unit
    assert f"ExecStartPre={prefix}/bin/uvmsd --check-config {prefix}/etc/uvms/uvmsd.yaml" in unit
    for f in ("uvmsd.yaml", "mission_single.yaml", "vehicle_single.yaml", "arm7.urdf"):
        assert (top / "etc" / "uvms" / f).is_file(), f"etc/uvms/{f} not installed"
    examples = top / "share" / "uvms" / "examples"
    for f in ("uvmsd_single.yaml", "uvmsd_hil.yaml", "mission_single.yaml", "vehicle_single.yaml"):
        assert (examples / f).is_file(), f"examples/{f} not installed"
    # The installed set is self-contained: the installed binary validates the installed configuration.
    for cfg in (
        top / "etc" / "uvms" / "uvmsd.yaml",
        examples / "uvmsd_hil.yaml",
        examples / "uvmsd_dual.yaml",
        examples / "uvmsd_dual_hil.yaml",
    ):
        r = subprocess.run([str(uvmsd), "--check-config", str(cfg)], capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr
        assert "OK" in r.stdout + r.stderr
