"""uvms.hil.drives on python-can's in-process `virtual` bus: object dictionary, NMT and heartbeat, PDO
mapping by SDO (and its CiA 301 rules), CiA 402 state machine, CSV motion with first-order dynamics,
EMCY faults and reset, fault-injection hooks; plus interoperation with canopen's own SDO client/NMT."""

from __future__ import annotations

import itertools
import math
import struct
import threading
import time

import can
import canopen
import pytest
from uvms.hil import drives as hd

_chan = itertools.count()


class RawMaster:
    """Deterministic test master: raw frames on a virtual bus, the drives processed in this thread."""

    def __init__(self, ds: hd.DriveSet, channel: str):
        self.ds = ds
        self.bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.t = 0.0

    def send(self, cob, data=b""):
        self.bus.send(can.Message(arbitration_id=cob, data=bytes(data), is_extended_id=False))

    def frames(self):
        out = []
        while (m := self.bus.recv(0.0)) is not None:
            out.append(m)
        return out

    def exchange(self, cob, data=b""):
        self.send(cob, data)
        self.ds.process(self.t)
        return self.frames()

    def sdo_write(self, node, index, sub, value, size):
        cmd = 0x23 | ((4 - size) << 2)
        payload = struct.pack("<BHB", cmd, index, sub) + (value & ((1 << (8 * size)) - 1)).to_bytes(
            4, "little"
        )
        (r,) = [m for m in self.exchange(0x600 + node, payload) if m.arbitration_id == 0x580 + node]
        if r.data[0] == 0x80:
            return struct.unpack_from("<I", r.data, 4)[0]
        assert r.data[0] == 0x60
        return 0

    def sdo_read(self, node, index, sub):
        (r,) = [
            m
            for m in self.exchange(0x600 + node, struct.pack("<BHB4x", 0x40, index, sub))
            if m.arbitration_id == 0x580 + node
        ]
        if r.data[0] == 0x80:
            raise AssertionError(f"abort {struct.unpack_from('<I', r.data, 4)[0]:#x}")
        n = 4 - ((r.data[0] >> 2) & 3)
        return int.from_bytes(r.data[4 : 4 + n], "little")

    def nmt(self, cmd, node):
        return self.exchange(0x000, bytes([cmd, node]))

    def sync(self):
        return self.exchange(0x080)

    def rpdo(self, node, cw, target):
        return self.exchange(0x200 + node, struct.pack("<Hi", cw, target))

    def configure(self, node, heartbeat_ms=20, mode=9):
        """The start-up sequence of the C++ master (cpp/src/canopen/master.cpp)."""
        seq = [
            (0x1017, 0, heartbeat_ms, 2),
            (0x1400, 1, 0x80000200 + node, 4),
            (0x1400, 2, 1, 1),
            (0x1600, 0, 0, 1),
            (0x1600, 1, 0x60400010, 4),
            (0x1600, 2, 0x60FF0020, 4),
            (0x1600, 0, 2, 1),
            (0x1400, 1, 0x200 + node, 4),
            (0x1800, 1, 0x80000180 + node, 4),
            (0x1800, 2, 1, 1),
            (0x1A00, 0, 0, 1),
            (0x1A00, 1, 0x60410010, 4),
            (0x1A00, 2, 0x60640020, 4),
            (0x1A00, 0, 2, 1),
            (0x1800, 1, 0x180 + node, 4),
            (0x1801, 1, 0x80000280 + node, 4),
            (0x1801, 2, 1, 1),
            (0x1A01, 0, 0, 1),
            (0x1A01, 1, 0x606C0020, 4),
            (0x1A01, 0, 1, 1),
            (0x1801, 1, 0x280 + node, 4),
            (0x6060, 0, mode, 1),
            (0x60C2, 1, 10, 1),
            (0x60C2, 2, 0xFD, 1),
        ]
        for index, sub, value, size in seq:
            assert self.sdo_write(node, index, sub, value, size) == 0, f"{index:#x}:{sub}"

    def tpdo1(self, frames, node):
        got = [m for m in frames if m.arbitration_id == 0x180 + node]
        assert len(got) == 1, frames
        return struct.unpack("<Hi", got[0].data)

    def enable(self, node):
        for cw in (0x06, 0x07, 0x0F):
            self.rpdo(node, cw, 0)
            self.sync()
        return self.tpdo1(self.sync(), node)


@pytest.fixture
def rig():
    ch = f"uvms-test-{next(_chan)}"
    ds = hd.DriveSet(hd.open_bus(f"virtual:{ch}"), f"virtual:{ch}")
    ds.add_joint(3, counts_per_rad=10000.0, velocity_counts_per_rad_s=10000.0, offset_counts=500.0, q0=0.25)
    ds.add_thruster(11, velocity_counts_per_rad_s=60 / (2 * math.pi), time_constant=0.1)
    m = RawMaster(ds, ch)
    yield ds, m
    m.bus.shutdown()
    ds.close()


def test_object_dictionary_identity_and_defaults(rig):
    ds, m = rig
    assert m.sdo_read(3, 0x1000, 0) == hd.DEVICE_TYPE_CIA402
    assert m.sdo_read(3, 0x1018, 4) == 3
    assert m.sdo_read(3, 0x6041, 0) == 0x0240  # switch on disabled
    assert m.sdo_read(3, 0x6064, 0) == 500 + 2500  # offset + counts_per_rad * q0
    assert m.sdo_read(3, 0x1400, 1) == 0x203  # predefined connection set
    # A write of the wrong size is refused by the SDO server (type length check).
    assert m.sdo_write(3, 0x6060, 0, 9, 2) == 0x06070010
    assert m.sdo_write(3, 0x6041, 0, 1, 2) == 0x06010002  # read-only
    assert m.sdo_write(3, 0x6060, 0, 3, 1) == hd.ABORT_VALUE_RANGE  # only CSV is implemented


def test_pdo_mapping_follows_cia301(rig):
    ds, m = rig
    # Mapping while the PDO is valid, entries while the count is non-zero, non-mappable objects: refused.
    assert m.sdo_write(3, 0x1600, 1, 0x60400010, 4) == hd.ABORT_DEVICE_STATE
    assert m.sdo_write(3, 0x1400, 1, 0x80000203, 4) == 0
    assert m.sdo_write(3, 0x1600, 1, 0x10170010, 4) == hd.ABORT_NOT_MAPPABLE  # heartbeat time
    assert m.sdo_write(3, 0x1600, 1, 0x60400020, 4) == hd.ABORT_NOT_MAPPABLE  # wrong length
    assert m.sdo_write(3, 0x1600, 1, 0x60410010, 4) == hd.ABORT_NOT_MAPPABLE  # read-only in an RPDO
    assert m.sdo_write(3, 0x1600, 1, 0x60400010, 4) == 0
    assert m.sdo_write(3, 0x1600, 0, 1, 1) == 0
    assert m.sdo_write(3, 0x1600, 2, 0x60FF0020, 4) == hd.ABORT_UNSUPPORTED_ACCESS
    assert m.sdo_write(3, 0x1600, 0, 9, 1) == hd.ABORT_VALUE_RANGE


def test_bootup_and_heartbeat_at_the_configured_period(rig):
    ds, m = rig
    frames = m.nmt(0x82, 3)
    assert [(f.arbitration_id, bytes(f.data)) for f in frames] == [(0x703, b"\x00")]
    assert m.sdo_write(3, 0x1017, 0, 20, 2) == 0
    beats = []
    for k in range(1, 41):  # 200 ms in 5 ms steps
        m.t = 0.005 * k
        ds.process(m.t)
        beats += [(m.t, f.data[0]) for f in m.frames() if f.arbitration_id == 0x703]
    assert len(beats) == 10
    assert all(state == hd.NMT_PREOP for _, state in beats)
    assert all(abs((b[0] - a[0]) - 0.02) < 1e-9 for a, b in zip(beats, beats[1:]))
    ds.stop_heartbeat(3)
    m.t += 0.2
    ds.process(m.t)
    assert not [f for f in m.frames() if f.arbitration_id == 0x703]
    ds.start_heartbeat(3)
    ds.process(m.t)
    assert [f.data[0] for f in m.frames() if f.arbitration_id == 0x703] == [hd.NMT_PREOP]


def test_csv_enable_sequence_and_first_order_motion(rig):
    ds, m = rig
    m.configure(3)
    assert not [f for f in m.sync() if f.arbitration_id == 0x183], "no PDOs before NMT start"
    m.nmt(0x01, 3)
    sw, pos = m.tpdo1(m.sync(), 3)
    assert sw == 0x0240 and pos == 3000
    seen = []
    for cw in (0x06, 0x07, 0x0F):
        m.rpdo(3, cw, 0)
        seen.append(m.tpdo1(m.sync(), 3)[0])
    assert seen == [0x0231, 0x0233, 0x1237]
    # Synchronous RPDO: the target takes effect at the next SYNC, not on reception.
    m.rpdo(3, 0x0F, 5000)  # 0.5 rad/s
    assert ds.joints[0].target == 0
    frames = m.sync()
    assert ds.joints[0].target == 5000
    # Motion: exact first-order response, sampled by TPDO1 (position) and TPDO2 (velocity).
    tau, v, T = 0.02, 0.5, 0.5
    for _ in range(50):
        ds.advance(0.01)
        frames = m.sync()
    q_expected = 0.25 + v * T - v * tau * (1 - math.exp(-T / tau))
    assert ds.joints[0].q == pytest.approx(q_expected, abs=1e-12)
    sw, pos = m.tpdo1(frames, 3)
    assert pos == round(500 + 10000 * q_expected)
    (vel,) = [struct.unpack("<i", f.data)[0] for f in frames if f.arbitration_id == 0x283]
    assert vel == round(10000 * v * (1 - math.exp(-T / tau)))
    assert ds.joint_targets() == [pytest.approx(0.5)]
    # Disable voltage: the drive stops following.
    m.rpdo(3, 0x00, 5000)
    assert m.tpdo1(m.sync(), 3)[0] == 0x0240
    q = ds.joints[0].q
    for _ in range(100):
        ds.advance(0.01)
    assert ds.joints[0].q - q < v * tau * 1.01  # only the decaying motor speed, no more command


def test_thruster_speed_and_mode_requirement(rig):
    ds, m = rig
    m.configure(11, mode=0)  # mode not set to CSV: the drive must not move
    m.nmt(0x01, 11)
    m.enable(11)
    m.rpdo(11, 0x0F, 1000)  # 1000 rpm
    m.sync()
    ds.advance(1.0)
    assert ds.thruster_speeds() == [0.0]
    assert m.sdo_write(11, 0x6060, 0, 9, 1) == 0
    ds.advance(0.1)  # one time constant
    w = 1000 * 2 * math.pi / 60
    assert ds.thruster_speeds()[0] == pytest.approx(w * (1 - math.exp(-1)), rel=1e-12)
    assert ds.thruster_targets()[0] == pytest.approx(w)


def test_emcy_fault_needs_clear_and_rising_edge(rig):
    ds, m = rig
    m.configure(3)
    m.nmt(0x01, 3)
    assert m.enable(3)[0] == 0x1237
    ds.inject_emcy(3, 0x8611)
    emcy = [f for f in m.frames() if f.arbitration_id == 0x83]
    assert len(emcy) == 1 and struct.unpack_from("<HB", emcy[0].data) == (0x8611, 0x01)
    assert m.tpdo1(m.sync(), 3)[0] == 0x0218  # fault
    assert m.sdo_read(3, 0x603F, 0) == 0x8611
    # Rising edge while the cause persists: still in fault.
    m.rpdo(3, 0x00, 0)
    m.sync()
    m.rpdo(3, 0x80, 0)
    assert m.tpdo1(m.sync(), 3)[0] == 0x0218
    ds.clear_fault(3)
    m.rpdo(3, 0x80, 0)  # bit 7 still high: no edge, no reset
    assert m.tpdo1(m.sync(), 3)[0] == 0x0218
    m.rpdo(3, 0x00, 0)
    m.sync()
    m.rpdo(3, 0x80, 0)
    frames = m.sync()
    assert m.tpdo1(frames, 3)[0] == 0x0240
    assert [struct.unpack_from("<H", f.data)[0] for f in frames if f.arbitration_id == 0x83] == [0]
    assert m.enable(3)[0] == 0x1237


def test_position_corruption_hooks(rig):
    ds, m = rig
    m.configure(3)
    m.nmt(0x01, 3)
    ds.corrupt_position(3, 2**30)
    assert m.tpdo1(m.sync(), 3)[1] == 2**30
    ds.corrupt_position(3, float("nan"))
    assert m.tpdo1(m.sync(), 3)[1] == hd.INVALID_POSITION
    ds.corrupt_position(3, None)
    assert m.tpdo1(m.sync(), 3)[1] == 3000
    sent = ds.inject_bus_garbage()
    errors = [f for f in m.frames() if f.is_error_frame]
    assert len(errors) == sent["error_frames"] == 3


def test_nmt_stop_and_reset_node(rig):
    ds, m = rig
    m.configure(3)
    m.nmt(0x01, 3)
    m.enable(3)
    m.nmt(0x02, 3)  # stopped: no PDOs, the drive disables itself
    assert not [f for f in m.sync() if f.arbitration_id == 0x183]
    assert ds.joints[0].state == hd.SWITCH_ON_DISABLED
    frames = m.nmt(0x81, 3)  # reset node: boot-up, mapping back to defaults
    assert [(f.arbitration_id, f.data[0]) for f in frames] == [(0x703, 0)]
    assert m.sdo_read(3, 0x1A00, 0) == 0
    assert m.sdo_read(3, 0x1017, 0) == 0
    assert m.sdo_read(3, 0x6060, 0) == 0
    # Commands to other nodes and the thruster's own state are independent.
    assert ds.thrusters[0].nmt == hd.NMT_PREOP


def test_interoperates_with_the_canopen_package_master():
    """canopen's own SDO client and NMT master (threaded notifier) against the simulated drive."""
    ch = f"uvms-test-{next(_chan)}"
    ds = hd.create_hil_drives(f"virtual:{ch}", joints=[(5, 1000.0, 1000.0, 0.0, 1.0)])
    stop = threading.Event()

    def pump():
        t0 = time.monotonic()
        while not stop.is_set():
            ds.process(time.monotonic() - t0)
            time.sleep(0.001)

    th = threading.Thread(target=pump, daemon=True)
    th.start()
    net = canopen.Network()
    net.connect(interface="virtual", channel=ch, receive_own_messages=False)
    try:
        node = net.add_node(5, hd.build_object_dictionary(5))
        assert node.sdo[0x1000].raw == hd.DEVICE_TYPE_CIA402
        assert node.sdo[0x6064].raw == 1000
        node.sdo[0x1017].raw = 10
        node.nmt.wait_for_heartbeat(timeout=30.0)
        assert node.nmt.state == "PRE-OPERATIONAL"
        node.nmt.state = "OPERATIONAL"
        # the drive applies the NMT command in its own thread: wait for the state, generous deadline
        end = time.monotonic() + 30.0
        while time.monotonic() < end:
            node.nmt.wait_for_heartbeat(timeout=30.0)
            if node.nmt.state == "OPERATIONAL":
                break
        assert node.nmt.state == "OPERATIONAL"
        with pytest.raises(canopen.SdoAbortedError):
            node.sdo[0x6041].raw = 1
    finally:
        stop.set()
        th.join()
        net.disconnect()
        ds.close()


def test_bad_urls_and_parameters():
    with pytest.raises(ValueError, match="udpmc:GROUP:PORT"):
        hd.open_bus("udpmc:239.1.1.1")
    with pytest.raises(ValueError, match="unknown scheme"):
        hd.open_bus("tcp:x")
    ds = hd.DriveSet(hd.open_bus("virtual:uvms-bad"), "virtual:uvms-bad")
    with pytest.raises(ValueError, match="node_id"):
        ds.add_joint(0, 1.0, 1.0)
    with pytest.raises(ValueError, match="non-zero"):
        ds.add_joint(1, 0.0, 1.0)
    with pytest.raises(KeyError):
        ds.drive(9)
    ds.close()
