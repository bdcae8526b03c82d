"""The real-time host on a python-can virtual bus with the emulator as an in-process peer:
end states and recording completeness when a run is stopped, loses a controller or its bus
(docs/design/reception.md: a controller is lost 3 ticks after its last good frame; the bench
must never be left with a torque command), and that each run replays bit for bit from its
recording and its manifest's tick inputs (docs/design/replay.md), however it ended."""

import json
import os
import signal

import can
import pytest

from enps_drivers.bus import open_bus
from enps_drivers.dbc import load_protocol
from enps_drivers.host import HostDrivers
from hil.bench.emulator import Emulator
from hil.bench.process import poll
from hil.host.supervisor import Mode
from hil.replay.check import check
from hil.session.realtime import host_receive_ids, run_host
from hil.session.config import open_session

PROTOCOL = load_protocol()
ESTOP, HOST_CMD = (
    PROTOCOL.frame("ESTOP").frame_id,
    PROTOCOL.frame("HOST_CMD").frame_id)


def session(duration=1.5):
    return open_session(cycle="maneuver_120s", duration=duration, mechanical=True)


def run(tmp_path, peer_factory, duration=1.5, channel="rt-test"):
    s = session(duration)
    emu = Emulator(s.bench, s.settings.dt, accept_bench_ctrl=True)
    with open_bus(f"virtual:{channel}") as bench_bus, \
            open_bus(f"virtual:{channel}", host_receive_ids(HostDrivers())) as host_bus:
        result, summary = run_host(s, host_bus, tmp_path, bus_spec="virtual", bitrate=None,
                                   realtime=False, status=False,
                                   peer=peer_factory(emu, bench_bus))
    return result, summary, emu


def log(tmp_path):
    return list(can.LogReader(str(tmp_path / "frames.blf")))


ESTOP_REASON = {v: k for k, v in HostDrivers().codec["ESTOP"].spec.signal("Reason").choices.items()}


def replays_identical_and_needs(tmp_path, kind):
    """The run replays identical, and differs once its manifest loses its inputs of ``kind``:
    the tick (the first input's) where they are needed, whose frames then differ."""
    res = check(tmp_path / "frames.blf")
    assert res.identical, res.lines()
    m = json.loads((tmp_path / "manifest.json").read_text())
    ticks = [i["tick"] for i in m["inputs"] if i["kind"] == kind]
    assert ticks, m["inputs"]
    m["inputs"] = [i for i in m["inputs"] if i["kind"] != kind]
    (tmp_path / "without.json").write_text(json.dumps(m))
    res = check(tmp_path / "frames.blf", tmp_path / "without.json")
    assert not res.identical and res.first.tick == ticks[0], res.lines()
    return res


def test_a_short_run_ends_safe_with_every_tick_in_the_log(tmp_path):
    result, summary, emu = run(tmp_path, lambda emu, bus: lambda n: poll(emu, bus, n))
    assert result.host.mode == Mode.SAFE and not result.host.failed
    assert result.host.reason == "cycle complete"
    frames = log(tmp_path)
    cmds = [m for m in frames if m.arbitration_id == HOST_CMD]
    # one HOST_CMD per executed tick plus the final disabled command
    assert len(cmds) == result.counts.ticks + 1
    assert summary["frame_counts"]["GOOD"] == sum(1 for m in frames if m.is_rx)
    assert not {k: v for k, v in summary["frame_counts"].items() if v and k != "GOOD"}
    # the last command on the bus disables both controllers with zero torque
    last = HostDrivers().codec["HOST_CMD"].decode(bytes(cmds[-1].data))
    assert (last["DriveEnable"], last["LoadEnable"], last["LoadTorqueRef"]) == (0, 0, 0)
    assert (tmp_path / "timing.csv").read_text().count("\n") == result.counts.ticks + 1
    assert json.loads((tmp_path / "manifest.json").read_text())["final_mode"] == "SAFE"


def test_emulator_killed_mid_run_is_detected_within_the_timeout(tmp_path):
    dead_after = 700  # ticks (0.7 s): the emulator stops answering, like a killed process

    def factory(emu, bus):
        def peer(n):
            if n < dead_after:
                poll(emu, bus, n)
        return peer

    result, summary, emu = run(tmp_path, factory)
    assert result.host.mode == Mode.FAULT and result.host.failed
    assert "drive controller lost" in result.host.reason
    fault_tick = next(t for t, text in result.host.events if "FAULT" in text)
    # last answer at tick dead_after-1 arrives for tick dead_after; lost when older than 3 ticks
    assert dead_after < fault_tick <= dead_after + 3 + 1
    frames = log(tmp_path)
    assert frames[-1].arbitration_id == ESTOP          # ESTOP is the last frame on the bus
    last = HostDrivers().codec["ESTOP"].decode(bytes(frames[-1].data))["Reason"]
    assert last == ESTOP_REASON["SHUTDOWN"]
    cmds = [m for m in frames if m.arbitration_id == HOST_CMD]
    assert len(cmds) == result.counts.ticks + 1          # nothing lost from the recording
    # the last command's counter follows the one before (0..14 in the DBC): the bench takes it
    spec = HostDrivers().codec["HOST_CMD"]
    counter = [spec.decode(bytes(m.data))["Counter"] for m in cmds[-2:]]
    assert counter[1] == (counter[0] + 1) % int(spec.spec.signal("Counter").maximum + 1)
    # the FAULT run replays identical, its last ESTOP included: the run's end (after the
    # last counted tick) is an input of the tick that sends it
    res = replays_identical_and_needs(tmp_path, "leave")
    assert res.first.tick == result.counts.ticks and "recorded ESTOP" in res.first.what


def test_sigint_ramps_down_and_ends_safe_not_failed(tmp_path):
    def factory(emu, bus):
        def peer(n):
            poll(emu, bus, n)
            if n == 400:
                os.kill(os.getpid(), signal.SIGINT)
        return peer

    result, summary, emu = run(tmp_path, factory, duration=5.0)
    assert result.host.mode == Mode.SAFE and not result.host.failed
    assert result.host.reason == "SIGINT"
    assert result.counts.ticks < 5000                     # stopped early
    # the emulator ended disabled: its last command had the drive off
    assert emu.node.command is None or not emu.node.command.drive_enable
    replays_identical_and_needs(tmp_path, "stop")


def test_a_second_sigint_ends_the_ramp_at_once_and_the_run_replays(tmp_path):
    # at 2.5 s into maneuver_120s the shaft turns fast enough that the 600 rpm/s ramp of
    # profiles/host.yaml lasts longer than the 10 ticks before the second signal
    first, second = 2500, 2510

    def factory(emu, bus):
        def peer(n):
            poll(emu, bus, n)
            if n in (first, second):
                os.kill(os.getpid(), signal.SIGINT)
        return peer

    result, summary, emu = run(tmp_path, factory, duration=5.0)
    host = result.host
    assert host.mode == Mode.SAFE and not host.failed and host.reason == "SIGINT"
    # each signal is taken by the tick after the peer's turn that sent it
    moves = [(t, text) for t, text in host.events if "→" in text]
    assert moves[-2:] == [(first + 1, "RUN → STOPPING: SIGINT"), (second + 1, "STOPPING → SAFE: SIGINT")]
    cmds = [HostDrivers().codec["HOST_CMD"].decode(bytes(m.data)) for m in log(tmp_path)
            if m.arbitration_id == HOST_CMD]
    # still ramping, drive enabled, up to the tick before; disabled from that tick on
    assert cmds[second]["DriveEnable"] == 1 and cmds[second]["SpeedRef"] != 0
    assert all(c["DriveEnable"] == 0 == c["LoadEnable"] for c in cmds[second + 1:])
    replays_identical_and_needs(tmp_path, "stop now")


class BrokenBus(can.BusABC):
    def __init__(self):
        super().__init__(channel="broken")

    def send(self, msg, timeout=None):
        raise can.CanOperationError("Network is down [Error Code 100]")

    def _recv_internal(self, timeout):
        return None, False


def test_a_bus_that_goes_away_ends_the_run_with_its_error(tmp_path):
    s = session()
    with BrokenBus() as bus:
        result, summary = run_host(s, bus, tmp_path, bus_spec="broken", bitrate=None,
                                   realtime=False, status=False)
    assert result.host.failed and "send failed" in result.error and "Network is down" in result.error
    # BUS_ERRORS_TO_TRIP = 3 failed sends in a row; a tick sends HOST_CMD and HOST_RECEIPT
    # (drivers/bench.dbc, both every tick), so the third fails in the second tick
    assert result.counts.ticks == 2


def test_a_backlog_waiting_before_the_first_tick_is_recorded_first_and_replays(tmp_path):
    # 300 DRIVE_FB frames of an earlier run sit on the bus when the host starts: none can answer
    # a command not yet sent (drivers/receiver.py: no answers before the first command). They
    # are classified and recorded before the first HOST_CMD, and the recording replays as the
    # host ran (docs/design/replay.md: replay reproduces the commands bit for bit).
    from enps_drivers.bench_node import BenchNode
    from hil.replay.check import check

    s = session(1.0)
    emu = Emulator(s.bench, s.settings.dt, accept_bench_ctrl=True)
    old = BenchNode()
    with open_bus("virtual:rt-backlog") as bench_bus, \
            open_bus("virtual:rt-backlog", host_receive_ids(HostDrivers())) as host_bus:
        for j in range(300):
            bench_bus.send(old.drive_fb(j, 10.0, 0.5, "RUNNING", 0, False))
        result, summary = run_host(s, host_bus, tmp_path, bus_spec="virtual", bitrate=None,
                                   realtime=False, status=False,
                                   peer=lambda n: poll(emu, bench_bus, n))
    assert result.host.mode == Mode.SAFE and result.host.reason == "cycle complete"
    assert summary["frame_counts"]["IMPLAUSIBLE_ECHO"] == 300
    frames = log(tmp_path)
    first_cmd = next(i for i, m in enumerate(frames) if m.arbitration_id == HOST_CMD)
    assert first_cmd == 300 and all(m.is_rx for m in frames[:300])
    assert result.counts.drain_limited == 0     # tick 0 did not have to take them
    assert check(tmp_path / "frames.blf").identical
