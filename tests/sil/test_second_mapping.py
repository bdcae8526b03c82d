"""A second driver mapping drives the emulator end to end: the lockstep maneuver on the example
bench of tests/drivers/data (command over two frames, other IDs and scales, no tick, no echo,
no receipt) turns the shaft as the bench DBC's own protocol does, within what the two
protocols' resolutions allow, and its trace replays identically from the manifest alone."""

import json
import math
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from enps_drivers.mapping import BENCH_MAPPING, load_mapping
from hil.cli import main
from hil.results import read_csv
from hil.units import rpm_to_rad_s

OTHER = Path(__file__).parents[1] / "drivers" / "data" / "other_bench_mapping.yaml"
CYCLE = "description: ramp and hold\npoints: [[0, 0], [1, 0], [5, 500], [10, 500], [12, 0]]\n"


def sil(out: Path, cycle: Path, mapping: Path) -> dict:
    code = main(["sil", "--cycle", str(cycle), "--mechanical", "--trace", "--no-figures",
                 "--mapping", str(mapping), "--out", str(out)])
    assert code == 0
    return json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("second_mapping")
    (d / "ramp.yaml").write_text(CYCLE)
    return {name: (sil(d / name, d / "ramp.yaml", m), d / name)
            for name, m in (("bench", BENCH_MAPPING), ("other", OTHER))}


def speed_resolution(mapping: Path) -> float:
    """Half an LSB of the speed reference plus half an LSB of the speed feedback, rad/s: how far
    one protocol's rounding can move the shaft's reference and its measured speed."""
    m = load_mapping(mapping)
    half = 0.0
    for b in (*m.command, *m.drive):
        if b.domain in ("speed_ref", "speed"):
            half += m.protocol.frame(b.frame).signal(b.signal).scale * b.to_si / 2
    return half


def test_the_other_protocol_turns_the_shaft_as_the_bench_protocol(runs):
    for summary, _ in runs.values():
        assert summary["final_mode"] == "SAFE" and not summary["failed"]
        assert set(summary["frame_counts"]) == {"GOOD"}
        assert summary["comparison"]["speed_max_diff_pct_rated"] < 1.0   # as tests/sil/test_sil.py
    a, b = (read_csv(out / "signals.csv") for _, out in runs.values())
    assert a["t_s"].size == b["t_s"].size and np.array_equal(a["mode"], b["mode"])
    # each run's recorded speed is within its feedback's half LSB of its shaft, and each shaft
    # follows its reference, within the command's half LSB of the same exact reference
    bound = speed_resolution(BENCH_MAPPING) + speed_resolution(OTHER)
    diff = np.abs(rpm_to_rad_s(a["omega_rpm"]) - rpm_to_rad_s(b["omega_rpm"]))
    assert diff.max() <= bound + 1e-9, (diff.max(), bound)
    assert np.nanmax(a["omega_rpm"]) > 450      # the maneuver ran: the hold at 500 rpm


def test_the_frames_are_the_other_dbc_s(runs):
    """Read back with cantools from the DBC itself, not through the mapping: the host and the
    emulator put each value in the signal the DBC names for it."""
    _, out = runs["other"]
    db = cantools.database.load_file(str(OTHER.parent / "other_bench.dbc"))
    seen: dict[str, list[dict]] = {}
    for msg in can.BLFReader(str(out / "frames.blf")):
        m = db.get_message_by_frame_id(msg.arbitration_id)   # KeyError: a frame not of the DBC
        seen.setdefault(m.name, []).append(m.decode(msg.data, decode_choices=False))
    assert set(seen) == {"INV_CMD", "DCL_CMD", "INV_STATUS", "DCL_STATUS"}
    assert len(seen["INV_CMD"]) == len(seen["DCL_CMD"])     # one command, two frames, every tick
    cmd = seen["INV_CMD"]
    assert {c["Mode"] for c in cmd} == {2}
    assert any(c["Run"] == 1 for c in cmd) and all(c["FaultTolerant"] == 0 for c in cmd)
    # signals.csv holds every 10th tick: its peaks are at most the frames' (plus half an LSB
    # of rounding), and close to them on the hold
    cols = read_csv(out / "signals.csv")
    for frames, signal, lsb, column in ((cmd, "SpeedSetpoint", 0.5, "omega_ref_rpm"),
                                        (seen["INV_STATUS"], "Speed", 0.5, "omega_rpm"),
                                        (seen["DCL_CMD"], "TorqueSetpoint", 1, "tl_Nm")):
        per_unit = 1000 if signal == "TorqueSetpoint" else 1                # mN·m, 1/min
        top = max(abs(f[signal]) for f in frames) / per_unit
        row_top = np.nanmax(np.abs(cols[column]))
        assert row_top - lsb / 2 / per_unit <= top <= row_top * 1.05 + lsb / per_unit, signal


def test_replay_check_reproduces_it_from_the_manifest(runs, capsys):
    _, out = runs["other"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["sources"]["mapping"]["text"] == OTHER.read_text()
    assert manifest["sources"]["dbc"]["text"] == (OTHER.parent / "other_bench.dbc").read_text()
    capsys.readouterr()
    assert main(["replay", "check", str(out / "frames.blf")]) == 0
    assert "identical" in capsys.readouterr().out
    # the same mapping given again changes nothing; another one is refused as config
    assert main(["replay", "check", str(out / "frames.blf"), "--mapping", str(OTHER)]) == 0
    capsys.readouterr()
    assert main(["replay", "check", str(out / "frames.blf"), "--mapping",
                 str(BENCH_MAPPING)]) == 1
    text = capsys.readouterr().out
    assert "cause: config" in text and "mapping" in text


def test_the_bound_is_the_dbcs(runs):
    """The bound above, against the DBC text: 0.1 rpm speeds on the bench DBC, 0.5 rpm on the
    other (its SpeedSetpoint and Speed signals)."""
    bench = cantools.database.load_file(str(BENCH_MAPPING.parent / "bench.dbc"))
    other = cantools.database.load_file(str(OTHER.parent / "other_bench.dbc"))
    lsb = [bench.get_message_by_name("HOST_CMD").get_signal_by_name("SpeedRef").scale,
           bench.get_message_by_name("DRIVE_FB").get_signal_by_name("ShaftSpeed").scale,
           other.get_message_by_name("INV_CMD").get_signal_by_name("SpeedSetpoint").scale,
           other.get_message_by_name("INV_STATUS").get_signal_by_name("Speed").scale]
    expected = rpm_to_rad_s(sum(lsb) / 2)
    assert speed_resolution(BENCH_MAPPING) + speed_resolution(OTHER) == \
        pytest.approx(expected, rel=1e-12)
    assert math.isfinite(expected) and expected > 0


def test_without_an_echo_a_silent_drive_is_still_lost_by_age(tmp_path):
    """The example bench has no tick echo, so only the age of its drive feedback can tell the
    host the drive has gone (docs/design/reception.md): silence it in RUN, the host faults
    within its link timeout."""
    from hil.bench.emulator import Emulator
    from hil.host.supervisor import Mode
    from hil.host.tick import HostTick
    from hil.session.config import open_session
    from hil.session.lockstep import run_sil

    (tmp_path / "ramp.yaml").write_text(CYCLE)
    session = open_session(cycle=str(tmp_path / "ramp.yaml"), mechanical=True, mapping=OTHER)
    s = session.settings
    host = HostTick(s, session.plant, session.cycle, session.scenario)
    emulator = Emulator(session.bench, s.dt, mapping=s.mapping)
    speed = next(b for b in s.mapping.drive if b.domain == "speed")
    drive_id = s.mapping.protocol.frame(speed.frame).frame_id
    silent_from = int(3.0 / s.dt)            # on the ramp, in RUN

    class SilentDrive:                       # the emulator, its drive mute from silent_from on
        counts = emulator.counts

        def handle(self, msg, k):
            return [f for f in emulator.handle(msg, k)
                    if k < silent_from or f.arbitration_id != drive_id]

        def release(self, k):
            return emulator.release(k)

    run_sil(host, SilentDrive(), int(6.0 / s.dt))
    assert host.mode is Mode.FAULT and "drive" in host.reason and "lost" in host.reason
    fault = next(k for k, text in host.events if "→ FAULT" in text)
    # the last answer (to command silent_from - 1) is drained at silent_from; lost once older
    # than the link timeout, one more tick for the supervisor's decision at most
    timeout = s.supervisor.link_timeout_ticks
    assert silent_from + timeout < fault <= silent_from + timeout + 2, (fault, silent_from)
