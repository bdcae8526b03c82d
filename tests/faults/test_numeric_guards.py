"""Numeric guards of the host tick: a non-finite or out-of-envelope value anywhere in the tick
takes the host to FAULT (or, for a finite TL request beyond the rating, a trip) with the reason,
and is never sent. hil/host/supervisor.py: "any ──... non-finite value──► FAULT (ESTOP,
disable)"; the DBC carries SpeedRef within ±3000 rpm and LoadTorqueRef within ±30 N·m
(drivers/bench.dbc)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from beyond_protocol import BeyondProtocol
from hil.lab import fault_matrix as fm
from enps_drivers.host import HostDrivers

CMD = HostDrivers().codec["HOST_CMD"]
ESTOP = HostDrivers().codec["ESTOP"]
REASONS = {v: k for k, v in ESTOP.spec.signal("Reason").choices.items()}


class Spoiled:
    """The ship plant, with one of its outputs replaced from the ``at``-th call on (one call
    per tick): what a numerical blow-up of the model would look like to the host."""

    def __init__(self, plant, at, forces=None, ship_speed=None):
        self._p, self._at, self._forces, self._speed = plant, at, forces, ship_speed
        self.calls = 0

    def forces(self, omega, vs):
        self.calls += 1
        tp, qp, rt, j = self._p.forces(omega, vs)
        if self._forces is not None and self.calls >= self._at:
            return self._forces(tp, qp, rt, j)
        return tp, qp, rt, j

    def ship_speed_step(self, vs, tp, rt, dt):
        v = self._p.ship_speed_step(vs, tp, rt, dt)
        return self._speed if self._speed is not None and self.calls >= self._at else v

    def __getattr__(self, name):
        return getattr(self._p, name)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    return fm.short_session(fm.CYCLE_S, tmp_path_factory.mktemp("guards"))


def _run(session, tmp_path, plant=None, cycle=None):
    s = replace(session, plant=plant or session.plant, cycle=cycle or session.cycle)
    frames = []
    host, seen = fm.lockstep(s, tmp_path / "log.blf",
                             wire=lambda f, k, onset: f)
    import can
    sent = [m for m in can.LogReader(str(tmp_path / "log.blf")) if not m.is_rx]
    return host, sent


def _commands(sent):
    return [CMD.decode(bytes(m.data)) for m in sent if m.arbitration_id == CMD.spec.frame_id]


@pytest.mark.parametrize("what, spoil", [
    ("NaN propeller torque", dict(forces=lambda tp, qp, rt, j: (tp, math.nan, rt, j))),
    ("infinite thrust", dict(forces=lambda tp, qp, rt, j: (math.inf, qp, rt, j))),
    ("ship speed blown up to inf", dict(ship_speed=math.inf)),
])
def test_a_non_finite_value_faults_the_host_and_is_never_sent(session, tmp_path, what, spoil):
    plant = Spoiled(session.plant, at=1200, **spoil)     # in RUN (RUN starts ~tick 51)
    host, sent = _run(session, tmp_path, plant)
    assert host.mode.name == "FAULT" and host.failed and "non-finite" in host.reason
    cmds = _commands(sent)
    assert all(math.isfinite(c["SpeedRef"]) and math.isfinite(c["LoadTorqueRef"]) for c in cmds)
    fault_at = next(t for t, text in host.events if "FAULT" in text)
    assert 1199 <= fault_at <= 1201 + 1      # the tick of the blow-up, or the next one (Vs)
    # from the fault on, every command disables both controllers with zero torque
    assert all((c["DriveEnable"], c["LoadEnable"], c["LoadTorqueRef"]) == (0, 0, 0)
               for c in cmds[fault_at:])
    estops = [ESTOP.decode(bytes(m.data))["Reason"] for m in sent if m.arbitration_id == ESTOP.spec.frame_id]
    assert REASONS["NON_FINITE"] in estops


def test_a_huge_finite_load_is_clamped_then_trips(session, tmp_path):
    # Qp = 1e9 N·m: eq. 39 asks for k·Qp far beyond the DC machine; the TL sent stays within
    # its rating (4.58 N·m: kphi·i_max of profiles/bench.yaml as the host derives it) and the
    # request trips the run after tl_excess_s = 0.05 s
    plant = Spoiled(session.plant, at=1200, forces=lambda tp, qp, rt, j: (tp, 1e9, rt, j))
    host, sent = _run(session, tmp_path, plant)
    rating = session.settings.supervisor.tl_rating
    assert all(abs(c["LoadTorqueRef"]) <= rating + 1e-3 for c in _commands(sent))
    assert host.mode.name == "SAFE" and host.failed and "beyond the bench rating" in host.reason


def test_a_reference_the_protocol_cannot_carry_faults_and_sends_estop(session, tmp_path):
    # a speed reference of 400 rad/s (3820 rpm) is outside SpeedRef's ±3000 rpm
    host, sent = _run(session, tmp_path, cycle=BeyondProtocol(session.cycle))
    assert host.mode.name == "FAULT" and "outside the bench protocol" in host.reason
    assert all(abs(c["SpeedRef"]) <= 3000 for c in _commands(sent))
    fault_at = next(t for t, text in host.events if "FAULT" in text)
    # "FAULT sends ESTOP and disables at once" (hil/host/supervisor.py)
    estop_ticks = [round(m.timestamp / session.settings.dt) for m in sent if m.arbitration_id == ESTOP.spec.frame_id]
    assert estop_ticks and estop_ticks[0] == fault_at
