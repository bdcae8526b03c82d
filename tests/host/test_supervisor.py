"""Safety supervisor transitions, driven by hand-made observations (docs/design/reception.md:
a controller is lost when its last good frame is older than its timeout, default 3 ticks)."""

import math

import pytest

from hil.host import inputs
from hil.host.inputs import Input, Kind
from hil.host.reasons import Reason
from hil.host.supervisor import Mode, Observation, Supervisor, SupervisorParams

P = SupervisorParams(overspeed=150.0, tl_rating=5.0, ramp_rate=100.0, stopped_speed=1.0,
                     arm_ticks=5, tl_excess_ticks=3, start_timeout_ticks=100)
OK = Observation(True, 0, True, True, 0, True, omega=50.0, tl_request=1.0, finite=True)


def obs(**kw):
    return Observation(**{**OK.__dict__, **kw})


def started():
    s = Supervisor(P, dt=1e-3)
    for k in range(7):
        d = s.step(k, OK)
    assert d.mode == Mode.RUN and d.drive_enable and d.load_enable and d.cycle_running
    return s


def test_waits_for_both_controllers_then_arms_then_runs():
    s = Supervisor(P, dt=1e-3)
    d = s.step(0, obs(load_seen=False))
    assert d.mode == Mode.INIT and not d.drive_enable and d.zero_tl
    d = s.step(1, OK)
    assert d.mode == Mode.ARMED and d.speed_ref_cap == 0.0 and not d.cycle_running
    for k in range(2, 6):
        assert s.step(k, OK).mode == Mode.ARMED
    assert s.step(6, OK).mode == Mode.RUN          # arm_ticks = 5 after entering at tick 1


def test_a_link_answering_in_bursts_keeps_it_in_init_until_it_has_settled():
    # settle_ticks = 4: ARMED on the 5th consecutive tick with both links within the 3-tick
    # timeout; a stale tick (age 4 > 3) while nothing is enabled restarts the count, no trip
    s = Supervisor(P.__class__(**{**P.__dict__, "settle_ticks": 4}), dt=1e-3)
    ages = [0, 1, 2, 4, 0, 1, 0, 0, 0]
    modes = [s.step(k, obs(drive_age=a)).mode for k, a in enumerate(ages)]
    assert modes == [Mode.INIT] * 8 + [Mode.ARMED] and not s.failed


def test_start_timeout_ends_safe_and_failed():
    s = Supervisor(P, dt=1e-3)
    for k in range(101):
        d = s.step(k, obs(drive_seen=False))
    assert d.mode == Mode.SAFE and s.failed and d.code == Reason.START_TIMEOUT


@pytest.mark.parametrize("bad, code, words", [
    (dict(drive_age=4), Reason.DRIVE_LOST, "no good DRIVE_FB for 4 ticks"),
    (dict(drive_healthy=False), Reason.DRIVE_FAULT, ""),
    (dict(omega=160.0), Reason.OVERSPEED, "1528 rpm > 1432 rpm"),   # 160, 150 rad/s
    (dict(finite=False), Reason.NON_FINITE, ""),
])
def test_faults_estop_and_disable_at_once(bad, code, words):
    s = started()
    assert s.step(7, obs(drive_age=3)).mode == Mode.RUN   # 3 ticks old is still within the timeout
    d = s.step(8, obs(**bad))
    assert d.mode == Mode.FAULT and d.estop and not d.drive_enable and not d.load_enable
    assert d.zero_tl and d.code == code and words in d.reason and s.failed


def test_lost_load_ramps_down_then_disables():
    s = started()
    d = s.step(10, obs(load_age=4, omega=50.0))
    assert d.mode == Mode.STOPPING and d.zero_tl and d.drive_enable and not d.load_enable
    assert d.code == Reason.LOAD_LOST
    # ramp 100 rad/s² at 1 ms: the cap falls 0.1 rad/s per tick from 50 rad/s
    d = s.step(20, obs(load_age=14, omega=49.0))
    assert d.speed_ref_cap == pytest.approx(50.0 - 100.0 * 10e-3)
    d = s.step(510, obs(load_age=504, omega=0.5))
    assert d.mode == Mode.SAFE and not d.drive_enable and s.failed


def test_operator_stop_is_orderly_and_not_a_failure():
    s = started()
    d = s.step(10, obs(omega=0.2), (inputs.stop("SIGINT"),))
    assert d.mode == Mode.STOPPING and d.reason == "SIGINT" and d.code == Reason.OPERATOR_STOP
    d = s.step(11, obs(omega=0.2))
    assert d.mode == Mode.STOPPING and d.speed_ref_cap == pytest.approx(0.2 - 0.1)
    d = s.step(12, obs(omega=0.2))
    assert d.mode == Mode.SAFE and not s.failed and not d.estop


def test_tl_request_beyond_rating_trips_after_its_grace_ticks():
    s = started()
    for k in range(10, 13):
        assert s.step(k, obs(tl_request=6.0)).mode == Mode.RUN
    d = s.step(13, obs(tl_request=6.0))
    assert d.mode == Mode.STOPPING and d.code == Reason.TL_EXCESS and s.failed


def test_terminal_states_stay():
    s = started()
    s.step(8, obs(finite=False))
    d = s.step(9, OK)
    assert d.mode == Mode.FAULT and not d.estop and not d.drive_enable
    assert math.isinf(started().step(8, OK).speed_ref_cap)


def test_a_second_signal_ends_the_ramp_at_once_safe_not_failed():
    s = started()
    s.step(10, obs(omega=50.0), (inputs.stop("SIGINT"),))
    # 100 rad/s² from 50 rad/s: the ramp would take 500 ticks; the escalation ends it now
    d = s.step(11, obs(omega=49.9), (inputs.stop_now("SIGINT"),))
    assert d.mode == Mode.SAFE and not d.drive_enable and not d.load_enable and not d.estop
    assert d.code == Reason.OPERATOR_STOP and d.reason == "SIGINT" and not s.failed


def test_both_signals_in_one_tick_skip_the_ramp():
    s = started()
    d = s.step(10, obs(omega=50.0), (inputs.stop("SIGINT"), inputs.stop_now("SIGINT")))
    assert d.mode == Mode.SAFE and not d.drive_enable and not s.failed


def test_a_stop_request_before_start_ends_safe():
    s = Supervisor(P, dt=1e-3)
    d = s.step(0, obs(drive_seen=False), (inputs.stop("SIGTERM"),))
    assert d.mode == Mode.SAFE and d.code == Reason.OPERATOR_STOP and "SIGTERM" in d.reason


@pytest.mark.parametrize("code", [Reason.BUS_FAILED, Reason.ABORTED])
def test_a_fail_input_faults_at_once_with_its_code_not_its_words(code):
    # the words name another cause: the code is the input's, not read from the text
    s = started()
    d = s.step(10, OK, (Input(Kind.FAIL, code, "drive controller lost (not really)"),))
    assert d.mode == Mode.FAULT and d.estop and d.code == code and s.failed


def test_a_failure_after_safe_marks_the_run_failed():
    s = started()
    s.step(10, obs(omega=0.2), (inputs.stop("SIGINT"),))
    for k in range(11, 14):
        d = s.step(k, obs(omega=0.2))
    assert d.mode == Mode.SAFE and not s.failed
    d = s.step(14, OK, (Input(Kind.STOP, Reason.RECORDING_FAILED, "recording failed: ENOSPC"),))
    assert d.mode == Mode.SAFE and s.failed and d.code == Reason.OPERATOR_STOP
