#!/bin/sh
# PID 1 of a user-mode Linux guest that runs the SocketCAN tests of the can/canopen components on a real
# (virtual) CAN interface, since the host kernel has no CAN. Boot it with
#   tests/uml/boot.sh 512M $ROOT/tests/cpp/can/uml_can_tests.sh UVMS_ROOT=$ROOT UVMS_TEST_BIN_DIR=$BUILD/tests
# (tests/python/test_hil_drives_socketcan.py does). Runs the SocketCan / PythonDrives-over-SocketCAN tests
# on vcan0 and prints "UML-CAN-TESTS rc=N".
UML_VERDICT=UML-CAN-TESTS
. "$UVMS_ROOT/tests/uml/guest_can.sh"
export UVMS_TEST_VCAN=vcan0
rc=0
"$UVMS_TEST_BIN_DIR/test_can" --gtest_filter='SocketCan.*' || rc=1
"$UVMS_TEST_BIN_DIR/test_canopen" --gtest_filter='PythonDrives.*SocketCan*' || rc=1
finish $rc
