"""The compiled copies of the per-tick modules (hil.compiled) and of the generated functions
(enps_drivers.generated) do what their sources do: the same ``hil sil`` run, from the sources
and from the copies, writes the same frames and the same signals, bit for bit.

The copies are built into a folder of this test's own (HIL_COMPILED_DIR), so the rest of the
suite keeps running from the sources. Only some modules are compiled here (a few seconds
each); ``-m slow`` compiles all of them and the bench's generated functions.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import can
import pytest

from hil import compiled

pytest.importorskip("Cython", reason="hil compile needs Cython (the compiled extra)")
if shutil.which(os.environ.get("CC", "cc")) is None:
    pytest.skip("hil compile needs a C compiler", allow_module_level=True)

# the modules a frame's way through the lockstep tick passes most (reception, fault
# injection, the host's drivers, the emulator, the host tick) and the smallest generated
# function (a CRC)
SOME = ("enps_drivers.receiver", "enps_drivers.faults", "enps_drivers.host", "hil.bench.emulator",
        "hil.host.tick")
# phase 1 open and found by the drive's detection, then a dropped and a corrupted feedback
# frame on the way to the host, a delay of the load's: the paths of a fault run
SCENARIO = """\
description: phase open and detected, comm faults on the feedback
reconfiguration: detected
events:
  - {t: 1.0, open_phases: [1]}
  - {t: 2.0, comm: drop, target: drive, value: 1, duration: 3}
  - {t: 2.5, comm: corrupt_crc, target: drive, value: 1, duration: 2}
  - {t: 3.0, comm: delay, target: load, value: 2, duration: 20}
  - {t: 3.5, comm: none}
"""


def _sil(out: Path, scenario: Path, env: dict) -> dict[str, bytes]:
    """A 5 s ``hil sil`` with its trace and checkpoints: what its ticks decide."""
    code = ("from hil import compiled; from hil.cli import main; import sys, json; "
            "rc = main(sys.argv[1:]); print(json.dumps(compiled.loaded())); sys.exit(rc)")
    done = subprocess.run(
        [sys.executable, "-c", code, "sil", "--scenario", str(scenario), "--duration", "5",
         "--trace", "--checkpoint-every", "1", "--no-figures", "--out", str(out)],
        env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    frames = [(m.timestamp, m.arbitration_id, m.is_rx, bytes(m.data))
              for m in can.LogReader(str(out / "frames.blf"))]
    summary = json.loads((out / "summary.json").read_text())
    return {"frames": frames, "signals": (out / "signals.csv").read_bytes(),
            "checkpoints": (out / "checkpoints.jsonl").read_bytes(),
            "events": summary["emulator_events"] + summary["host_events"],
            "summary_compiled": summary["compiled_modules"], "loaded": json.loads(done.stdout.splitlines()[-1])}


def _env(**more) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in (compiled.OFF_VARIABLE,
                                                               compiled.DIR_VARIABLE)}
    return {**env, **more}


@pytest.fixture(scope="module")
def runs(tmp_path_factory, request):
    """(from the sources, from the copies) of the same run; -m slow compiles everything."""
    d = tmp_path_factory.mktemp("compiled")
    everything = "slow" in (request.config.getoption("markexpr") or "")
    os.environ[compiled.DIR_VARIABLE] = str(d / "copies")
    try:
        if everything:
            compiled.build(echo=lambda line: None)
        else:
            texts = compiled.bench_sources()
            crc = min(texts, key=lambda digest: len(texts[digest]))
            compiled.build(SOME, echo=lambda line: None, generated={crc})
    finally:
        del os.environ[compiled.DIR_VARIABLE]
    scenario = d / "faults.yaml"
    scenario.write_text(SCENARIO)
    plain = _sil(d / "plain", scenario, _env(**{compiled.OFF_VARIABLE: "off"}))
    fast = _sil(d / "fast", scenario, _env(**{compiled.DIR_VARIABLE: str(d / "copies")}))
    return plain, fast, d / "copies"


def test_the_copies_were_the_ones_run(runs):
    plain, fast, _ = runs
    assert not any(plain["loaded"].values())
    assert all(fast["loaded"][n] for n in SOME)
    assert not fast["loaded"]["hil.cycles"]          # not compiled here
    # the run's summary says so, for whoever compares run times
    assert plain["summary_compiled"] == [] and fast["summary_compiled"] == sorted(SOME)


def test_the_same_frames_and_signals_from_the_copies(runs):
    plain, fast, _ = runs
    # the run went through the faults: found the open phase, and the host saw frames dropped
    assert any("detected" in text for _, text in plain["events"])
    assert len(plain["frames"]) > 5000 and plain["signals"].count(b"\n") > 400
    assert fast["events"] == plain["events"]
    assert fast["frames"] == plain["frames"]
    assert fast["signals"] == plain["signals"]
    # the host's whole state each second: the same, so either restores the other's
    assert plain["checkpoints"].count(b"\n") >= 4
    assert fast["checkpoints"] == plain["checkpoints"]


def test_a_copy_of_an_older_source_is_not_loaded(runs, tmp_path, monkeypatch):
    """An edited module runs as written: the copy is named by the source it was built from."""
    _, _, copies = runs
    monkeypatch.setenv(compiled.DIR_VARIABLE, str(copies))
    source = compiled.source_of("hil.host.tick")
    assert compiled.compiled_path(source).exists()
    edited = tmp_path / "tick.py"
    edited.write_bytes(source.read_bytes() + b"\n# edited\n")
    assert compiled.compiled_path(edited).name != compiled.compiled_path(source).name
    assert not compiled.compiled_path(edited).exists()


@pytest.mark.slow
def test_everything_compiled(runs, request):
    """With ``-m slow`` every module and generated function was compiled for the same run."""
    if "slow" not in (request.config.getoption("markexpr") or ""):
        pytest.skip("compiling everything takes a minute or two: run with -m slow")
    _, fast, copies = runs
    assert all(fast["loaded"][n] for n in compiled.MODULES if n in fast["loaded"])
    assert len(list((copies / "generated").iterdir())) > 10
