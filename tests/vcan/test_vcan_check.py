"""``hil check`` against a ``hil bench`` process on a real SocketCAN bus: it passes; a
controller silenced through ``hil send BENCH_CTRL`` and a bench answering another protocol
each fail their own line. (A bit-rate mismatch is tested over the virtual bus only, in
tests/bringup: the kernel refuses error frames sent from user space, EPROTONOSUPPORT, so vcan
cannot carry the ones a real adapter's driver delivers.)

Timing in the guest is not what is tested (one slow CPU): the host profile copy allows
100 ticks at 200 Hz before an answer counts as late.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from vcan_helpers import CAN_CHANNEL, receivers

pytestmark = pytest.mark.vcan

ROOT = Path(__file__).resolve().parents[2]
BUS = f"socketcan:{CAN_CHANNEL}"
HIL = [sys.executable, "-m", "hil"]
RATE_HZ = 200


@pytest.fixture
def host_profile(tmp_path) -> Path:
    host = yaml.safe_load((ROOT / "profiles" / "host.yaml").read_text())
    host["rate_hz"] = RATE_HZ
    host["supervisor"]["link_timeout_ticks"] = 100
    path = tmp_path / "host.yaml"
    path.write_text(yaml.safe_dump(host))
    return path


def start_bench(spawn, wait_receivers, *extra: str):
    before = receivers()
    proc = spawn([*HIL, "bench", "--bus", BUS, "--rate", str(RATE_HZ), "--no-rt",
                  "--accept-bench-ctrl", *extra], cwd=ROOT)
    proc.wait_output(r"^hil bench: on ")
    wait_receivers(before + 1)
    return proc


def hil(*argv: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([*HIL, *argv], capture_output=True, text=True, cwd=ROOT, timeout=timeout)


def hil_check(host_profile: Path) -> tuple[int, dict]:
    done = hil("check", "--bus", BUS, "--host", str(host_profile), "--commands", "200", "--json")
    assert done.stdout, done.stderr
    report = json.loads(done.stdout)
    return done.returncode, {line["check"]: line for line in report["lines"]} | {"_": report}


# real time: an answer later than the link timeout on a starved VM (the one-CPU guest beside a
# busy host) measures the machine, not the bench; such a check is tried again
TIMING = {"DRIVE latency", "LOAD latency"}


def check_unstarved(host_profile: Path, tries: int = 3) -> tuple[int, dict]:
    """``hil check``, tried again while a latency line failed; the last try is returned."""
    for _ in range(tries):
        code, lines = hil_check(host_profile)
        if not failing(lines) & TIMING:
            break
    return code, lines


def failing(lines: dict) -> set[str]:
    bad = {k: v["text"] for k, v in lines.items() if k != "_" and v["ok"] is False}
    print("failing:", bad)
    return set(bad)


def test_check_passes_then_names_a_silenced_controller(spawn, wait_receivers, host_profile):
    start_bench(spawn, wait_receivers)
    code, lines = check_unstarved(host_profile)
    assert (code, failing(lines)) == (0, set())
    for node in ("DRIVE", "LOAD"):
        assert lines[f"{node} answers"]["text"].startswith("200/200")
    print("vcan latency ms:", json.dumps(lines["_"]["latency_ms"]))

    # the emulator's SILENT comm fault on the drive (DBC value tables: 4 SILENT, 1 DRIVE)
    sent = hil("send", "--bus", BUS, "BENCH_CTRL", "CommFault=SILENT", "CommTarget=DRIVE")
    assert sent.returncode == 0, sent.stderr
    time.sleep(0.2)
    code, lines = check_unstarved(host_profile)
    assert code == 1
    assert failing(lines) == {"DRIVE answers"}
    assert "silent" in lines["DRIVE answers"]["text"]

    assert hil("send", "--bus", BUS, "BENCH_CTRL", "CommFault=NONE",
               "CommTarget=BOTH").returncode == 0
    time.sleep(0.2)
    code, lines = check_unstarved(host_profile)
    assert (code, failing(lines)) == (0, set())


def test_check_names_a_wrong_protocol_version(spawn, wait_receivers, host_profile):
    start_bench(spawn, wait_receivers, "--answer-protocol", "3")
    code, lines = check_unstarved(host_profile)
    assert code == 1
    assert failing(lines) == {"DRIVE protocol", "LOAD protocol"}
    # the DBC: VERSION "enps-hil bench protocol 2"
    assert "protocol 3, the DBC is protocol 2" in lines["LOAD protocol"]["text"]
