#!/usr/bin/env bash
# Boots Debian's user-mode Linux (linux.uml) with the host root mounted read-only through hostfs, the
# guest console on stdin/stdout, and INIT as PID 1; KEY=VALUE arguments reach INIT as environment
# variables (the kernel command line). The tests use it for real SocketCAN (vcan), which the host
# kernel lacks (platform notes). linux.uml exits 0 whatever happens inside: callers print and grep a
# verdict line.
#
#   tests/uml/boot.sh MEM INIT [KEY=VALUE ...]      e.g. tests/uml/boot.sh 512M /path/init.sh A=1
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BUILD="${UVMS_BUILD_DIR:-$ROOT/build/skbuild}"
[ $# -ge 2 ] || { echo "usage: tests/uml/boot.sh MEM INIT [KEY=VALUE ...]" >&2; exit 2; }
MEM="$1" INIT="$2"
shift 2
command -v linux.uml >/dev/null || { echo "uml: linux.uml not installed (Debian package user-mode-linux)" >&2; exit 1; }
# On hosts with AMX, linux.uml 6.1 cannot restore guest FPU state without this shim (see its source).
SHIM="$BUILD/tests/uml/uml_xstate_shim.so"
[ -f "$SHIM" ] || { echo "uml: $SHIM not built (./dev.sh build)" >&2; exit 1; }
exec env LD_PRELOAD="$SHIM" linux.uml "mem=$MEM" root=/dev/root rootfstype=hostfs rootflags=/ ro \
  "init=$INIT" con=null con0=fd:0,fd:1 "$@"
