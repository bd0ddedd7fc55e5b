"""uvms-linkd in a hardware-in-the-loop run: the bridge between the cooperating daemons' link networks
(``uvms.linkd``) as a process on the fleet's lockstep clock, which waits for its acknowledgement of
every tick as for a daemon's."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
from pathlib import Path

from ..linkd import LINKD_AGENT_ID


def link_url(index: int) -> str:
    """The LCM network of vehicle `index`'s modem in a HIL run (multicast inside the run's private
    network namespace, a group of its own per vehicle)."""
    return f"udpm://239.255.77.{10 + index}:7668?ttl=0"


class LinkBridgeProcess:
    """uvms-linkd between `agents` ({agent id: link URL}) for the exchange of `obj`, driven by the
    lockstep clock on `clock_url`; its counters go to out_dir/linkd.json at stop."""

    agent_id = LINKD_AGENT_ID

    def __init__(self, params, agents: dict[int, str], obj: str, rate_hz: float, out_dir, policy: str):
        self.params = params
        self.agents = dict(agents)
        self.obj = obj
        self.rate_hz = float(rate_hz)
        self.out = Path(out_dir)
        self.policy = policy
        self.proc: subprocess.Popen | None = None
        self.acked = -1
        self.running = False
        self.summary_path = self.out / "linkd.json"

    def launch(self, clock_url: str, clock_ch: str, ack_ch: str, timeout_s: float = 30.0) -> None:
        p = self.params
        cmd = [sys.executable, "-m", "uvms.linkd", "--object", self.obj, "--link", p.profile]
        cmd += ["--policy", self.policy, "--rate-hz", repr(self.rate_hz)]
        # The parameters after the overrides, as the daemons have them in their configuration.
        cmd += ["--latency", repr(p.latency_s), "--loss", repr(p.loss), "--bitrate", repr(p.bitrate_bps)]
        cmd += ["--seed", str(p.seed), "--clock", "lockstep", "--clock-url", clock_url]
        cmd += ["--clock-channel", clock_ch, "--ack-channel", ack_ch, "--summary", str(self.summary_path)]
        for i, url in self.agents.items():
            cmd += ["--agent", f"{i}={url}"]
        self.out.mkdir(parents=True, exist_ok=True)
        self._stderr = open(self.out / "linkd.stderr", "w")
        self.proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=self._stderr, text=True, env=os.environ.copy()
        )
        # "uvms-linkd: ready" once subscribed; a bridge that exits or hangs is an error, not a wait forever
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout_s)
        line = self.proc.stdout.readline() if ready else ""
        if "ready" not in line:
            self.proc.kill()
            raise RuntimeError(
                f"uvms-linkd did not start within {timeout_s:g} s (see {self.out / 'linkd.stderr'})"
            )
        self.running = True

    def on_ack(self, m) -> None:
        if m.agent_id == self.agent_id:
            self.acked = max(self.acked, m.seq)

    def check_alive(self, when: str) -> None:
        if self.proc is not None and self.proc.poll() is not None:
            raise RuntimeError(f"uvms-linkd exited with {self.proc.returncode} {when}")

    def stop(self) -> dict:
        """Stop the bridge; its counters (linkd.json)."""
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.send_signal(signal.SIGTERM)
                try:
                    self.proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
            self.proc = None
            self._stderr.close()
        self.running = False
        try:
            return json.loads(self.summary_path.read_text())
        except (OSError, ValueError):
            return {}
