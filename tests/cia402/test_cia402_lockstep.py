"""The host tick and the emulator with its CiA 402 load in lockstep (hil.session.lockstep.run_sil): a healthy
cycle, an EMCY, a heartbeat that stops, TPDOs that stop. The timeouts come from the design
(docs/design/cia402.md): the host's link timeout (profiles/host.yaml: 3 ticks), a heartbeat
consumer time of 2.5 producer periods (the mapping's 100 ms at 1 kHz: 250 ticks)."""

from __future__ import annotations

import math

from hil.bench.cia402_node import Cia402Emulator
from hil.host.supervisor import Mode
from enps_drivers.receiver import Verdict
from hil.session.lockstep import run_sil

LINK_TIMEOUT = 3
CONSUMER_TICKS = math.ceil(2.5 * 100)


def test_a_healthy_cycle_ends_safe_with_every_frame_good(lockstep):
    host, emu = lockstep()
    result = run_sil(host, emu, 10_000)
    assert host.mode is Mode.SAFE and not host.failed, host.reason
    assert "cycle complete" in host.reason
    counts = host.drivers.receiver.counts
    assert {v: n for v, n in counts.items() if n and v is not Verdict.GOOD} == {}
    # every tick a TPDO1 and a DRIVE_FB, every 10th a DRIVE_FB2, every 100th a heartbeat
    assert counts[Verdict.GOOD] >= 2 * (result.ticks - 1) + (result.ticks - 1) // 10
    # the load followed the host's torque: operation enabled while the cycle ran
    assert any("operation enabled" in t for _, t in emu.cia402.log)
    assert emu.cia402.sync_gaps == 0 and emu.cia402.syncs == result.ticks


class AtTick(Cia402Emulator):
    """The emulator, with ``what(self, tick)`` done once at ``at``."""
    at, what = 2500, None

    def release(self, tick):
        out = super().release(tick)
        if tick == self.at and self.what is not None:
            out += type(self).what(self, tick) or []
        return out


def test_emcy_trips_the_host_to_a_safe_stop(lockstep):
    class Emcy(AtTick):
        what = staticmethod(lambda self, tick: self.cia402.fault(0x2310, tick))   # overcurrent
    host, emu = lockstep(Emcy)
    run_sil(host, emu, 10_000)
    assert host.mode is Mode.SAFE and host.failed
    assert "EMCY 0x2310" in host.reason
    stop = next(k for k, t in host.events if "→ STOPPING" in t)
    assert stop == Emcy.at + 1              # drained the tick after the node sent it
    assert emu.cia402.state.value in ("fault", "fault reaction active")


def test_a_heartbeat_that_stops_loses_the_load_by_age(lockstep):
    class Silent(AtTick):
        what = staticmethod(lambda self, tick: setattr(self.cia402, "heartbeat_ms", 0))
    host, emu = lockstep(Silent)
    run_sil(host, emu, 10_000)
    assert host.mode is Mode.SAFE and host.failed
    assert "no heartbeat from CANopen node 2" in host.reason
    # heartbeats every 100 ticks from 0, the last at 2500 (sent before it stopped), drained at
    # 2501: older than the consumer time at 2501 + 250 + 1
    stop = next(k for k, t in host.events if "→ STOPPING" in t)
    assert stop == 2501 + CONSUMER_TICKS + 1


def test_tpdos_that_stop_lose_the_load_after_the_link_timeout(lockstep):
    class Mute(AtTick):
        def handle(self, msg, tick):
            out = super().handle(msg, tick)
            tpdo1 = self.cia402.ids["TPDO1"]
            return [m for m in out if tick < self.at or m.arbitration_id != tpdo1]
    host, emu = lockstep(Mute)
    run_sil(host, emu, 10_000)
    assert host.mode is Mode.SAFE and host.failed
    assert "no good TPDO1 for 4 ticks, none arrived since" in host.reason
    stop = next(k for k, t in host.events if "→ STOPPING" in t)
    assert stop == Mute.at + LINK_TIMEOUT + 1   # the last TPDO answered SYNC at-1, drained at at


def test_a_fault_whose_cause_passed_is_reset_by_the_host(lockstep):
    """Once the host asks no torque (STOPPING), it resets the fault (transition 15); the node
    sends the EMCY error reset (code 0) and the host's view of the load is healthy again."""
    class Passing(AtTick):
        def release(self, tick):
            out = super().release(tick)
            if tick == self.at:
                out += self.cia402.fault(0x2310, tick)
            elif tick == self.at + 10:
                self.cia402.clear_cause()
            return out
    host, emu = lockstep(Passing)
    run_sil(host, emu, 10_000)
    assert host.mode is Mode.SAFE and host.failed and "EMCY 0x2310" in host.reason
    node_log = [t for _, t in emu.cia402.log]
    assert "CiA 402: fault -> switch on disabled" in node_log
    assert emu.cia402.state.value == "ready to switch on" and emu.cia402.fault_code == 0
    assert host.drivers.load.emcy == 0 and host.drivers.load.si["state"] == "READY"


def test_the_node_faults_when_the_hosts_heartbeat_stops(lockstep):
    """The node watches the host's heartbeat (0x1016: 250 ms); past it, EMCY 0x8130 (CiA 301:
    heartbeat error) and the host trips on it."""
    class Deaf(AtTick):
        def handle(self, msg, tick):
            if msg.arbitration_id == self.cia402.ids["HOST_HEARTBEAT"] and tick > self.at:
                return []
            return super().handle(msg, tick)
    host, emu = lockstep(Deaf)
    run_sil(host, emu, 10_000)
    assert host.mode is Mode.SAFE and host.failed and "EMCY 0x8130" in host.reason
    # the host's heartbeat every 100 ticks, the last heard at 2500; older than 250 ms at 2751,
    # when the node sends its EMCY; the host drains it at 2752
    stop = next(k for k, t in host.events if "→ STOPPING" in t)
    assert stop == 2500 + CONSUMER_TICKS + 2
