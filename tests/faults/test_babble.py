"""A babbling node on the bench bus (hil.lab.babble): the host keeps its ticks, counts what it
rejected and uses no frame its reception rules reject (docs/design/reception.md).

The rates: a 1 Mbit/s bus carries at most 1e6 / 135 = 7,407 8-byte standard frames per second
(worst-case bit stuffing, Davis et al. 2007: 34 + 64 + 13 + 24 bits), 7.4 frames per 1 ms tick;
the floods below send 7 per tick on top of the bench's own 3.1.

What random payloads on the consumed IDs can do is fixed by E2E profile 1 (AUTOSAR E2E
specification, profile 1: CRC-8 SAE J1850 over data ID and payload, 4-bit counter): a frame is
taken only with DLC 8, the CRC right (1 in 256), every raw value inside its DBC range and the
counter the next one (1 of the 16 values a 4-bit field holds). The expected rate is computed
here from the DBC's field widths and ranges (drivers/README.md tables), independently of the
receiver, and the receiver's acceptance of random frames is checked against it.
"""

from __future__ import annotations

import math
import random

import pytest

from hil.lab import fault_matrix as fm
from enps_drivers.bench_node import BenchNode
from enps_drivers.bus import open_bus
from enps_drivers.dbc import load_protocol
from enps_drivers.host import HostDrivers
from enps_drivers.receiver import Verdict
from hil.host.tick import host_drivers
from hil.lab import babble

TICK_FLOOD = 7


def _flood_run(tmp_path, consumed_share, channel):
    session = fm.short_session(fm.RT_CYCLE_S, tmp_path)
    b = babble.Babbler(seed=7, consumed_share=consumed_share)
    buses = []

    def hook(n, onset, emu, host):
        if not buses:
            buses.append(open_bus(f"virtual:{channel}"))
        for m in b.burst(TICK_FLOOD):
            buses[0].send(m)
    try:
        host, result, emu, state = fm.realtime_run(session, tmp_path / "run", channel,
                                                   peer_hook=hook)
    finally:
        for bus in buses:
            bus.shutdown()
    return host, result, b


def test_a_flood_of_other_ids_costs_nothing_and_every_frame_is_counted(tmp_path):
    host, result, b = _flood_run(tmp_path, 0.0, "babble-other")
    # docs/design/reception.md: frames of IDs the host does not consume are never used; the run
    # goes on
    assert host.mode.name == "SAFE" and not host.failed and host.reason == "cycle complete"
    # each one seen and rejected, but for the last tick's burst, sent after the last drain
    assert b.count > 5000 and 0 <= b.count - result.counts.filtered <= TICK_FLOOD
    assert result.counts.drain_limited == 0
    assert not fm.rejected(host)                         # no bench frame was spoiled


def test_a_flood_of_garbage_on_the_consumed_ids_is_counted_never_used(tmp_path):
    host, result, b = _flood_run(tmp_path, 0.5, "babble-mixed")
    rejected = sum(fm.rejected(host).values())
    # every frame of the flood is accounted for: filtered out (other IDs) or classified
    # (but for the last tick's burst, sent after the last drain)
    assert 0 <= (b.count - b.count_consumed) - result.counts.filtered <= TICK_FLOOD
    assert result.counts.drained >= b.count_consumed
    # garbage that passed every check is rare (below); all the rest was rejected
    assert rejected >= 0.95 * b.count_consumed
    # the frames the host took, classified again from its recording tick by tick, are as many
    # as it counted, and none is a frame the babbler sent: with the echo rule the garbage that
    # passes E2E profile 1 (1 in ~11,000, below) is cut by at least (timeout + 1) / 256 = 1/64,
    # ~5,600 garbage frames here. Nothing it took spoiled the run: it ends at its cycle's end.
    used, good = babble.garbage_used(tmp_path / "run" / "frames.blf", b.sent,
                                     host_drivers(host.s))
    assert good == host.drivers.receiver.counts[Verdict.GOOD] and used == 0
    assert host.mode.name == "SAFE" and host.reason == "cycle complete", host.reason


# ----------------------------------------------------------------------------------------------
# an independent CRC-8 SAE J1850 (poly 0x1D, MSB first), as E2E profile 1 uses it: register 0,
# no final XOR, over data ID low byte, high byte, then the payload without the CRC byte
def _crc8_bitwise(data: bytes) -> int:
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def _field(data: bytes, start: int, length: int, signed: bool) -> int:
    raw = int.from_bytes(data, "little") >> start & ((1 << length) - 1)
    return raw - (1 << length) if signed and raw >> (length - 1) else raw


# (start, length, signed, raw min, raw max) of the range-limited fields, from the DBC tables
# in drivers/README.md (min/max divided by the scale, offset removed)
# frame IDs by name from the DBC; the layouts below are typed from the tables on purpose
ID = {name: load_protocol().frame(name).frame_id for name in ("DRIVE_FB", "DRIVE_FB2", "LOAD_FB")}
RANGES = {
    ID["DRIVE_FB"]: [(12, 4, False, 0, 4), (32, 16, True, -30000, 30000), (48, 16, True, -30000, 30000)],
    ID["LOAD_FB"]: [(12, 4, False, 0, 4), (24, 13, True, -4000, 4000), (37, 11, True, -1000, 1000),
            (48, 16, True, -30000, 30000)],
    ID["DRIVE_FB2"]: [(12, 8, False, 0, 240), (28, 12, True, -2000, 2000), (40, 12, True, -2000, 2000),
            (52, 11, False, 0, 2000)],
}
DATA_ID = {i: 0xB000 + i for i in ID.values()}   # docs/design/protocol.md: E2EDataID = 0xB000 + frame ID


def _p_range(frame_id: int) -> float:
    p = 1.0
    for _, length, _, lo, hi in RANGES[frame_id]:
        p *= (hi - lo + 1) / (1 << length)
    return p


def test_random_frames_pass_the_reception_rules_only_at_the_e2e_profile_1_rate():
    n = 300_000
    b = babble.Babbler(seed=11, consumed_share=1.0, keep=False)
    drivers = HostDrivers()
    p_dlc8 = 0.75 + 0.25 / 9            # the babbler's DLC mix
    expected = 0.0
    accepted = 0
    for k in range(n):
        msg = b.frame()
        expected += p_dlc8 / 256 * _p_range(msg.arbitration_id) / 16
        if drivers.receive(msg, k).name != "GOOD":
            continue
        accepted += 1
        data = bytes(msg.data)
        # whatever was taken really passes each rule, by an independent check
        assert len(data) == 8
        did = DATA_ID[msg.arbitration_id]
        assert data[0] == _crc8_bitwise(bytes((did & 0xFF, did >> 8)) + data[1:])
        for start, length, signed, lo, hi in RANGES[msg.arbitration_id]:
            assert lo <= _field(data, start, length, signed) <= hi
    # Poisson: 5 sigma either side of the expectation (≈ 27 frames in 300,000)
    assert abs(accepted - expected) < 5 * math.sqrt(expected), (accepted, expected)


# The host's plausibility rule (drivers/receiver.py, rules 7 and 10; drivers/bench.dbc: TickEcho
# is the low 8 bits of the HOST_CMD Tick answered): a frame drained at tick k is taken only as an
# answer to one of the commands of ticks k - 1 - timeout .. k - 1 (timeout + 1 of the 256 values
# the field holds), newer than the one the last frame taken of that ID answered. Conditioned on
# a good CRC (set with the independent CRC above), a random payload is then taken with
# probability p_range / 16 * (commands still allowed) / 256; the allowed set is tracked here.
ECHO_START = {ID["DRIVE_FB"]: 16, ID["DRIVE_FB2"]: 20, ID["LOAD_FB"]: 16}   # bench.dbc: TickEcho start bits
# bench.dbc CycleTicks; DRIVE_FB2 answers only the commands whose Tick is a multiple of it (its
# comment there), and the ticks here stay below the 16-bit wrap
PERIOD = {ID["DRIVE_FB"]: 1, ID["DRIVE_FB2"]: 10, ID["LOAD_FB"]: 1}


@pytest.mark.parametrize("timeout", [3, 12])
def test_random_frames_with_a_good_crc_pass_the_echo_rule_at_its_combinatorial_rate(timeout):
    rng = random.Random(23 + timeout)
    drivers = HostDrivers(timeout_ticks=timeout)
    ids = sorted(RANGES)
    # one genuine answer per ID first, so that every stream has a counter reference
    bench = BenchNode()
    bench.receive(drivers.command(0, 0.0, 0.0, False, False, False), 0)
    for msg in bench.answer(0, drive=dict(speed=0.0, torque=0.0, state="READY",
                                          open_phase_mask=0, ftc_active=False),
                            load=dict(i_a=0.0, v_a=0.0, torque=0.0, state="READY"),
                            drive_slow=dict(iq_main=0.0, iq_sec=0.0, v_dc=60.0, winding_temp=20.0)):
        assert drivers.receive(msg, 1).name == "GOOD"
    last = dict.fromkeys(ids, 0)                 # command the last frame taken answered
    expected, accepted = 0.0, 0
    for k in range(1, 15_001):
        for _ in range(10):
            frame_id = rng.choice(ids)
            data = bytearray(rng.randbytes(8))
            did = DATA_ID[frame_id]
            data[0] = _crc8_bitwise(bytes((did & 0xFF, did >> 8)) + bytes(data[1:]))
            allowed = [j for j in range(max(0, k - 1 - timeout), k) if j > last[frame_id]
                       and j % PERIOD[frame_id] == 0]
            expected += _p_range(frame_id) / 16 * len(allowed) / 256
            if drivers.receive((frame_id, bytes(data)), k).name == "GOOD":
                accepted += 1
                echo = _field(bytes(data), ECHO_START[frame_id], 8, False)
                answered = [j for j in allowed if j % 256 == echo]
                assert answered, (k, echo)        # never an echo outside what is allowed
                last[frame_id] = answered[0]
        drivers.command(k, 0.0, 0.0, False, False, False)
    # Poisson: 5 sigma either side (≈ 70 frames of 150,000 at timeout 3, ≈ 220 at 12)
    assert abs(accepted - expected) < 5 * math.sqrt(expected), (accepted, expected)


# The guest (tools/vcan: user-mode Linux, one CPU) runs this at its reduced rate as
# tests/vcan/test_vcan_hil.py does: 200 Hz, bench and host without SCHED_FIFO (a real-time spin
# on the only CPU starves the other processes; the version that asked for it once ran into
# one_run's 62 s limit under the flood), 100 ticks (0.5 s) before a controller counts as lost
# (the guest stalls).
# The flood is 1,000 frames/s, 5 per 5 ms tick, half on the consumed IDs: 1,000 garbage frames
# on them in the 2 s run. E2E profile 1 alone takes one in ~11,000. `hil.lab.babble --residual
# --rate 200 --link-timeout-ticks 100 --seconds 120 --per-tick 8` (lockstep, frames whose CRC is
# set right) measured what the other rules leave: with the echo rules only, 8 of 25,848 (one
# random frame in ~830,000; the test failed one CI run so); with the plausibility rules too, 1 of
# 192,016 (one in ~4.9·10^7, once in ~49,000 runs of this test). The babbler runs under
# SCHED_IDLE: a stranger on a real bus has its own CPU, not the guest's only one.
# The bound: `hil run` gets 90 s of wall time (measured here: ~25 s, start-up mostly, for 433
# ticks; the whole test ~45 s), then one_run's subprocess.TimeoutExpired fails the test.
GUEST_RATE_HZ, GUEST_LINK_TIMEOUT, GUEST_FPS, GUEST_RUN_S = 200.0, 100, 1000.0, 2.0
GUEST_HOST_WALL_S = 90


@pytest.mark.vcan
def test_flood_on_vcan_in_the_guest_is_counted_and_the_run_ends_as_designed(tmp_path):
    """Two processes and a babbler on a real SocketCAN bus (kernel receive filters), at the
    guest's reduced rate: the host runs its cycle to the end, counts the flood and uses none."""
    s = babble.one_run(tmp_path / "flood", "socketcan:vcan0", rate=GUEST_RATE_HZ,
                       seconds=GUEST_RUN_S, babble_fps=GUEST_FPS, seed=5, cpus=None,
                       link_timeout_ticks=GUEST_LINK_TIMEOUT, rt=False,
                       host_timeout=GUEST_HOST_WALL_S, babbler_idle=True)
    assert s["host_exit"] == 0 and s["final_mode"] == "SAFE", (s["reason"], s["host_stderr"])
    assert s["reason"] == "cycle complete"
    rejected = sum(v for k, v in s["frame_counts"].items() if k != "GOOD")
    assert rejected > 0                                    # the flood reached the host...
    assert s["good"] and s["garbage_used"] == 0            # ...and none of it was used


def test_a_backlog_of_garbage_before_the_first_tick_is_classified_again_as_the_host_did(tmp_path):
    # 2,000 babbler frames on the consumed IDs with their CRC set right wait on the bus when the
    # host starts; none can answer a command not yet sent (drivers/receiver.py), so the host
    # takes none, and classifying its recording again must say the same
    from hil.bench.emulator import Emulator
    from hil.bench.process import poll
    from hil.session.realtime import host_receive_ids, run_host
    from hil.session.config import open_session

    s = open_session(cycle="maneuver_120s", duration=0.5, mechanical=True)
    emu = Emulator(s.bench, s.settings.dt)
    b = babble.Babbler(seed=9, consumed_share=1.0)
    codec = HostDrivers().codec
    with open_bus("virtual:babble-backlog") as bench_bus, \
            open_bus("virtual:babble-backlog", host_receive_ids(HostDrivers())) as host_bus:
        for _ in range(2000):
            m = b.frame()
            if m.dlc == 8:
                data = bytearray(m.data)
                data[0] = _crc8_bitwise(bytes((DATA_ID[m.arbitration_id] & 0xFF,
                                               DATA_ID[m.arbitration_id] >> 8)) + data[1:])
                m.data = data
                b.sent.add((m.arbitration_id, bytes(data)))
            bench_bus.send(m)
        result, summary = run_host(s, host_bus, tmp_path, bus_spec="virtual", bitrate=None,
                                   realtime=False, status=False,
                                   peer=lambda n: poll(emu, bench_bus, n))
    assert result.host.reason == "cycle complete"
    used, good = babble.garbage_used(tmp_path / "frames.blf", b.sent, host_drivers(s.settings))
    assert used == 0 and good == summary["frame_counts"]["GOOD"]
