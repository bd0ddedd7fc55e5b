"""uvms-linkd's bridge (uvms.linkd.LinkBridge) between two real LCM networks (memq://, one per vehicle):
every message crosses the link model with the model's timing and losses, its own deliveries are not
forwarded again, and the timing of a compact packet is its slot's, however late LCM hands it over.
Two daemons through the process on a lockstep clock: the HIL tests ``fleet_coop_tether`` and
``fleet_coop_acoustic``."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from uvms._core import coop as _coop
from uvms.linkd import LinkBridge

CYCLE = 0.02


def packet(agent_id: int, slot: int) -> bytes:
    return _coop.compact_encode("weighted", agent_id, slot % 256, slot, xdot=[0.1, 0, 0, 0, 0, 0], mu=1.0)


def bridge(profile: str) -> tuple[LinkBridge, list[list[tuple[str, bytes]]]]:
    b = LinkBridge(_coop.link_profile(profile), [2, 1], ["memq://", "memq://"], "BAR", CYCLE)
    got: list[list[tuple[str, bytes]]] = [[], []]
    for i, lc in enumerate(b.lcms):  # what a daemon on each network hears
        lc.subscribe("COOP_BAR_.*", lambda ch, data, i=i: got[i].append((ch, data)))
    return b, got


def test_agents_are_ordered_by_id_as_the_daemons_order_their_tdma_round():
    b, _ = bridge("ideal")
    assert b.ids == [1, 2]


def test_tether_delivers_after_its_latency_to_the_other_network_only():
    b, got = bridge("tether")
    b.slot_from_packets = True
    p = packet(1, 10)
    b.lcms[0].publish("COOP_BAR_PKT", p)  # agent 1 sends in the cycle of slot 10 (t = 0.2 s)
    b.drain()
    got[0].clear()  # agent 1's own message on its network: not the bridge's business
    b.transmit_heard(0.24)  # heard two cycles late: its slot still says when it was sent
    assert b.deliver_until(0.2 + 0.005) == 0  # 10 ms latency: not yet
    assert b.deliver_until(0.2 + 0.0105) == 1
    b.drain()
    assert got[1] == [("COOP_BAR_PKT", p)]
    assert got[0] == []
    assert b.counters["forwarded"] == 1 and b.counters["rejected"] == 0
    # Our delivery comes back on agent 2's network: recognised, not sent to agent 1 again.
    b.transmit_heard(0.26)
    assert b.counters["heard"] == 1
    assert b.deliver_until(10.0) == 0


def test_tdma_slot_discipline_and_seeded_losses_are_the_models():
    b, _ = bridge("acoustic")
    b.slot_from_packets = True
    # Agent 1 (index 0) owns the even 1-s channel slots, agent 2 the odd ones (50 cycles each at 50 Hz).
    b.lcms[1].publish("COOP_BAR_PKT", packet(2, 0))  # agent 2 in agent 1's slot
    b.drain()
    b.transmit_heard(0.0)
    assert b.rejections == {"not_own_slot": 1}
    sent = 0
    for k in range(40):  # agent 1, first cycle of each of its slots
        b.lcms[0].publish("COOP_BAR_PKT", packet(1, 100 * k))
        b.drain()
        b.transmit_heard(2.0 * k)
        sent += 1
    b.deliver_until(100.0)
    c = b.summary()
    assert c["model"]["sent"] == sent
    assert c["lost"] + c["forwarded"] == sent
    assert 0 < c["lost"] < sent  # 20 % in bursts of 2: some, not all, lost
    # The same seed gives the same losses.
    b2, _ = bridge("acoustic")
    b2.slot_from_packets = True
    for k in range(40):
        b2.lcms[0].publish("COOP_BAR_PKT", packet(1, 100 * k))
        b2.drain()
        b2.transmit_heard(2.0 * k)
    b2.deliver_until(100.0)
    assert b2.summary()["lost"] == c["lost"]


def test_process_refuses_bad_arguments_with_a_clear_message():
    cmd = [sys.executable, "-m", "uvms.linkd", "--agent", "1=memq://", "--link", "tether"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "at least two" in r.stderr
    r = subprocess.run(cmd + ["--agent", "2=nowhere"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "ID=LCM_URL" in r.stderr
    r = subprocess.run(
        cmd + ["--agent", "2=udpm://239.255.77.11:7668?ttl=0", "--clock", "lockstep"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "--clock-url" in r.stderr


@pytest.mark.parametrize("profile", ["tether", "acoustic"])
def test_summary_names_the_link(tmp_path, profile):
    b, _ = bridge(profile)
    s = b.summary()
    assert s["link"]["profile"] == profile
    assert s["agents"] == {1: "memq://", 2: "memq://"}
    json.dumps(s)  # what --summary writes
