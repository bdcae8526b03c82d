"""The operator's inputs through the host tick, in lockstep with the emulator (hil.session.lockstep): each
acts at its tick as the profile's limits say, a refused one changes nothing and says why, and
the same inputs given back (as replay does, from the manifest's records) give the same run.

The limits are read from profiles/host.yaml itself; speeds from the cycle's own reference.
"""

from __future__ import annotations

from pathlib import Path

import can
import cantools
import numpy as np
import pytest
import yaml

from hil.bench.emulator import Emulator
from hil.host.inputs import Input, Kind, from_records, records
from hil.host.reasons import Reason
from hil.host.tick import HostTick
from hil.record import FrameRecorder
from hil.session.config import open_session
from hil.session.lockstep import run_sil
from hil.units import rad_s_to_rpm

ROOT = Path(__file__).resolve().parents[2]
PROFILE = yaml.safe_load((ROOT / "profiles" / "host.yaml").read_text())
RATE = PROFILE["rate_hz"]
EVERY = PROFILE["record"]["signals_every_ticks"]
THROTTLE_RATE = PROFILE["console"]["throttle_rate_rpm_s"]
DBC = cantools.database.load_file(str(ROOT / "drivers" / "bench.dbc"))


def op(kind: Kind, value=None, name: str = "", text: str = "") -> Input:
    return Input(kind, Reason.OPERATOR_ESTOP if kind is Kind.ESTOP else Reason.NONE, text, name, value)


def sil(inputs: dict, seconds: float = 12.0, recorder=None):
    s = open_session(duration=seconds, mechanical=True)
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=seconds)
    emulator = Emulator(s.bench, s.settings.dt, accept_bench_ctrl=True)
    result = run_sil(host, emulator, int((seconds + 10) * RATE), inputs=inputs, recorder=recorder)
    return result, s


def rows(result) -> dict:
    return result.signals.as_dict()


def test_throttle_takes_the_reference_at_its_rate_and_gives_it_back():
    take, give = 4000, 8000
    result, s = sil({take: (op(Kind.THROTTLE, 300.0),), give: (op(Kind.THROTTLE, None),)})
    c = rows(result)
    ref, w = c["omega_ref_rpm"], c["omega_rpm"]
    r_take, r_give = take // EVERY, give // EVERY
    # manual: the reference moves at most the profile's rate per row, and reaches 300 rpm
    step = np.abs(np.diff(ref[r_take:r_give]))
    assert step.max() <= THROTTLE_RATE * EVERY / RATE + 1e-9
    assert ref[r_give - 1] == pytest.approx(300.0, abs=1e-9)
    # the shaft follows it, far from where the cycle is (the cycle's reference, independently)
    t = c["t_s"][r_give - 1]
    assert rad_s_to_rpm(s.cycle.reference(t)) - 300.0 > 100.0
    assert w[r_give - 1] == pytest.approx(300.0, abs=5.0)
    # given back: at the same rate back to the cycle's reference, then the cycle's exactly
    end = r_give + int(np.argmax(c["mode"][r_give:] != 2)) - 1     # the last RUN row
    back = np.abs(np.diff(ref[r_give:end + 1]))
    assert back.max() <= THROTTLE_RATE * EVERY / RATE + 1e-9 + 1.0  # + the cycle's own slope
    assert ref[end] == pytest.approx(rad_s_to_rpm(s.cycle.reference(c["t_s"][end])), abs=1e-9)
    assert any("throttle given back" in text for _, text in result.host.events)


def test_live_parameters_act_from_their_tick():
    k = 5000                                  # a multiple of the rows' spacing: a row at k
    base, _ = sil({}, seconds=7.0)
    margin, _ = sil({k: (op(Kind.PARAM, 1.3, "sea_margin"),)}, seconds=7.0)
    scaled, _ = sil({k: (op(Kind.PARAM, 2.0, "time_scale"),)}, seconds=7.0)
    b, m, sc = rows(base), rows(margin), rows(scaled)
    r = k // EVERY
    # the same state up to k: the margin multiplies the hull resistance of that very tick
    assert m["rt_N"][r] == pytest.approx(1.3 * b["rt_N"][r], rel=1e-12)
    assert np.array_equal(m["rt_N"][:r], b["rt_N"][:r])
    # the cycle's clock: one row is EVERY ticks of 1/RATE s, twice as fast after k
    assert np.diff(b["t_s"][r:r + 5]) == pytest.approx(EVERY / RATE)
    assert np.diff(sc["t_s"][r + 1:r + 5]) == pytest.approx(2 * EVERY / RATE)


def test_refused_inputs_say_why_and_change_nothing():
    refused = {5: (op(Kind.PHASE, 1.0, "open"),),                      # before RUN
               3000: (op(Kind.THROTTLE, 5000.0), op(Kind.PARAM, 2.0, "sea_margin"),
                      op(Kind.PARAM, 1.0, "k"), op(Kind.PHASE, 7.0, "open"))}
    a, _ = sil({}, seconds=5.0)
    b, _ = sil(refused, seconds=5.0)
    for name, col in rows(a).items():
        assert np.array_equal(col, rows(b)[name], equal_nan=True), name
    said = [text for _, text in b.host.events if text.startswith("refused")]
    assert len(said) == 5, said
    for words in ("not in RUN", "±900 rpm", "outside [1, 1.5]", "not a live parameter",
                  "phase 1 to 5"):
        assert any(words in text for text in said), (words, said)


def test_the_same_inputs_from_the_records_give_the_same_run_and_each_matters():
    inputs = {2500: (op(Kind.THROTTLE, 400.0),), 3000: (op(Kind.PARAM, 1.2, "sea_margin"),),
              3500: (op(Kind.PHASE, 1.0, "open"), op(Kind.MARK, text="phase 1 opened")),
              4000: (op(Kind.FTC, 1.0),), 4500: (op(Kind.PARAM, 0.02, "derivative_tau_s"),)}
    a, _ = sil(inputs, seconds=6.0)
    again = from_records(records(a.host.inputs))
    b, _ = sil(again, seconds=6.0)
    for name, col in rows(a).items():
        assert np.array_equal(col, rows(b)[name], equal_nan=True), name
    assert records(a.host.inputs) == records(b.host.inputs)
    # without the sea margin the run is another one
    del inputs[3000]
    c, _ = sil(inputs, seconds=6.0)
    assert not np.array_equal(rows(a)["vs_kt"], rows(c)["vs_kt"])


def test_estop_sends_estop_operator_and_ends_safe_not_failed(tmp_path):
    k = 3000
    rec = FrameRecorder(tmp_path / "frames.blf")
    result, _ = sil({k: (op(Kind.ESTOP, text="console"),)}, seconds=6.0, recorder=rec)
    rec.close()
    host = result.host
    assert host.mode.name == "SAFE" and not host.failed and host.code is Reason.OPERATOR_ESTOP
    estop = DBC.get_message_by_name("ESTOP")
    sent = [m for m in can.BLFReader(str(tmp_path / "frames.blf"))
            if not m.is_rx and m.arbitration_id == estop.frame_id]
    assert len(sent) == 1
    assert str(estop.decode(sent[0].data)["Reason"]) == "OPERATOR"
    # the tick's own command is disabled: from the ESTOP's tick on, no enable
    cmd = DBC.get_message_by_name("HOST_CMD")
    after = [DBC.decode_message(cmd.frame_id, m.data, decode_choices=False) for m in
             can.BLFReader(str(tmp_path / "frames.blf"))
             if not m.is_rx and m.arbitration_id == cmd.frame_id and m.timestamp >= k / RATE]
    assert after and all(d["DriveEnable"] == 0 and d["LoadEnable"] == 0 for d in after)
