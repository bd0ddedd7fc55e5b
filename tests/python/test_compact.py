"""The compact exchange encoding for slow links (cpp/include/uvms/coop/compact.hpp) from Python: the tag
of uvms._core.coop.compact_sign equals an independent computation with the standard hmac module over the
documented input, the header fields sit at the documented bits, and the sizes add up to the documented
layout and to the LCM messages with their authentication trailer."""

from __future__ import annotations

import hashlib
import hmac
import random

import numpy as np
from uvms import auth
from uvms._core import coop


def python_tag(key: bytes, channel: str, slot: int, packet: bytes, n: int) -> bytes:
    ch = channel.encode()
    data = len(ch).to_bytes(2, "big") + ch + slot.to_bytes(4, "big") + packet[:-n]
    return hmac.new(key, data, hashlib.sha256).digest()[:n]


def test_tag_matches_python_hmac_of_the_documented_input():
    rng = random.Random(4)
    for i in range(40):
        n = rng.randrange(4, 17)
        policy = ("mean", "weighted", "projected")[i % 3]
        key = rng.randbytes(rng.choice([32, 48, 64, 100]))
        channel = rng.choice(["COOP_BAR_C", "COOP_PIPE_C", "X" * 60])
        sender = rng.randrange(256)
        xdot = np.array([rng.uniform(-1, 1) for _ in range(6)])
        slot = rng.randrange(10**6)
        packet = coop.compact_encode(policy, sender, i, slot, xdot=xdot, mu=0.5, scale=0.9, tag_bytes=n)
        assert packet[-n:] == bytes(n)
        signed = coop.compact_sign(key, sender, channel, packet, slot, tag_bytes=n)
        assert signed[:-n] == packet[:-n]
        assert signed[-n:] == python_tag(key, channel, slot, packet, n), f"case {i}"
        assert coop.compact_sign(key, sender, channel + "X", packet, slot, tag_bytes=n) != signed
        # The full slot is in the MAC: the same 16 bits one wrap later give another tag.
        assert coop.compact_sign(key, sender, channel, packet, slot + 65536, tag_bytes=n) != signed


def bits(data: bytes, start: int, count: int) -> int:
    value = int.from_bytes(data, "big")
    return (value >> (8 * len(data) - start - count)) & ((1 << count) - 1)


def test_header_and_first_field_sit_at_the_documented_bits():
    slot = 3 * 65536 + 1234
    p = coop.compact_encode("weighted", 200, 7, slot, xdot=np.array([1.0, -1.0, 0, 0, 0, 0]))
    assert bits(p, 0, 4) == 2  # version
    assert bits(p, 4, 2) == 1  # weighted
    assert bits(p, 6, 3) == 0b100  # proposal only
    assert bits(p, 9, 8) == 200
    assert bits(p, 17, 8) == 7
    assert bits(p, 25, 16) == 1234  # slot mod 2^16
    assert bits(p, 41, 1) == 0  # fade goal (the compact_encode default: holding)
    assert bits(p, 42, 14) == 0  # fade age
    assert bits(p, 56, 12) == 4095  # linear x at max
    assert bits(p, 68, 12) == 0  # linear y at min


def test_sizes_add_up():
    header, lin, ang, mu, scale, h = 41 + 1 + 14, 12, 12, 16, 12, 12
    mean = header + 3 * lin + 3 * ang + scale + 3
    assert coop.compact_size("mean") == (mean + 7) // 8 + 4 == 22
    assert coop.compact_size("weighted") == (mean + mu + 1 + 7) // 8 + 4 == 24
    assert coop.compact_size("projected") == (mean + mu + 1 + 21 * h + 1 + 7) // 8 + 4 == 56
    assert coop.compact_size("mean", tag_bytes=16) == 34
    for policy in ("mean", "weighted", "projected"):
        assert coop.lcm_exchange_size(policy, 16) == coop.encoded_size(
            policy
        ) + coop.scale_encoded_size() + 2 * auth.trailer_bytes(16)
        p = coop.compact_encode(policy, 1, 0, 0, xdot=np.zeros(6), position=np.zeros(3))
        assert len(p) == coop.compact_size(policy, position=True)
    rows = coop.exchange_link_budget()
    assert [(r["encoding"], r["policy"]) for r in rows][:2] == [("lcm", "mean"), ("lcm", "weighted")]
    assert rows[3]["bytes"] == 22 and rows[3]["air_s"][64] == 22 * 8 / 64
