"""Safety supervisor transitions, driven by hand-made observations (docs/design/reception.md:
a controller is lost when its last good frame is older than its timeout, default 3 ticks)."""

import math

import pytest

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
    assert d.mode == Mode.SAFE and s.failed and "not seen" in d.reason


@pytest.mark.parametrize("bad, words", [
    (dict(drive_age=4), "drive controller lost: no good DRIVE_FB for 4 ticks"),
    (dict(drive_healthy=False), "drive controller reports a fault"),
    (dict(omega=160.0), "over-speed"),
    (dict(finite=False), "non-finite"),
])
def test_faults_estop_and_disable_at_once(bad, words):
    s = started()
    assert s.step(7, obs(drive_age=3)).mode == Mode.RUN   # 3 ticks old is still within the timeout
    d = s.step(8, obs(**bad))
    assert d.mode == Mode.FAULT and d.estop and not d.drive_enable and not d.load_enable
    assert d.zero_tl and words in d.reason and s.failed


def test_lost_load_ramps_down_then_disables():
    s = started()
    d = s.step(10, obs(load_age=4, omega=50.0))
    assert d.mode == Mode.STOPPING and d.zero_tl and d.drive_enable and not d.load_enable
    assert "load controller lost" in d.reason
    # ramp 100 rad/s² at 1 ms: the cap falls 0.1 rad/s per tick from 50 rad/s
    d = s.step(20, obs(load_age=14, omega=49.0))
    assert d.speed_ref_cap == pytest.approx(50.0 - 100.0 * 10e-3)
    d = s.step(510, obs(load_age=504, omega=0.5))
    assert d.mode == Mode.SAFE and not d.drive_enable and s.failed


def test_operator_stop_is_orderly_and_not_a_failure():
    s = started()
    d = s.step(10, obs(stop_request="SIGINT", omega=0.2))
    assert d.mode == Mode.STOPPING and d.reason == "SIGINT"
    d = s.step(11, obs(omega=0.2))
    assert d.mode == Mode.STOPPING and d.speed_ref_cap == pytest.approx(0.2 - 0.1)
    d = s.step(12, obs(omega=0.2))
    assert d.mode == Mode.SAFE and not s.failed and not d.estop


def test_tl_request_beyond_rating_trips_after_its_grace_ticks():
    s = started()
    for k in range(10, 13):
        assert s.step(k, obs(tl_request=6.0)).mode == Mode.RUN
    d = s.step(13, obs(tl_request=6.0))
    assert d.mode == Mode.STOPPING and "beyond the bench rating" in d.reason


def test_terminal_states_stay():
    s = started()
    s.step(8, obs(finite=False))
    d = s.step(9, OK)
    assert d.mode == Mode.FAULT and not d.estop and not d.drive_enable
    assert math.isinf(started().step(8, OK).speed_ref_cap)
