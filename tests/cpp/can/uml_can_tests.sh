#!/bin/sh
# PID 1 of a user-mode Linux guest that runs the SocketCAN tests of the can/canopen components on a real
# (virtual) CAN interface, since the host kernel has no CAN. Boot it with
#   tests/uml/boot.sh 512M $ROOT/tests/cpp/can/uml_can_tests.sh UVMS_ROOT=$ROOT UVMS_TEST_BIN_DIR=$BUILD/tests
# (tests/python/test_hil_drives_socketcan.py does). Loads can, can-raw, can-dev, vcan, creates vcan0,
# runs the SocketCan / PythonDrives-over-SocketCAN tests and prints "UML-CAN-TESTS rc=N" (linux.uml
# itself always exits 0, so that line is the verdict).
export PATH=/usr/sbin:/usr/bin:/sbin:/bin
export HOME=/tmp PYTHONDONTWRITEBYTECODE=1
mount -t proc proc /proc 2>/dev/null
mount -t sysfs sys /sys 2>/dev/null
mount -t tmpfs tmp /tmp 2>/dev/null
mount -t tmpfs shm /dev/shm 2>/dev/null
finish() {
  echo "UML-CAN-TESTS rc=$1"
  sync
  poweroff -f
}
cd "$UVMS_ROOT" || finish 90
PY="$UVMS_ROOT/.venv/bin/python"
M="/usr/lib/uml/modules/$(uname -r)/kernel"
"$PY" "$UVMS_ROOT/tests/hil/insmod.py" "$M/net/can/can.ko" "$M/net/can/can-raw.ko" \
  "$M/drivers/net/can/dev/can-dev.ko" "$M/drivers/net/can/vcan.ko" || finish 91
ip link add dev vcan0 type vcan || finish 92
ip link set vcan0 txqueuelen 1000 up || finish 93
ip link set lo up
export UVMS_TEST_VCAN=vcan0
rc=0
"$UVMS_TEST_BIN_DIR/test_can" --gtest_filter='SocketCan.*' || rc=1
"$UVMS_TEST_BIN_DIR/test_canopen" --gtest_filter='PythonDrives.*SocketCan*' || rc=1
finish $rc
