"""`uvmsctl replay`: every event of a real log is published on its channel, bytes unchanged and in order
(into LCM's file:// provider, which keeps what it is given: over udpm a receiver that the machine's load
keeps from reading drops datagrams, which would make the test depend on the machine's speed; the demo's
HIL test replays into file:// too); the timing is the log's divided by --speed (checked on a scripted
clock, not on the machine's)."""

from __future__ import annotations

import subprocess
import sys

import lcm
import pytest
from logfixture import write_single_log
from uvms import replay


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return write_single_log(tmp_path_factory.mktemp("single"), duration="2")


def test_replay_delivers_every_message(log, tmp_path):
    want = [(ev.channel, bytes(ev.data)) for ev in lcm.EventLog(str(log))]
    copy = tmp_path / "replayed.lcm"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "uvms.cli",
            "replay",
            str(log),
            "--speed",
            "0",
            "--lcm-url",
            f"file://{copy}?mode=w",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    assert f"published {len(want)} messages" in p.stdout
    got = [(ev.channel, bytes(ev.data)) for ev in lcm.EventLog(str(copy))]
    assert len(got) == len(want) and got == want


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += s


@pytest.mark.parametrize("speed", [1.0, 4.0])
def test_replay_keeps_the_log_timing_scaled(log, speed):
    stamps = [ev.timestamp for ev in lcm.EventLog(str(log))]
    clock = FakeClock()
    sent: list[float] = []
    n = replay.replay(
        log, "memq://", speed, progress=lambda k, t: sent.append(clock.now), sleep=clock.sleep, clock=clock
    )
    assert n == len(stamps)
    expected = [(s - stamps[0]) * 1e-6 / speed for s in stamps]
    assert sent == pytest.approx(expected, abs=1e-9)


def test_replay_speed_zero_never_sleeps(log):
    clock = FakeClock()
    n = replay.replay(log, "memq://", 0.0, sleep=clock.sleep, clock=clock)
    assert n > 0 and clock.sleeps == []
    with pytest.raises(ValueError, match="speed"):
        replay.replay(log, "memq://", -1.0)
