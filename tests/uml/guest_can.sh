# Common start of a user-mode Linux guest's PID 1 (sourced by tests/hil/uml_init.sh and
# tests/cpp/can/uml_can_tests.sh after they set UML_VERDICT, the label of their verdict line): mounts
# the pseudo file systems, loads can, can-raw, can-dev and vcan (finit_module(2) through insmod.py, kmod
# is not needed on the host), creates vcan0 (and vcan1, vcan2 for the fleet) and a loopback with a
# multicast route (LCM udpm stays on the guest's loopback: the guest has no other network device). Defines finish RC, which prints
# "$UML_VERDICT rc=RC" and powers off (linux.uml exits 0 whatever happens inside: that line is the
# verdict). Variables from the kernel command line: UVMS_ROOT. Scratch space: /run (HOME, TMPDIR).
export PATH=/usr/sbin:/usr/bin:/sbin:/bin
mount -t proc proc /proc 2>/dev/null
mount -t sysfs sys /sys 2>/dev/null
# Writable scratch on /run, not /tmp: the project (a CI clone, say) may itself live under the host's
# /tmp, which a tmpfs there would hide.
mount -t tmpfs scratch /run 2>/dev/null
mkdir -p /run/tmp
export HOME=/run TMPDIR=/run/tmp PYTHONDONTWRITEBYTECODE=1
mount -t tmpfs shm /dev/shm 2>/dev/null
finish() {
  echo "$UML_VERDICT rc=$1"
  sync
  poweroff -f
}
cd "$UVMS_ROOT" || finish 90
PY="$UVMS_ROOT/.venv/bin/python"
M="/usr/lib/uml/modules/$(uname -r)/kernel"
"$PY" "$UVMS_ROOT/tests/uml/insmod.py" "$M/net/can/can.ko" "$M/net/can/can-raw.ko" \
  "$M/drivers/net/can/dev/can-dev.ko" "$M/drivers/net/can/vcan.ko" || finish 91
# vcan0 for every single-vehicle test; vcan1.. for the vehicles of the cooperative fleet (one bus each).
for i in 0 1 2; do
  ip link add dev "vcan$i" type vcan || finish 92
  ip link set "vcan$i" txqueuelen 1000 up || finish 93
done
ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo || finish 94
