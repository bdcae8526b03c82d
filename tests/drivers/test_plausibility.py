"""Plausibility rules (enps_drivers.plausibility, receiver rule 8): a frame whose values the bench
cannot report is dropped and leaves the stream's counter reference alone.

The limits below are chosen for the tests; what each admits is worked out by hand from the rule
(drivers/plausibility.py docstring) and the DBC's resolution (drivers/bench.dbc: ShaftSpeed
0.1 rpm, ArmatureCurrent 0.01 A, LoadTorque 0.001 N·m)."""

import pytest

from enps_drivers.bench_node import BenchNode
from enps_drivers.host import HostDrivers
from enps_drivers.plausibility import Bound, Proportional, Step
from enps_drivers.receiver import Verdict
from helpers import e2e_p01_crc
from hil.units import rpm_to_rad_s

DRIVE = dict(torque=0.0, state="RUNNING", open_phase_mask=0, ftc_active=False)


def host_with(*rules) -> HostDrivers:
    return HostDrivers(plausibility=rules)


def send(host: HostDrivers, k: int) -> None:
    host.command(k, 0.0, 0.0, True, True, False)


@pytest.mark.parametrize("n, rpm, verdict", [
    # 5 rpm a tick: answers to consecutive commands may differ by 5·(1 + 1) + 0.1 = 10.1 rpm
    (1, 110.0, Verdict.GOOD), (1, 110.3, Verdict.IMPLAUSIBLE_VALUE),
    (1, 89.9, Verdict.GOOD), (1, 89.7, Verdict.IMPLAUSIBLE_VALUE),
    # one command unanswered between them: 5·(2 + 1) + 0.1 = 15.1 rpm
    (2, 115.0, Verdict.GOOD), (2, 115.3, Verdict.IMPLAUSIBLE_VALUE),
])
def test_speed_may_change_by_its_step_per_command_answered(n, rpm, verdict):
    host, bench = host_with(Step("drive.speed", rpm_to_rad_s(5.0))), BenchNode()
    for k in range(1, 1 + n + 1):
        send(host, k)
    assert host.receive(bench.drive_fb(1, rpm_to_rad_s(100.0), **DRIVE), 2) is Verdict.GOOD
    assert host.receive(bench.drive_fb(1 + n, rpm_to_rad_s(rpm), **DRIVE), 2 + n) is verdict


def test_a_bound_admits_half_a_step_of_the_signal():
    host, bench = host_with(Bound("load.i_a", 11.0)), BenchNode()
    send(host, 1)
    assert host.receive(bench.load_fb(1, 11.0, 0.0, -5.038, "RUNNING"), 2) is Verdict.GOOD
    send(host, 2)
    assert host.receive(bench.load_fb(2, -11.02, 0.0, 5.047, "RUNNING"), 3) \
        is Verdict.IMPLAUSIBLE_VALUE


@pytest.mark.parametrize("torque, verdict", [
    # T = -kΦ·Ia = 1.832 N·m at -4 A; admitted: 0.2 + 0.001 + 0.458·0.01 = 0.20558 N·m either side
    (1.832, Verdict.GOOD), (2.037, Verdict.GOOD), (1.627, Verdict.GOOD),
    (2.039, Verdict.IMPLAUSIBLE_VALUE), (1.625, Verdict.IMPLAUSIBLE_VALUE),
    (-1.832, Verdict.IMPLAUSIBLE_VALUE),
])
def test_load_torque_follows_its_current(torque, verdict):
    host = host_with(Proportional("load.torque", "load.i_a", -0.458, 0.2))
    send(host, 1)
    assert host.receive(BenchNode().load_fb(1, -4.0, 20.0, torque, "RUNNING"), 2) is verdict


def forged(msg, **changes):
    """``msg`` with values changed and a correct CRC, its counter kept (a babbler's frame that
    passed the CRC by chance)."""
    codec = HostDrivers().codec
    fc = codec.by_id[msg.arbitration_id]
    values = fc.decode(bytes(msg.data))
    values.update(changes)
    data = bytearray(fc.encode(values))
    data[0] = e2e_p01_crc(0xB000 + msg.arbitration_id, bytes(data))  # DBC: E2EDataID
    return msg.arbitration_id, bytes(data)


def test_an_implausible_frame_leaves_the_counter_reference_alone():
    host, bench = host_with(Step("drive.speed", rpm_to_rad_s(5.0))), BenchNode()
    send(host, 1)
    assert host.receive(bench.drive_fb(1, rpm_to_rad_s(100.0), **DRIVE), 2) is Verdict.GOOD
    send(host, 2)
    genuine = bench.drive_fb(2, rpm_to_rad_s(101.0), **DRIVE)
    # the same counter and echo, a speed 900 rpm away: dropped, and the genuine frame with that
    # counter is still the next one (it would be a repeated counter had the forgery counted)
    assert host.receive(forged(genuine, ShaftSpeed=1001.0), 3) is Verdict.IMPLAUSIBLE_VALUE
    assert host.receive(genuine, 3) is Verdict.GOOD
    assert host.feedback(3).drive.speed == pytest.approx(rpm_to_rad_s(101.0))


def test_the_first_frame_of_a_stream_is_held_to_bounds_only():
    host, bench = host_with(Step("drive.speed", rpm_to_rad_s(5.0))), BenchNode()
    send(host, 1)
    assert host.receive(bench.drive_fb(1, rpm_to_rad_s(2500.0), **DRIVE), 2) is Verdict.GOOD


def test_rules_name_values_the_mapping_has():
    with pytest.raises(ValueError, match="drive.rpm"):
        host_with(Step("drive.rpm", 1.0))
    with pytest.raises(ValueError, match="different frames"):
        host_with(Proportional("drive.torque", "load.i_a", 1.0, 0.1))
