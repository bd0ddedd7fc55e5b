#!/bin/sh
# PID 1 of the user-mode Linux guest that runs the SocketCAN variant of the HIL suite (run_all.sh boots
# it). The host root is mounted read-only through hostfs; UVMS_* variables come from the kernel command
# line (suite arguments with '+' for spaces, the kernel command line has no quoting). Real SocketCAN: the vcan module is loaded here and vcan0 created; LCM multicast stays on the
# guest's loopback (the guest has no other network device).
export PATH=/usr/sbin:/usr/bin:/sbin:/bin
export HOME=/tmp PYTHONDONTWRITEBYTECODE=1 PYTHONPATH="$UVMS_PYTHONPATH"
mount -t proc proc /proc 2>/dev/null
mount -t sysfs sys /sys 2>/dev/null
mount -t tmpfs tmp /tmp 2>/dev/null
mount -t tmpfs shm /dev/shm 2>/dev/null
finish() {
  echo "UML-HIL-DONE rc=$1"
  sync
  poweroff -f
}
cd "$UVMS_ROOT" || finish 90
PY="$UVMS_ROOT/.venv/bin/python"
M="/usr/lib/uml/modules/$(uname -r)/kernel"
# insmod through finit_module(2) (kmod is not needed on the host)
"$PY" "$UVMS_ROOT/tests/hil/insmod.py" "$M/net/can/can.ko" "$M/net/can/can-raw.ko" \
  "$M/drivers/net/can/dev/can-dev.ko" "$M/drivers/net/can/vcan.ko" || finish 91
ip link add dev vcan0 type vcan || finish 92
ip link set vcan0 txqueuelen 1000 up || finish 93
ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo || finish 94
mkdir -p /tmp/out
if [ -n "$UVMS_OUT" ]; then mount -t hostfs none /tmp/out -o "$UVMS_OUT" || echo "uml: cannot mount $UVMS_OUT"; fi
"$PY" "$UVMS_ROOT/tests/hil/hil_suite.py" --backend socketcan --uvmsd "$UVMS_UVMSD" --out /tmp/out $(printf '%s' "$UVMS_SUITE_ARGS" | tr '+' ' ')
finish $?
