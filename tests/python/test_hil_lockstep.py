"""The HIL runner in lockstep with the real uvmsd (userspace CAN bus + LCM udpm in a private network
namespace created for the test): runs are reproducible, time is the simulator's, and the daemon follows
the simulated hardware from start-up to RUN."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("UVMS_BUILD_DIR", ROOT / "build" / "skbuild"))
UVMSD = BUILD / "cpp" / "apps" / "uvmsd"

SCRIPT = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
from uvms.hil.runner import HilRunner
out = []
for run in range(2):
    r = HilRunner(backend="udpmc", uvmsd=sys.argv[2])
    r.start()
    modes = []
    n = int(round(2.5 / r.dt))
    for k in range(n):
        r.step()
        if not modes or modes[-1] != r.mode:
            modes.append(r.mode)
    out.append({"p": r.vehicle.p.tolist(), "q": r.joint_positions().tolist(), "t": r.t, "modes": modes,
                "cycles": r.status.cycles, "misses": r.status.deadline_misses, "lockstep": r.status.lockstep,
                "rejected": r.status.lcm_rejected, "n": n})
    r.stop()
print(json.dumps(out))
"""


def run_in_netns(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = f"{BUILD / 'msgs' / 'python'}:{ROOT / 'python'}:{env.get('PYTHONPATH', '')}"
    net = 'ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec "$@"'
    return subprocess.run(
        ["unshare", "-n", "sh", "-c", net, "sh", *args], capture_output=True, text=True, timeout=300, env=env
    )


def test_lockstep_runs_are_reproducible():
    assert UVMSD.exists(), f"uvmsd not built at {UVMSD}"
    p = run_in_netns(sys.executable, "-c", SCRIPT, str(ROOT / "python"), str(UVMSD))
    assert p.returncode == 0, p.stderr[-3000:]
    a, b = json.loads(p.stdout.strip().splitlines()[-1])
    assert a["modes"][0] == "INIT" and a["modes"][-1] == "RUN", a["modes"]
    assert a["t"] == b["t"] and abs(a["t"] - 2.5) < 1e-9
    assert a["lockstep"] and a["misses"] == 0 and a["rejected"] == 0
    # n + 1 cycles (t = 0 and one per tick); the status carries the loop statistics as of the start of
    # its cycle, so the last one counts the n before it.
    assert a["cycles"] == b["cycles"] == a["n"]
    # Bit-identical trajectories: the interleaving of CAN frames, LCM messages and cycles is fixed.
    assert a["p"] == b["p"]
    assert a["q"] == b["q"]
    assert a["modes"] == b["modes"]
    # The arm moved under the mission controller.
    q0 = [0.0, 0.9, 0.0, -1.2, 0.0, -1.2, 0.0]
    assert max(abs(x - y) for x, y in zip(a["q"], q0)) > 1e-3
