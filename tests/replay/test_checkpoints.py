"""Checkpoints: a restored host steps bit for bit like the one it was saved from; replay check
from a checkpoint and in segments gives the sequential check's result."""

from __future__ import annotations

import json
import math
import shutil
import struct
from pathlib import Path

import pytest
from replay_helpers import FAULT, RAMP, frames

from hil.bench.emulator import Emulator
from hil.cli import main
from hil.host.checkpoint import read_checkpoints
from hil.host.inputs import Input, Kind
from hil.host.reasons import Reason
from hil.host.state import StateError, first_difference, restore, save
from hil.host.tick import HostTick
from hil.lab.bench_replay_parallel import plant, rewrite_run
from hil.replay.check import check
from hil.replay.segments import check_segments, from_time
from hil.session.config import open_session

EVERY_S = 0.25


@pytest.fixture(scope="module")
def ramp(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("cp")
    (d / "ramp.yaml").write_text(RAMP)
    (d / "fault.yaml").write_text(FAULT)
    return d


@pytest.fixture(scope="module")
def recorded(ramp) -> Path:
    """A 1.5 s sil run with a checkpoint every 0.25 s (the open phase at 0.8 s among them)."""
    out = ramp / "run"
    assert main(["sil", "--cycle", str(ramp / "ramp.yaml"), "--scenario", str(ramp / "fault.yaml"),
                 "--mechanical", "--trace", "--duration", "1.5", "--checkpoint-every",
                 str(EVERY_S), "--out", str(out), "--no-figures"]) == 0
    return out


def session(ramp):
    return open_session(cycle=str(ramp / "ramp.yaml"), scenario=str(ramp / "fault.yaml"),
                        duration=1.5, mechanical=True)


def lockstep(s, host, emulator, ticks: range, to_host: list, inputs: dict):
    """Step ``host`` and ``emulator`` as hil.session.lockstep does (one tick of loop delay); yields each
    tick's output frames and signals row, and leaves the next drain in ``to_host``."""
    for k in ticks:
        out = host.step(k, to_host, inputs.get(k, ()))
        answers = []
        for m in out.frames:
            answers += emulator.handle(m, k)
        answers += emulator.release(k)
        to_host[:] = answers
        yield [(m.arbitration_id, bytes(m.data)) for m in out.frames], out.row


def _same_rows(a, b) -> bool:
    """Rows equal bit for bit (nan equal to nan)."""
    return len(a) == len(b) and all(
        struct.pack("<d", x) == struct.pack("<d", y) if isinstance(x, float) else x == y
        for x, y in zip(a, b))


def test_a_restored_host_steps_bit_for_bit_like_the_uninterrupted_one(ramp):
    """Run N ticks, save, restore into a host rebuilt from the profiles, run M more on the
    same frames: every frame, row and the whole state equal the uninterrupted host's."""
    s = session(ramp)
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=1.5)
    emu = Emulator(s.bench, s.settings.dt, accept_bench_ctrl=True)
    # operator inputs before the checkpoint: live parameters that replace the settings, the
    # resistance factor and the cycle's clock (state the walker must find)
    inputs = {300: (Input(Kind.PARAM, Reason.NONE, "", "sea_margin", 1.2),),
              400: (Input(Kind.PARAM, Reason.NONE, "", "derivative_tau_s", 0.01),),
              450: (Input(Kind.PARAM, Reason.NONE, "", "time_scale", 1.5),)}
    to_host: list = []
    n, m = 700, 600        # the checkpoint before the open phase (0.8 s), M past it
    for _ in lockstep(s, host, emu, range(n), to_host, inputs):
        pass
    tree = json.loads(json.dumps(save(host)))      # through the file's JSON
    again = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=1.5)
    restore(again, tree)
    assert save(again) == tree
    frames = 0
    for k in range(n, n + m):
        drained = list(to_host)
        a = host.step(k, drained, inputs.get(k, ()))
        b = again.step(k, drained, inputs.get(k, ()))
        assert [(f.arbitration_id, bytes(f.data)) for f in a.frames] == \
            [(f.arbitration_id, bytes(f.data)) for f in b.frames], k
        assert (a.row is None) == (b.row is None) and (a.row is None or _same_rows(a.row, b.row)), k
        frames += len(a.frames)
        answers = []
        for f in a.frames:
            answers += emu.handle(f, k)
        to_host[:] = answers + emu.release(k)
    assert first_difference(save(host), save(again)) is None
    # after the checkpoint: the open phase, and the cycle (its clock 1.5× fast) ending
    later = [text for k, text in host.events if k >= n]
    assert any(t.startswith("inject: open-phase mask") for t in later), later
    assert any(t.startswith("RUN → STOPPING") for t in later), later
    assert host.live["derivative_tau_s"] == 0.01 == again.live["derivative_tau_s"]
    assert frames > 2 * m


def test_one_field_restored_wrong_is_caught(ramp):
    """The same comparison fails when one field is off by one ulp after the restore."""
    s = session(ramp)
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=1.5)
    emu = Emulator(s.bench, s.settings.dt, accept_bench_ctrl=True)
    to_host: list = []
    for _ in lockstep(s, host, emu, range(700), to_host, {}):
        pass
    again = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=1.5)
    restore(again, save(host))
    again.vs = math.nextafter(again.vs, math.inf)
    assert first_difference(save(host), save(again)) == "host.vs"
    differ = None
    for k in range(700, 1300):
        drained = list(to_host)
        a, b = host.step(k, drained), again.step(k, drained)
        if a.row is not None and not _same_rows(a.row, b.row):
            differ = k
            break
        answers = []
        for f in a.frames:
            answers += emu.handle(f, k)
        to_host[:] = answers + emu.release(k)
    assert differ is not None


def test_floats_are_kept_bit_for_bit(ramp):
    s = session(ramp)
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=1.5)
    values = [-0.0, math.inf, -math.inf, 5e-324, 0.1 + 0.2, 1e308]
    host.vs = values
    again = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=1.5)
    restore(again, json.loads(json.dumps(save(host))))
    assert [struct.pack("<d", x) for x in again.vs] == [struct.pack("<d", x) for x in values]
    host.vs = math.nan
    restore(again, save(host))
    assert math.isnan(again.vs)


def test_a_tree_of_other_code_is_refused_by_path(ramp):
    s = session(ramp)
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=1.5)
    tree = save(host)
    del tree["a"]["supervisor"]["a"]["settled"]
    with pytest.raises(StateError, match=r"host\.supervisor\.settled"):
        restore(HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=1.5), tree)
    tree = save(host)
    tree["a"]["vs"] = {"obj": "os:stat_result", "a": {}}
    with pytest.raises(StateError, match="not one of this program's"):
        restore(host, tree)


def test_an_object_the_walker_does_not_know_is_refused_by_path(ramp):
    s = session(ramp)
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=1.5)
    host.extra = Path("somewhere")
    with pytest.raises(StateError, match=r"host\.extra"):
        save(host)


def test_the_run_writes_its_checkpoints_beside_the_trace_and_lists_them(recorded):
    m = json.loads((recorded / "manifest.json").read_text())
    cps = read_checkpoints(recorded / m["checkpoints"]["file"])
    rate = m["rate_hz"]
    assert [c.tick for c in cps] == [round(i * EVERY_S * rate) for i in range(1, len(cps) + 1)]
    assert len(cps) == m["checkpoints"]["count"] == m["ticks"] // round(EVERY_S * rate)
    assert all(0 < a.frames < b.frames < m["trace"]["frames"] for a, b in zip(cps, cps[1:]))


def test_segments_give_the_sequential_result_and_each_end_state_is_the_next_checkpoint(recorded):
    whole = check(recorded / "frames.blf")
    cps = read_checkpoints(recorded / "checkpoints.jsonl")
    bounds = [None, *cps, None]
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b is not None:
            r = check(recorded / "frames.blf", start=a, stop=b)
            assert r.identical and r.end_differs == "", (a and a.tick, r.lines())
    seg = check_segments(recorded / "frames.blf")
    assert seg.segments == len(cps) + 1
    assert (seg.status, seg.ticks, seg.compared, seg.counts.frames, seg.final_mode) == \
        (whole.status, whole.ticks, whole.compared, whole.counts.frames, whole.final_mode) == \
        (0, whole.ticks, whole.compared, whole.counts.frames, "SAFE")
    assert vars(seg.groups) == vars(whole.groups)
    assert seg.reception == whole.reception


def test_a_checkpoint_that_is_not_the_recomputed_state_is_not_trusted(recorded, tmp_path):
    """A checkpoint edited after the run: the segment before it ends in another state, so the
    check goes on from the recomputed state and still equals the sequential one."""
    run = tmp_path / "run"
    shutil.copytree(recorded, run)
    lines = (run / "checkpoints.jsonl").read_text().splitlines()
    cp = json.loads(lines[2])
    cp["state"]["a"]["vs"] = {"f": (float.fromhex(cp["state"]["a"]["vs"]["f"]) + 1.0).hex()}
    lines[2] = json.dumps(cp)
    (run / "checkpoints.jsonl").write_text("\n".join(lines) + "\n")
    seg = check_segments(run / "frames.blf")
    whole = check(run / "frames.blf")
    assert (seg.status, seg.ticks, seg.compared) == (whole.status, whole.ticks, whole.compared)
    assert any(f"tick {cp['tick']:,} is not its checkpoint's (first at host.vs)" in n
               for n in seg.notes), seg.notes
    # --from that checkpoint starts from the edited state: the ship's speed is 1 m/s off
    res = from_time(run / "frames.blf", cp["t_s"])
    assert res.status == 1 and res.first.tick >= cp["tick"]


def test_a_planted_divergence_is_found_at_its_tick_from_its_checkpoint(recorded, tmp_path):
    planted = tmp_path / "planted"
    tick = plant(recorded, planted, 1.3)
    cps = read_checkpoints(planted / "checkpoints.jsonl")
    before = max(c.tick for c in cps if c.tick <= tick)
    whole = check(planted / "frames.blf")
    assert whole.status == 1 and whole.first.tick == tick
    frm = from_time(planted / "frames.blf", before / 1000 + 1e-9)
    assert frm.status == 1 and frm.first.tick == tick and frm.start.tick == before
    assert frm.ticks == whole.ticks - before
    seg = check_segments(planted / "frames.blf")
    assert (seg.status, seg.first.tick, seg.ticks, seg.compared) == \
        (1, tick, whole.ticks, whole.compared)
    # from a checkpoint after it the part checked is identical
    after = min(c for c in (c.tick for c in cps) if c > tick)
    assert from_time(planted / "frames.blf", after / 1000).status == 0


def test_rewriting_a_run_unchanged_keeps_it_identical_in_segments(recorded, tmp_path):
    """The planting tool alone (no edit) changes nothing a check sees."""
    copy = tmp_path / "copy"
    rewrite_run(recorded, copy)
    a, b = check(recorded / "frames.blf"), check_segments(copy / "frames.blf")
    assert (b.status, b.ticks, b.compared) == (0, a.ticks, a.compared)
    assert "not its checkpoint's" not in " ".join(b.notes)


@pytest.mark.slow
def test_on_a_local_cluster_the_result_is_the_sequential_one(recorded, tmp_path):
    pytest.importorskip("dask.distributed")
    planted = tmp_path / "planted"
    tick = plant(recorded, planted, 1.1)
    whole = check(planted / "frames.blf")
    seg = check_segments(planted / "frames.blf", workers=2)
    assert (seg.status, seg.first.tick, seg.ticks, seg.compared, vars(seg.groups)) == \
        (1, tick, whole.ticks, whole.compared, vars(whole.groups))


def test_a_library_is_one_table_with_the_worst_status(recorded, tmp_path, capsys):
    planted = tmp_path / "planted"
    tick = plant(recorded, planted, 1.1)
    (tmp_path / "empty").mkdir()
    code = main(["replay", "check", str(recorded), str(planted), str(tmp_path / "empty")])
    out = capsys.readouterr().out.splitlines()
    assert code == 2
    assert out[0].split()[:2] == ["run", "verdict"]
    rows = {line.split()[0]: line for line in out[1:]}
    assert "identical" in rows[str(recorded)]
    assert f"different at tick {tick:,}" in rows[str(planted)]
    assert "bad input" in rows[str(tmp_path / "empty")]
    sent = sum(not m.is_rx for m in frames(recorded / "frames.blf"))   # read by python-can
    assert f" {sent:,} " in rows[str(recorded)]


@pytest.mark.parametrize("fmt", ["blf", "log"])
def test_hil_run_writes_checkpoints_that_chain(tmp_path, fmt):
    """A real-time host over a virtual bus: its checkpoints hold the state the replayed host
    has at each of them (the segments prove it), in a BLF (sought) and a candump log (read
    past)."""
    from enps_drivers.bus import open_bus
    from enps_drivers.host import HostDrivers
    from hil.bench.process import poll
    from hil.session.realtime import host_receive_ids, run_host

    s = open_session(cycle="maneuver_120s", duration=1.0, mechanical=True)
    emu = Emulator(s.bench, s.settings.dt, accept_bench_ctrl=True)
    with open_bus("virtual:cp-run") as bench_bus, \
            open_bus("virtual:cp-run", host_receive_ids(HostDrivers())) as host_bus:
        run_host(s, host_bus, tmp_path, bus_spec="virtual", bitrate=None, realtime=False,
                 status=False, peer=lambda n: poll(emu, bench_bus, n), checkpoint_every=200,
                 frames_format=fmt)
    m = json.loads((tmp_path / "manifest.json").read_text())
    assert m["checkpoints"]["count"] == len(read_checkpoints(tmp_path / "checkpoints.jsonl")) >= 4
    trace = tmp_path / f"frames.{fmt}"
    seg, whole = check_segments(trace), check(trace)
    assert seg.segments == m["checkpoints"]["count"] + 1
    assert (seg.status, seg.ticks, seg.compared) == (0, whole.ticks, whole.compared)
    assert not any("not its checkpoint's" in n for n in seg.notes), seg.notes

