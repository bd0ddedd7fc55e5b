"""The link model through the Python binding (uvms.coop.LinkModel; config/README.md, "Inter-vehicle
link"): profiles, validation, arrivals, losses, determinism and the exchange schedule a bridge uses."""

from __future__ import annotations

import math

import pytest
from uvms import coop


def test_profiles_and_params():
    assert coop.link_profile_names() == ["ideal", "tether", "optical", "acoustic", "acoustic-slow"]
    ac = coop.link_profile("acoustic")
    assert (ac.profile, ac.rate_hz, ac.tdma, ac.bitrate_bps, ac.latency_s, ac.loss, ac.burst) == (
        "acoustic",
        1.0,
        True,
        460.0,
        0.5,
        0.2,
        2.0,
    )
    assert "profile='acoustic'" in repr(ac)
    with pytest.raises(ValueError, match="one of: ideal, tether, optical, acoustic, acoustic-slow"):
        coop.link_profile("sonar")
    p = coop.LinkParams()
    assert p.profile == "ideal" and p.rate_hz == 0.0 and p.seed == 1
    p.loss = 1.0
    with pytest.raises(ValueError, match=r"^here: loss: must be in \[0, 1\) \(got 1\)$"):
        p.validate("here")
    with pytest.raises(ValueError):
        coop.LinkModel(p, 2)
    assert coop.air_time(coop.link_profile("acoustic-slow"), 26) == pytest.approx(3.25)


def test_transmit_arrivals_losses_and_counters():
    p = coop.LinkParams()
    p.bitrate_bps = 1000.0
    p.latency_s = 0.5
    m = coop.LinkModel(p, 3)
    out = m.transmit(0, 100, 1.0)  # 0.8 s of air time
    assert m.last_verdict == "sent"
    assert [r for r, _ in out] == [1, 2]
    assert all(a == pytest.approx(2.3) for _, a in out)
    assert m.transmit(0, 10, 1.5) == [] and m.last_verdict == "busy"  # half duplex
    c = m.counters
    assert (c["sent"], c["bytes"], c["copies"], c["rejected_busy"]) == (1, 100, 2, 1)
    assert c["air_time_s"] == pytest.approx(0.8)

    def run(seed: int) -> list:
        q = coop.LinkParams()
        q.loss, q.burst, q.seed = 0.3, 2.0, seed
        lm = coop.LinkModel(q, 2)
        return [lm.transmit(k % 2, 8, 0.01 * (k // 2))[0][1] for k in range(2000)]

    a, b = run(4), run(4)
    assert a == b
    assert a != run(5)
    lost = sum(x is None for x in a)
    assert abs(lost - 600) < 5 * math.sqrt(2000 * 0.3 * 0.7 * 3)  # correlated losses: wider than binomial


def test_schedule_agrees_with_the_model():
    p = coop.link_profile("acoustic")
    m = coop.LinkModel(p, 2, 0.01)
    s = [coop.schedule_for(p, i, 2, 0.01) for i in range(2)]
    assert m.schedule(1).index == 1 and s[1].period_s == 1.0
    with pytest.raises(IndexError):
        m.schedule(2)
    for k in range(0, 450):
        for i in range(2):
            accepted = m.transmit(i, 20, s[i].slot_start(k)) != []
            assert accepted == s[i].due(k), (i, k, m.last_verdict)
    assert s[0].next_due(1) == 200 and s[1].next_due(0) == 100 and s[1].window_end(150) == 2.0
    assert s[1].slot_at(1.0 - 1e-9) == 100
    with pytest.raises(ValueError):
        coop.schedule_for(p, 2, 2, 0.01)
