"""A lockstep run that records no trace sends no HOST_RECEIPT (hil sil without --trace): the
frame is for bus recorders, and the DBC lists no controller among its receivers, so leaving it
out must change nothing else: every other frame, bit for bit, and the signals."""

import cantools
import numpy as np

from enps_drivers.dbc import BENCH_DBC
from hil.bench.emulator import Emulator
from hil.host.tick import HostTick
from hil.session.config import open_session
from hil.session.lockstep import run_sil


class Wire(list):
    """A recorder: every frame of the run, (tick, id, data, sent by the host)."""

    def write(self, msg, is_rx):
        self.append((round(msg.timestamp * 1000), msg.arbitration_id, bytes(msg.data), not is_rx))


def run(receipts: bool):
    session = open_session(cycle="maneuver_120s", duration=3.0)
    s = session.settings
    host = HostTick(s, session.plant, session.cycle, session.scenario, duration=3.0,
                    receipts=receipts)
    wire = Wire()
    result = run_sil(host, Emulator(session.bench, s.dt, accept_bench_ctrl=True), 6000,
                     recorder=wire)
    return wire, result.signals.as_dict()


def test_a_run_without_receipts_differs_only_by_them():
    receipt = cantools.database.load_file(BENCH_DBC).get_message_by_name("HOST_RECEIPT")
    assert not receipt.receivers               # for recorders: no controller takes it
    with_, signals_with = run(True)
    without, signals_without = run(False)
    assert sum(f[1] == receipt.frame_id for f in with_) > 3000      # one a tick
    assert [f for f in with_ if f[1] != receipt.frame_id] == without
    assert signals_with.keys() == signals_without.keys()
    for name in signals_with:
        np.testing.assert_array_equal(signals_with[name], signals_without[name])
