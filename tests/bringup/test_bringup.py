"""``hil check`` over python-can's virtual bus against the bench emulator in a thread: a
healthy bench passes; a silent controller, a wrong protocol version, a foreign node and
bit-rate error frames each fail their own line and no other."""

from __future__ import annotations

import json
import threading
import uuid
from contextlib import contextmanager

import can
import pytest

from enps_drivers.bus import open_bus
from enps_drivers.dbc import load_protocol
from hil.bench.emulator import Emulator
from hil.bench.process import serve
from hil.bench.profile import load_bench
from hil.cli import main
from hil.profiles import resolve

RATE_HZ = 100         # in one process the peer thread waits for the GIL
COMMANDS = 100
# the link timeout these tests need: a peer thread on a loaded 2-core machine answers up to
# ~20 ticks late; lateness at the shipped 3 ticks is the real-time benchmark's business
LINK_TIMEOUT_TICKS = 50


@contextmanager
def bench(**emulator_args):
    """A virtual bus with the emulator serving it from a thread; yields (spec, emulator)."""
    channel = f"check-{uuid.uuid4().hex[:8]}"
    emulator = Emulator(load_bench(resolve("bench", "")), 1.0 / RATE_HZ, **emulator_args)
    stop = threading.Event()
    with open_bus(f"virtual:{channel}") as bus:
        peer = threading.Thread(target=serve, args=(emulator, bus, 1.0 / RATE_HZ),
                                kwargs=dict(watchdog_ticks=None, stop_event=stop), daemon=True)
        peer.start()
        try:
            yield f"virtual:{channel}", emulator
        finally:
            stop.set()
            peer.join(5)


HOST = None          # the host profile hil_check passes: the shipped one, with that timeout


@pytest.fixture(autouse=True, scope="module")
def _host_profile(tmp_path_factory):
    global HOST
    text = resolve("host", "").read_text()
    text = text.replace("link_timeout_ticks: 3 ", f"link_timeout_ticks: {LINK_TIMEOUT_TICKS} ")
    assert f"link_timeout_ticks: {LINK_TIMEOUT_TICKS}" in text
    HOST = tmp_path_factory.mktemp("host") / "host.yaml"
    HOST.write_text(text)


def hil_check(capsys, spec: str) -> tuple[int, dict]:
    capsys.readouterr()
    code = main(["check", "--bus", spec, "--rate", str(RATE_HZ), "--commands", str(COMMANDS),
                 "--host", str(HOST), "--json"])
    report = json.loads(capsys.readouterr().out)
    return code, {line["check"]: line for line in report["lines"]} | {"_": report}


def failing(lines: dict) -> set[str]:
    return {k for k, v in lines.items() if k != "_" and v["ok"] is False}


def test_a_healthy_bench_passes(capsys):
    with bench() as (spec, _):
        code, lines = hil_check(capsys, spec)
    assert code == 0, failing(lines)
    assert failing(lines) == set()
    for node in ("DRIVE", "LOAD"):
        assert lines[f"{node} answers"]["text"].startswith(f"{COMMANDS}/{COMMANDS}")
        # the DBC's VERSION string is "enps-hil bench protocol 2"
        assert lines[f"{node} protocol"]["text"].startswith("protocol 2")
        latency = lines["_"]["latency_ms"][node]
        assert 0 < latency["p50"] <= latency["p99"] <= latency["max"]
        assert latency["late"] == 0


def test_a_second_check_passes_against_the_same_controllers(capsys):
    # the controllers saw the first check's counters: the second one's first command is a
    # skipped counter to them, dropped, and must not count as unanswered
    with bench() as (spec, _):
        first, _ = hil_check(capsys, spec)
        second, lines = hil_check(capsys, spec)
    assert (first, second) == (0, 0), failing(lines)


def test_a_silent_controller_fails_its_answers_line_only(capsys):
    with bench(accept_bench_ctrl=True) as (spec, emulator):
        emulator.faults.arm("silent", "load", 0, 0, 0)
        code, lines = hil_check(capsys, spec)
    assert code == 1
    assert failing(lines) == {"LOAD answers"}
    assert "silent" in lines["LOAD answers"]["text"]
    assert lines["LOAD protocol"]["ok"] is None and lines["DRIVE protocol"]["ok"] is True


def test_a_wrong_protocol_version_fails_the_protocol_lines_only(capsys):
    with bench(protocol_version=3) as (spec, _):
        code, lines = hil_check(capsys, spec)
    assert code == 1
    assert failing(lines) == {"DRIVE protocol", "LOAD protocol"}
    assert "protocol 3, the DBC is protocol 2" in lines["DRIVE protocol"]["text"]


def test_frames_of_unknown_ids_are_named_with_their_rate(capsys):
    with bench() as (spec, _):
        with open_bus(spec) as foreign:
            babble = can.Message(arbitration_id=0x123, data=bytes(8), is_extended_id=False)
            task = foreign.send_periodic(babble, 0.01)          # 100 Hz
            code, lines = hil_check(capsys, spec)
            task.stop()
    assert code == 1
    assert failing(lines) == {"unknown IDs"}
    hz = lines["_"]["unknown_ids_hz"]["0x123"]
    assert 0x123 not in {f.frame_id for f in load_protocol().frames}
    assert 60 < hz < 140, hz


def test_bit_rate_error_frames_fail_the_bus_line(capsys):
    # vcan and the virtual bus have no bit timing; a wrong bit rate on a real adapter shows as
    # the error frames its driver delivers: protocol errors (stuff, form) and error passive.
    # linux/can/error.h: CAN_ERR_PROT 0x08 | CAN_ERR_BUSERROR 0x80 | CAN_ERR_CRTL 0x04 |
    # CAN_ERR_CNT 0x200; data[1] 0x10 RX_PASSIVE; data[2] 0x04 STUFF | 0x02 FORM; data[7] REC 136
    frame = can.Message(arbitration_id=0x28C, is_error_frame=True, is_extended_id=False,
                        data=bytes([0, 0x10, 0x06, 0, 0, 0, 0, 136]))
    with bench() as (spec, _):
        with open_bus(spec) as adapter:
            task = adapter.send_periodic(frame, 0.02)
            code, lines = hil_check(capsys, spec + "@500000")
            task.stop()
    assert code == 1
    assert "bus" in failing(lines)
    text = lines["bus"]["text"]
    assert "bit rate mismatch" in text and "stuff" in text and "form" in text
    assert "REC 136" in text and "500000" in text


def test_the_table_says_each_verdict(capsys):
    with bench(protocol_version=1) as (spec, _):
        code = main(["check", "--bus", spec, "--rate", str(RATE_HZ), "--commands", "50"])
    out = capsys.readouterr().out
    assert code == 1
    assert "DRIVE protocol" in out and "FAIL" in out and "bench NOT ready" in out


def test_an_adapter_that_does_not_open_is_one_failing_line(capsys):
    code = main(["check", "--bus", "socketcan:nosuchcan0", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 1
    assert [line["check"] for line in report["lines"]] == ["adapter"]
    assert "nosuchcan0" in report["lines"][0]["text"] or "SocketCAN" in report["lines"][0]["text"]
