"""Real SocketCAN for the drivers: the host kernel has no CAN (socket(AF_CAN) fails), so this boots
user-mode Linux (Debian's linux.uml, vcan as a module), creates vcan0 and runs there the C++ SocketCAN
tests: the bus backend (test_can SocketCan.*) and the C++ CANopen master against uvms.hil.drives over
socketcan:vcan0 (test_canopen PythonDrives.*SocketCan*). See tests/cpp/can/uml_can_tests.sh."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("UVMS_BUILD_DIR", ROOT / "build" / "skbuild"))


def test_socketcan_tests_pass_inside_user_mode_linux():
    assert shutil.which("linux.uml"), "linux.uml missing: install Debian's user-mode-linux (./dev.sh does)"
    bins = BUILD / "tests"
    for b in ("test_can", "test_canopen"):
        assert (bins / b).is_file(), f"{bins / b} not built (./dev.sh build)"
    proc = subprocess.run(
        [
            str(ROOT / "tests" / "uml" / "boot.sh"),
            "512M",
            str(ROOT / "tests" / "cpp" / "can" / "uml_can_tests.sh"),
            f"UVMS_ROOT={ROOT}",
            f"UVMS_TEST_BIN_DIR={bins}",
        ],
        env={**os.environ, "UVMS_BUILD_DIR": str(BUILD)},
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        timeout=600,
    )
    out = proc.stdout.decode(errors="replace").replace("\r", "")
    verdict = [line for line in out.splitlines() if line.startswith("UML-CAN-TESTS rc=")]
    assert verdict, "the UML guest printed no verdict:\n" + out[-4000:]
    assert verdict[-1] == "UML-CAN-TESTS rc=0", out[-6000:]
    # Both tests really ran on vcan0 (not the "kernel has no CAN" branch).
    assert "[       OK ] SocketCan.RealInterfaceOrCleanFailure" in out.replace("\x1b[m", "").replace(
        "\x1b[0;32m", ""
    )
    assert "PythonDrives.CppMasterRunsThemOverSocketCanWhereTheKernelHasIt" in out
    assert "heartbeat loss detected" in out, "the SocketCAN scenario did not run to the heartbeat check"
