"""uvms-linkd: the inter-vehicle link between cooperating daemons, emulated.

Every vehicle's uvmsd publishes its cooperative exchange (``COOP_<object>_*``: the compact packets over
a slow link, README "Cooperation over a real link") on its own LCM network, ``cooperation.link.url``
in its configuration: the network of its modem. This bridge listens on every vehicle's network and
delivers each message to the other vehicles' networks through the one link model of uvms
(``uvms._core.coop.LinkModel``, ``cpp/include/uvms/coop/link_model.hpp``: rate, bit rate and air time,
latency, jitter, independent or bursty loss, TDMA slots, deterministic under the seed), the same model
the simulator uses between its agents. It forwards bytes: the receiving daemons verify the tags.

Time:
  lockstep   (hardware in the loop) the simulator's ticks (lockstep_t on the clock channel of
             ``--clock-url``). A message heard after tick t-dt was sent in the cycle of t-dt; at tick t
             the bridge publishes everything that arrives by t+dt, then acknowledges t (agent id -2) on
             the ack channel. The simulator waits for that acknowledgement before its next tick, and
             the daemons read their link network before their tick, so each message is in the cycle
             that the model gives it, whatever the machine's speed.
  monotonic  the bench: this computer's clock, slot k = t / cycle.

A message the bridge published itself comes back on that network (multicast loopback): it is
recognised by its bytes and not forwarded again. At exit (SIGINT, SIGTERM or the end of the
simulator) it writes its counters as JSON to ``--summary`` when given.
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import heapq
import json
import os
import select
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

LINKD_AGENT_ID = -2  # the bridge's id in lockstep acknowledgements


@dataclass(order=True)
class _Pending:
    arrival: float
    order: int
    receiver: int = field(compare=False)
    channel: str = field(compare=False)
    data: bytes = field(compare=False)


class LinkBridge:
    """The bridge between the LCM networks `urls` (one per agent, in the team's id order) for the
    exchange of `obj` through the link model of `params` at control period `cycle_s`."""

    def __init__(self, params, ids: list[int], urls: list[str], obj: str, cycle_s: float):
        import lcm

        from ._core import coop as _coop

        if len(ids) != len(urls) or len(ids) < 2:
            raise ValueError("uvms-linkd: one --agent ID=URL per vehicle, at least two")
        shared = [u for u in urls if not u.startswith("memq://")]  # memq: one network per LCM instance
        if len(set(ids)) != len(ids) or len(set(shared)) != len(shared):
            raise ValueError(f"uvms-linkd: agent ids {ids} and their URLs must be distinct")
        order = sorted(range(len(ids)), key=lambda i: ids[i])  # the daemons' TDMA order: by id
        self.ids = [ids[i] for i in order]
        self.urls = [urls[i] for i in order]
        self.cycle_s = float(cycle_s)
        self.model = _coop.LinkModel(params, len(self.ids), self.cycle_s)
        self.params = params
        self.lcms = [lcm.LCM(u) for u in self.urls]
        self.prefix = f"COOP_{obj}_"
        self._heard: list[tuple[int, str, bytes]] = []
        self._pending: list[_Pending] = []
        self._order = 0
        # Digests of what we published per network, to drop them when they come back (multicast loopback).
        self._own: list[collections.Counter] = [collections.Counter() for _ in self.ids]
        # lockstep: the daemons number their slots on the bridge's time base (the simulator's clock)
        self.slot_from_packets = False
        self.counters = {"heard": 0, "forwarded": 0, "lost": 0, "rejected": 0, "bytes": 0}
        self.rejections: collections.Counter = collections.Counter()
        for i, lc in enumerate(self.lcms):
            lc.subscribe(self.prefix + ".*", lambda ch, data, i=i: self._on_message(i, ch, data))

    def _on_message(self, index: int, channel: str, data: bytes) -> None:
        digest = hashlib.blake2b(channel.encode() + b"\0" + data, digest_size=16).digest()
        own = self._own[index]
        if own[digest] > 0:
            own[digest] -= 1
            if own[digest] == 0:
                del own[digest]
            return
        self._heard.append((index, channel, bytes(data)))

    def drain(self) -> None:
        """Read every network until nothing is waiting."""
        for lc in self.lcms:
            while lc.handle_timeout(0) > 0:
                pass

    def fds(self) -> list[int]:
        return [lc.fileno() for lc in self.lcms]

    def sent_at(self, channel: str, data: bytes, t_heard: float) -> float:
        """When a message was sent: a compact packet's slot (its header; the slot nearest the one of
        t_heard), else t_heard. LCM's receive thread may hand a message over a cycle late: the slot keeps
        the model's timing (TDMA, rate windows, arrival) that of the sender's cycle."""
        if not (self.slot_from_packets and channel.endswith("_PKT")):
            return t_heard
        from ._core import coop as _coop

        _, slot = _coop.compact_header(data, int(round(t_heard / self.cycle_s)))
        return t_heard if slot < 0 else slot * self.cycle_s

    def transmit_heard(self, t_heard: float) -> None:
        """Put everything heard since the last call on the link, as sent when sent_at says."""
        for index, channel, data in self._heard:
            self.counters["heard"] += 1
            out = self.model.transmit(index, len(data), self.sent_at(channel, data, t_heard))
            if not out:
                self.counters["rejected"] += 1
                self.rejections[self.model.last_verdict] += 1
                continue
            for receiver, arrival in out:
                if arrival is None:
                    self.counters["lost"] += 1
                    continue
                self._order += 1
                heapq.heappush(self._pending, _Pending(arrival, self._order, receiver, channel, data))
        self._heard.clear()

    def deliver_until(self, t: float) -> int:
        """Publish every message that has arrived by t on its receiver's network."""
        n = 0
        while self._pending and self._pending[0].arrival <= t + 1e-9:
            p = heapq.heappop(self._pending)
            digest = hashlib.blake2b(p.channel.encode() + b"\0" + p.data, digest_size=16).digest()
            self._own[p.receiver][digest] += 1
            self.lcms[p.receiver].publish(p.channel, p.data)
            self.counters["forwarded"] += 1
            self.counters["bytes"] += len(p.data)
            n += 1
        return n

    def summary(self) -> dict:
        return {
            "link": self.params.as_dict(),
            "agents": dict(zip(self.ids, self.urls)),
            **self.counters,
            "rejections": dict(self.rejections),
            "model": self.model.counters,
        }


def run_lockstep(bridge: LinkBridge, clock_url: str, clock_ch: str, ack_ch: str, stop) -> None:
    import lcm
    from uvms_msgs import lockstep_t

    clk = lcm.LCM(clock_url)
    ticks: list = []

    def on_tick(channel, data):
        try:
            ticks.append(lockstep_t.decode(data))  # the signed trailer after the message is not read
        except Exception:  # noqa: BLE001 - a foreign message on the clock channel is not a tick
            pass

    clk.subscribe(clock_ch, on_tick)
    bridge.slot_from_packets = True
    last_t = 0.0
    print("uvms-linkd: ready", flush=True)
    fds = [clk.fileno()] + bridge.fds()
    while not stop():
        ready, _, _ = select.select(fds, [], [], 0.2)
        if not ready:
            continue
        bridge.drain()  # what the daemons sent before acknowledging the previous tick
        while clk.handle_timeout(0) > 0:
            pass
        for m in ticks:
            if m.t < last_t:
                continue
            bridge.drain()
            bridge.transmit_heard(last_t)  # sent in the cycle of the previous tick
            bridge.deliver_until(m.t + bridge.cycle_s)
            last_t = m.t
            ack = lockstep_t()
            ack.seq = m.seq
            ack.agent_id = LINKD_AGENT_ID
            ack.t = m.t
            ack.utime = m.utime
            clk.publish(ack_ch, ack.encode())
        ticks.clear()


def run_monotonic(bridge: LinkBridge, stop) -> None:
    t0 = time.monotonic()
    print("uvms-linkd: ready", flush=True)
    fds = bridge.fds()
    while not stop():
        select.select(fds, [], [], bridge.cycle_s)
        t = time.monotonic() - t0
        bridge.drain()
        bridge.transmit_heard(t)
        bridge.deliver_until(t)


def _agent(text: str) -> tuple[int, str]:
    ident, sep, url = text.partition("=")
    if not sep or not ident.strip().isdigit() or "://" not in url:
        raise argparse.ArgumentTypeError(f"--agent: expected ID=LCM_URL, got '{text}'")
    return int(ident), url


def main(argv: list[str] | None = None) -> int:
    from ._core import coop as _coop

    ap = argparse.ArgumentParser(
        prog="uvms-linkd",
        description="Bridge the cooperative exchange of several vehicles' LCM networks through the link "
        "model (README 'Cooperation over a real link'; cpp/include/uvms/coop/link_model.hpp).",
    )
    ap.add_argument(
        "--agent",
        type=_agent,
        action="append",
        required=True,
        metavar="ID=URL",
        help="a vehicle's agent id and the LCM URL of its link network (cooperation.link.url)",
    )
    ap.add_argument("--object", default="OBJ", help="the cooperation's object (channels COOP_<object>_*)")
    ap.add_argument(
        "--link",
        default="acoustic",
        choices=list(_coop.link_profile_names()),
        help="the link profile (the daemons' cooperation.link.profile)",
    )
    ap.add_argument("--latency", type=float, default=-1.0, help="override the latency [s]")
    ap.add_argument("--loss", type=float, default=-1.0, help="override the loss probability [0, 1)")
    ap.add_argument("--bitrate", type=float, default=-1.0, help="override the bit rate [bit/s]")
    ap.add_argument("--seed", type=int, default=-1, help="override the loss / jitter seed")
    ap.add_argument(
        "--policy",
        default="weighted",
        choices=["mean", "weighted", "projected"],
        help="the cooperation's policy (sizes the TDMA slots when --latency lengthens them)",
    )
    ap.add_argument("--rate-hz", type=float, default=100.0, help="the daemons' control rate (loop.rate_hz)")
    ap.add_argument(
        "--clock",
        choices=["lockstep", "monotonic"],
        default="monotonic",
        help="lockstep: the simulator's ticks (hardware in the loop); monotonic: this clock",
    )
    ap.add_argument("--clock-url", default="", help="lockstep: the LCM URL of the simulator's clock")
    ap.add_argument("--clock-channel", default="UVMS_CLOCK")
    ap.add_argument("--ack-channel", default="UVMS_CLOCK_ACK")
    ap.add_argument("--summary", default="", help="write the counters as JSON here at exit")
    a = ap.parse_args(argv)
    if not a.rate_hz > 0:
        ap.error("--rate-hz must be > 0")
    if a.clock == "lockstep" and not a.clock_url:
        ap.error("--clock lockstep needs --clock-url")
    try:
        params = _coop.apply_link_overrides(
            _coop.link_profile(a.link), a.latency, a.loss, a.bitrate, a.seed, a.policy
        )
        bridge = LinkBridge(
            params, [i for i, _ in a.agent], [u for _, u in a.agent], a.object, 1.0 / a.rate_hz
        )
    except ValueError as e:
        print(f"uvms-linkd: {e}", file=sys.stderr)
        return 2
    stopping = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stopping.append(1))
    try:
        if a.clock == "lockstep":
            run_lockstep(bridge, a.clock_url, a.clock_channel, a.ack_channel, lambda: bool(stopping))
        else:
            run_monotonic(bridge, lambda: bool(stopping))
    finally:
        if a.summary:
            tmp = Path(a.summary + ".tmp")
            tmp.write_text(json.dumps(bridge.summary(), indent=2) + "\n")
            os.replace(tmp, a.summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
