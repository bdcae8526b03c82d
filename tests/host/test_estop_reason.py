"""The code each cause of a FAULT carries, and the ESTOP Reason sent for it: read off the frame
on the wire and compared with drivers/bench.dbc's value table (read here with cantools, not
with the code under test). The human-readable reason is never looked at: it may be reworded.

Causes are made as the fault matrix makes them (hil.lab.fault_matrix, host tick ↔ emulator in
lockstep): a drive that goes silent, reports FAULT, reads a speed running away past the
over-speed limit; a NaN in the ship model; a reference the protocol cannot carry. A drive
reporting a fault has no value of its own in the DBC: UNSPECIFIED."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import can
import cantools
import pytest

from beyond_protocol import BeyondProtocol
from hil.bench.emulator import Emulator
from hil.lab import fault_matrix as fm
from hil.host.inputs import Input, Kind
from hil.host.reasons import Reason
from hil.host.tick import HostTick
from hil.record import FrameRecorder
from hil.session.config import open_session
from hil.session.lockstep import run_sil

ROOT = Path(__file__).resolve().parents[2]
DBC = cantools.database.load_file(str(ROOT / "drivers" / "bench.dbc"))
ESTOP = DBC.get_message_by_name("ESTOP")
WIRE = {str(name): value for value, name in ESTOP.get_signal_by_name("Reason").choices.items()}


class NaNTorque:
    """The ship plant, its propeller torque NaN from the ``at``-th tick on."""

    def __init__(self, plant, at):
        self._p, self._at, self.calls = plant, at, 0

    def forces(self, omega, vs):
        self.calls += 1
        tp, qp, rt, j = self._p.forces(omega, vs)
        return (tp, math.nan, rt, j) if self.calls >= self._at else (tp, qp, rt, j)

    def __getattr__(self, name):
        return getattr(self._p, name)


CAUSES = {
    "drive silent": (dict(at_onset=fm.arm("silent", "drive")), {}, Reason.DRIVE_LOST, "DRIVE_LOST"),
    "drive reports FAULT": (dict(wire=fm.rewrite("DRIVE_FB", State=3)), {}, Reason.DRIVE_FAULT,
                            "UNSPECIFIED"),
    "over-speed": (dict(wire=fm.runaway("DRIVE_FB", "ShaftSpeed", 8.0)), {}, Reason.OVERSPEED,
                   "OVERSPEED"),
    "NaN in the ship model": ({}, dict(plant=lambda s: NaNTorque(s.plant, 1200)),
                              Reason.NON_FINITE, "NON_FINITE"),
    "reference beyond the protocol": ({}, dict(cycle=lambda s: BeyondProtocol(s.cycle)),
                                      Reason.ENCODE_REFUSED, "NON_FINITE"),
}


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    return fm.short_session(fm.CYCLE_S, tmp_path_factory.mktemp("estop"))


def estops(path: Path) -> list[int]:
    return [ESTOP.decode(bytes(m.data), decode_choices=False)["Reason"]
            for m in can.LogReader(str(path)) if not m.is_rx and m.arbitration_id == ESTOP.frame_id]


@pytest.mark.parametrize("cause", CAUSES)
def test_each_cause_sends_its_code_on_the_wire(session, tmp_path, cause):
    kw, change, code, wire = CAUSES[cause]
    s = replace(session, **{k: f(session) for k, f in change.items()})
    host, seen = fm.lockstep(s, tmp_path / "log.blf", **kw)
    assert host.mode.name == "FAULT" and host.code == code
    assert estops(tmp_path / "log.blf") == [WIRE[wire]]


def test_a_load_lost_trips_with_its_code_and_no_estop(session, tmp_path):
    host, seen = fm.lockstep(session, tmp_path / "log.blf", at_onset=fm.arm("silent", "load"))
    assert host.mode.name == "SAFE" and host.failed and host.code == Reason.LOAD_LOST
    assert estops(tmp_path / "log.blf") == []


@pytest.mark.parametrize("code, wire", [(Reason.BUS_FAILED, "UNSPECIFIED"),
                                        (Reason.ABORTED, "UNSPECIFIED")], ids=lambda x: str(x))
def test_the_code_not_the_words_chooses_the_estop_reason(tmp_path, code, wire):
    # a forced failure whose text names other causes: the frame says the code's value
    s = open_session(cycle="maneuver_120s", duration=1.0, mechanical=True)
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=1.0)
    rec = FrameRecorder(tmp_path / "log.blf")
    words = "drive controller lost, over-speed, non-finite, value outside the bench protocol"
    run_sil(host, Emulator(s.bench, s.settings.dt), 2000, recorder=rec,
            inputs={300: (Input(Kind.FAIL, code, words),)})
    rec.close()
    assert host.mode.name == "FAULT" and host.code == code
    assert estops(tmp_path / "log.blf") == [WIRE[wire]]
