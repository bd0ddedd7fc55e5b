#!/bin/sh
# PID 1 of the user-mode Linux guest that runs the SocketCAN variant of the HIL suite (run_all.sh boots
# it through tests/uml/boot.sh). The host root is mounted read-only through hostfs; UVMS_* variables come
# from the kernel command line (suite arguments with '+' for spaces, the kernel command line has no
# quoting). Real SocketCAN on vcan0, set up by tests/uml/guest_can.sh.
UML_VERDICT=UML-HIL-DONE
. "$UVMS_ROOT/tests/uml/guest_can.sh"
export PYTHONPATH="$UVMS_PYTHONPATH"
mkdir -p /run/out
if [ -n "$UVMS_OUT" ]; then mount -t hostfs none /run/out -o "$UVMS_OUT" || echo "uml: cannot mount $UVMS_OUT"; fi
"$PY" "$UVMS_ROOT/tests/hil/hil_suite.py" --backend socketcan --uvmsd "$UVMS_UVMSD" --out /run/out $(printf '%s' "$UVMS_SUITE_ARGS" | tr '+' ' ')
finish $?
