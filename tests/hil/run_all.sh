#!/usr/bin/env bash
# Hardware-in-the-loop suite: the same uvmsd binary and the same simulator (uvms.hil: CANopen drives,
# vehicle dynamics, lockstep clock) on both CAN backends:
#   1. userspace bus (python-can udp_multicast compatible, udpmc:) in a private network namespace;
#   2. real SocketCAN on vcan0 inside user-mode Linux (the host kernel has no CAN).
# Prints one "HIL PASS|FAIL <backend> <test> ..." line per test and exits non-zero on any failure or
# missing result. Options: --only udpmc|socketcan, and anything after -- goes to hil_suite.py.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
BUILD="${UVMS_BUILD_DIR:-$ROOT/build/skbuild}"
PY="$ROOT/.venv/bin/python"
UVMSD="${UVMSD:-$BUILD/cpp/apps/uvmsd}"
OUT="$ROOT/out/hil"
ONLY=""
while [ $# -gt 0 ]; do
  case "$1" in
    --only) ONLY="$2"; shift 2 ;;
    --) shift; break ;;
    *) echo "run_all.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
SUITE_ARGS="$*"
fail=0
say() { printf '%s\n' "$*"; }

if [ ! -x "$UVMSD" ]; then say "HIL FAIL setup uvmsd not built at $UVMSD"; exit 1; fi
if [ ! -x "$PY" ]; then say "HIL FAIL setup no venv at $ROOT/.venv"; exit 1; fi
mkdir -p "$OUT"

check() {  # backend logfile
  local b="$1" log="$2" summary
  summary="$(grep -a "^HIL SUITE $b " "$log" | tail -1)"
  if [ -z "$summary" ]; then
    say "HIL FAIL $b suite produced no summary line (see $log)"; fail=1
  elif ! printf '%s' "$summary" | grep -q " failed=0"; then
    say "HIL FAIL $b $summary"; fail=1
  fi
}

if [ -z "$ONLY" ] || [ "$ONLY" = udpmc ]; then
  say "HIL --- userspace CAN bus (udpmc) + LCM udpm in a private network namespace"
  mkdir -p "$OUT/udpmc"
  unshare -n sh -c 'ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec "$@"' \
    sh "$PY" tests/hil/hil_suite.py --backend udpmc --uvmsd "$UVMSD" --out "$OUT/udpmc" $SUITE_ARGS \
    2>"$OUT/udpmc.stderr" | tee "$OUT/udpmc.log"
  check udpmc "$OUT/udpmc.log"
fi

if [ -z "$ONLY" ] || [ "$ONLY" = socketcan ]; then
  say "HIL --- SocketCAN vcan0 inside user-mode Linux"
  if ! command -v linux.uml >/dev/null; then
    say "HIL FAIL socketcan linux.uml not installed (Debian package user-mode-linux)"; fail=1
  else
    mkdir -p "$OUT/socketcan"
    # linux.uml exits 0 whatever happens inside: the result lines are the verdict.
    timeout 1500 linux.uml mem=1024M root=/dev/root rootfstype=hostfs rootflags=/ ro \
      init="$ROOT/tests/hil/uml_init.sh" con=null con0=fd:0,fd:1 \
      UVMS_ROOT="$ROOT" UVMS_UVMSD="$UVMSD" UVMS_OUT="$OUT/socketcan" UVMS_SUITE_ARGS="$SUITE_ARGS" \
      </dev/null 2>&1 | tr -d '\r' | grep -a -E '^(HIL |UML-HIL-DONE|uvmsd: warning|Traceback|  File|[A-Za-z]*Error)' \
      | tee "$OUT/socketcan.log"
    check socketcan "$OUT/socketcan.log"
  fi
fi

if [ $fail -eq 0 ]; then say "HIL ALL PASSED"; else say "HIL FAILED"; fi
exit $fail
