"""hil monitor's view: the same classes and values a node sees, rates and bus load from the
frame lengths (Davis et al. 2007 worst case, 135 bits for an 8-byte standard frame)."""

import can

from enps_drivers.bench_node import BenchNode
from enps_drivers.host import HostDrivers
from hil.monitor import TrafficView


def test_view_decodes_counts_and_measures_load():
    host, bench = HostDrivers(), BenchNode()
    view = TrafficView(bitrate=1_000_000)
    for k in range(100):           # 100 ticks over 0.1 s: HOST_CMD + DRIVE_FB + LOAD_FB (+FB2/10)
        now = k * 1e-3
        view.add(host.command(k, 52.36, 1.5, True, True, False), now)
        for m in bench.answer(k, drive=dict(speed=52.36, torque=1.6, state="RUNNING",
                                            open_phase_mask=0, ftc_active=False),
                              load=dict(i_a=-3.2, v_a=24.0, torque=1.5, state="RUNNING"),
                              drive_slow=dict(iq_main=2.0, iq_sec=0.4, v_dc=60.0, winding_temp=40.0)):
            view.add(m, now)
    view.add(can.Message(arbitration_id=0x123, data=b"\0" * 8, is_extended_id=False), 0.099)
    bad = HostDrivers().command(0, 0.0, 0.0, False, False, False)
    bad.data[0] ^= 0xFF                     # break the CRC
    view.add(bad, 0.099)
    assert view.latest("HOST_CMD")["SpeedRef"] == 500.0       # 52.36 rad/s = 500.0 rpm (0.1 rpm steps)
    assert view.latest("LOAD_FB")["ArmatureCurrent"] == -3.2
    assert view.rejected() == {"UNKNOWN_ID": 1, "BAD_CRC": 1}
    rates = view.rates(0.0995)
    assert rates["DRIVE_FB"] == 100 and rates["DRIVE_FB2"] == 10 and rates["other"] == 1
    # load over the 1 s window: (100·3 + 10 + 1 + 1) frames × 135 bits / 1 Mbit/s
    assert view.bus_load(0.0995) == (312 * 135) / 1e6


# --- what the operator reads: names, units, value-table texts, ages, filters, pause --------

import uuid  # noqa: E402
from pathlib import Path  # noqa: E402

import cantools  # noqa: E402
import pytest  # noqa: E402

from enps_drivers.dbc import BENCH_DBC, load_protocol  # noqa: E402
from hil.cli import main  # noqa: E402
from hil.monitor import parse_filter  # noqa: E402

PROTOCOL = load_protocol()
DB = cantools.database.load_file(str(BENCH_DBC))     # the DBC read by cantools, not our codec


def _bench_tick(view, k, now, host, bench):
    view.add(host.command(k, 52.36, 1.5, True, True, False), now)
    for m in bench.answer(k, drive=dict(speed=52.36, torque=1.6, state="RUNNING",
                                        open_phase_mask=0, ftc_active=False),
                          load=dict(i_a=-3.2, v_a=24.0, torque=1.5, state="FAULT"),
                          drive_slow=dict(iq_main=2.0, iq_sec=0.4, v_dc=60.0, winding_temp=40.0)):
        view.add(m, now)


def test_values_by_dbc_name_with_units_and_value_table_texts():
    view = TrafficView()
    _bench_tick(view, 0, 0.0, HostDrivers(), BenchNode())
    shown = view.shown_values("LOAD_FB")
    msg = DB.get_message_by_name("LOAD_FB")
    for sig in msg.signals:
        if sig.name in ("Counter", "CRC"):
            assert not any(s.startswith(f"{sig.name}=") for s in shown)
        elif sig.choices:                      # State: 3 "FAULT" in the DBC's VAL_ table
            assert any(s.startswith(f"{sig.name}=") and not s[len(sig.name) + 1].isdigit()
                       for s in shown), (sig.name, shown)
        elif sig.unit:
            assert any(s.startswith(f"{sig.name}=") and s.endswith(f" {sig.unit}") for s in shown)
    assert "State=FAULT" in shown and "ArmatureCurrent=-3.200 A" in shown
    assert "State=RUNNING" in view.shown_values("DRIVE_FB")
    assert "DriveEnable=ON" in view.shown_values("HOST_CMD")


def test_ages_rates_and_the_frozen_table_while_paused():
    view = TrafficView()
    host, bench = HostDrivers(), BenchNode()
    _bench_tick(view, 0, 0.0, host, bench)
    rows = {r[0]: r for r in view.rows(0.25)}
    assert rows["HOST_CMD"][1] == f"0x{PROTOCOL.frame('HOST_CMD').frame_id:03X}"
    assert rows["HOST_CMD"][3] == "250 ms" and rows["ESTOP"][3] == "never"
    view.pause(0.25)
    for k in range(1, 20):
        _bench_tick(view, k, 0.25 + k * 1e-3, host, bench)
    assert {r[0]: r for r in view.rows(0.3)} == rows        # the table stands still ...
    assert view.frames == 20 * 3 + 2                         # ... the frames are still counted
    view.resume()
    rows = {r[0]: r for r in view.rows(0.27)}
    assert rows["HOST_CMD"][2] == "20" and rows["HOST_CMD"][3] == "1 ms"


def test_raw_bytes_on_demand():
    view = TrafficView()
    host = HostDrivers()
    msg = host.command(7, 52.36, 1.5, True, True, False)
    view.add(msg, 0.0)
    assert len(view.rows(0.0)[0]) == 6
    row = next(r for r in view.rows(0.0, raw=True) if r[0] == "HOST_CMD")
    assert row[-1] == bytes(msg.data).hex(" ")


@pytest.mark.parametrize("text, ids_in, ids_out", [
    ("HOST_CMD", [PROTOCOL.frame("HOST_CMD").frame_id], [PROTOCOL.frame("DRIVE_FB").frame_id]),
    ("180:7F0", [0x180, 0x18F], [0x17F, 0x190]),           # candump: id & mask == 0x180 & mask
    ("180~7F0", [0x17F, 0x190], [0x180, 0x18F]),           # candump: the inverse
    ("7d0", [0x7D0], [0x7D1]),
])
def test_filters_as_candump_takes_them(text, ids_in, ids_out):
    f = parse_filter(text)
    assert all(f.matches(i) for i in ids_in) and not any(f.matches(i) for i in ids_out)


def test_filtered_frames_count_only_in_the_bus_load():
    view = TrafficView(bitrate=1_000_000, filters=[parse_filter("HOST_CMD")])
    _bench_tick(view, 0, 0.0, HostDrivers(), BenchNode())
    assert view.names == ["HOST_CMD"] and view.frames == 1
    # HOST_CMD, DRIVE_FB, LOAD_FB and DRIVE_FB2 (tick 0 is a multiple of 10): 135 bits each
    assert view.bus_load(0.0) == 4 * 135 / 1e6


def test_monitor_records_like_candump_and_prints_the_table(tmp_path, capsys):
    import threading
    channel = f"hil-mon-{uuid.uuid4().hex[:8]}"
    host, bench = HostDrivers(), BenchNode()
    sent = []
    for k in range(30):
        sent.append(host.command(k, 52.36, 1.5, True, True, False))
        sent += bench.answer(k, drive=dict(speed=52.36, torque=1.6, state="RUNNING",
                                           open_phase_mask=0, ftc_active=False),
                             load=dict(i_a=-3.2, v_a=24.0, torque=1.5, state="RUNNING"),
                             drive_slow=dict(iq_main=2.0, iq_sec=0.4, v_dc=60.0, winding_temp=40.0))
    log = tmp_path / "rec.log"

    def feed():
        with can.Bus(interface="virtual", channel=channel) as tx:
            import time
            time.sleep(0.5)                  # the monitor's bus is open by then
            for m in sent:
                tx.send(m)

    t = threading.Thread(target=feed)
    t.start()
    code = main(["monitor", "-i", "virtual", "-c", channel, "--duration", "1.5",
                 "--log-file", str(log), "--filter", "HOST_CMD", "LOAD_FB"])
    t.join()
    out = capsys.readouterr().out
    assert code == 0
    wanted = [m for m in sent if m.arbitration_id in
              (PROTOCOL.frame("HOST_CMD").frame_id, PROTOCOL.frame("LOAD_FB").frame_id)]
    got = list(can.LogReader(str(log)))           # python-can's candump-format reader
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == \
        [(m.arbitration_id, bytes(m.data)) for m in wanted]
    line = Path(log).read_text().splitlines()[0]
    assert line.startswith("(") and f" {channel} " in line and "#" in line   # candump -l
    assert "LOAD_FB" in out and "DRIVE_FB " not in out and "ArmatureCurrent=-3.200 A" in out
    assert "State=RUNNING" in out
