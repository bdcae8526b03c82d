"""Open-phase detection from the drive's currents (hil.machines.open_phase): on analytic
five-phase currents, then on the electrical bench in lockstep with the host.

The stated detection time is two windows, 100 ms (the module docstring: the window the phase
opens in may still hold its current, the next cannot); the cycles' speeds and the bench's pole
pairs come from the profiles."""

from __future__ import annotations

import json
import math

import pytest

from hil.bench.emulator import Emulator
from hil.cli import main
from hil.host.tick import HostTick
from hil.machines.open_phase import DetectorParams, OpenPhaseDetector
from hil.scenario import Event, Scenario
from hil.session.config import open_session
from hil.session.lockstep import run_sil
from hil.units import rpm_to_rad_s

DT = 1e-3
POLE_PAIRS = 3                      # profiles/bench.yaml, Table II of the paper
STATED_S = 0.100                    # the stated detection time


def currents(k, omega, amplitude=2.0, open_mask=0, phase0=0.0):
    """Balanced five-phase currents at tick k (phases 2π/5 apart), the open ones zero."""
    th = POLE_PAIRS * omega * k * DT + phase0
    return [0.0 if open_mask >> j & 1 else amplitude * math.cos(th - 2 * math.pi * j / 5)
            for j in range(5)]


def run_detector(omega, ticks, open_from=None, open_mask=0, amplitude=2.0, phase0=0.0):
    d = OpenPhaseDetector(POLE_PAIRS, DT)
    for k in range(ticks):
        mask = open_mask if open_from is not None and k >= open_from else 0
        d.sample(k, currents(k, omega, amplitude, mask, phase0), omega)
    return d


@pytest.mark.parametrize("open_from", [0, 1, 25, 49, 50, 77])
@pytest.mark.parametrize("mask", [0b00001, 0b00101])
def test_an_open_phase_is_found_within_two_windows_wherever_it_opens(open_from, mask):
    d = run_detector(rpm_to_rad_s(500.0), open_from + 200, open_from, mask)
    assert d.mask == mask
    for phase, tick in d.detected_at.items():
        assert 0 <= tick - open_from <= STATED_S / DT


def test_balanced_currents_never_trip_at_any_running_speed_or_angle():
    # from 200 rpm (the window spans half an electrical period, the shortest it decides on) to
    # the cycles' top speed; the healthy ratio's lower bound is 0.72 (module docstring)
    for rpm in range(200, 901, 5):
        for phase0 in (0.0, 0.4, 0.8, 1.2, 1.6, 2.0, 2.4, 2.8):
            d = run_detector(rpm_to_rad_s(rpm) * 1.0001, 150, phase0=phase0)
            assert d.mask == 0 and not d.detected_at, (rpm, phase0)


def test_below_half_a_period_per_window_or_below_i_min_it_does_not_decide():
    slow = run_detector(rpm_to_rad_s(150.0), 1000, 0, 0b00001)
    light = run_detector(rpm_to_rad_s(500.0), 1000, 0, 0b00001,
                         amplitude=0.9 * DetectorParams().i_min * math.sqrt(2))
    assert slow.mask == 0 and light.mask == 0


def _sil(scenario, duration, cycle="maneuver_120s"):
    session = open_session(cycle=cycle, duration=duration)
    s = session.settings
    host = HostTick(s, session.plant, session.cycle, scenario, duration=duration)
    emulator = Emulator(session.bench, s.dt, accept_bench_ctrl=True, detect_open_phases=True)
    step, emulator.modes = emulator.model.step, []

    def step_and_keep_mode(state, cmd, mask):
        new, fb = step(state, cmd, mask)
        emulator.modes.append((new.k, fb.drive.state.name))
        return new, fb

    emulator.model.step = step_and_keep_mode
    run_sil(host, emulator, int((host.duration + 30) / s.dt))
    return host, emulator


@pytest.mark.parametrize("phases, t_open", [((1,), 30.0), ((1, 3), 20.0)])
def test_the_drive_detects_and_reconfigures_within_the_stated_time(phases, t_open):
    # maneuver_120s: 30 s is on the ramp from 700 to 850 rpm, 20 s at 700 rpm
    scenario = Scenario("t", "t", (Event(t=t_open, open_phases=phases),), "detected")
    host, emulator = _sil(scenario, t_open + 1.0)
    mask = sum(1 << (p - 1) for p in phases)
    opened = next(k for k, text in emulator.counts.log if "BENCH_CTRL: open-phase mask" in text)
    assert emulator.detector.mask == mask
    assert sorted(emulator.detector.detected_at) == sorted(phases)
    for tick in emulator.detector.detected_at.values():
        assert 0 < (tick - opened) * DT <= STATED_S
    # healthy references from the fault to its detection, reconfigured from then on
    found = max(emulator.detector.detected_at.values())
    modes = [m for _, m in emulator.modes]
    first_ftc = modes.index("FTC")
    assert "DEGRADED" in modes[:first_ftc]
    assert abs(first_ftc - (found + 1)) <= 1, (first_ftc, found)
    assert not host.failed, host.reason


def test_no_false_trip_over_the_healthy_maneuver():
    scenario = Scenario("healthy detected", "no faults", (), "detected")
    host, emulator = _sil(scenario, None)
    assert host.mode.name == "SAFE" and not host.failed
    assert emulator.detector.detected_at == {}


@pytest.mark.slow
def test_no_false_trip_over_the_healthy_full_cycle(request, tmp_path):
    """The whole 45,000 s danish_seine cycle, electrical, with detection on, as the product runs
    it (profiles/scenarios/healthy_detected.yaml): about an hour of a quiet core, so only when
    asked for with ``-m slow``, never in the default (CI) run. Its run directory is the healthy
    side of the faulty-cycle reports: keep it with ``--basetemp``."""
    expr = request.config.getoption("markexpr") or ""
    if "slow" not in expr or "not slow" in expr:
        pytest.skip("the whole cycle takes an hour or more: run with -m slow")
    out = tmp_path / "healthy_detected"
    code = main(["sil", "--cycle", "danish_seine", "--scenario", "healthy_detected",
                 "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["final_mode"] == "SAFE" and not summary["failed"], summary["reason"]
    assert summary["ticks"] * DT >= 45_000.0          # the cycle's length (profiles/cycles)
    detections = [text for _, text in summary["emulator_events"] if "detected" in text]
    assert detections == []
