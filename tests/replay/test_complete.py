"""replay check says when a trace is not the whole run: exit 3 and one line naming the file and
what is wrong; ``--allow-partial`` checks what is there and says how much it was.

Every trace here is a real run's (conftest: ``hil sil --trace``), cut, converted or mixed by the
test. The numbers the check must report come from outside hil.replay: the BLF header and the
frames python-can's own readers get from the cut file, the run's frame count from python-can
reading the whole file, byte sizes from the file system.
"""

from __future__ import annotations

import gzip
import json
import math
import shutil

import can
import pytest
from can.io import blf as canblf

from enps_drivers.dbc import load_protocol
from hil.cli import main
from replay_helpers import RAMP, frames, write_candump

PROTOCOL = load_protocol()
HOST_CMD = PROTOCOL.frame("HOST_CMD").frame_id

INCOMPLETE = 3


def check_cli(capsys, trace, *extra) -> tuple[int, list[str]]:
    capsys.readouterr()
    code = main(["replay", "check", str(trace), *map(str, extra)])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    return code, captured.out.strip().splitlines()


def readable_frames(path) -> int:
    """Frames python-can reads from ``path`` before it stops or fails (a cut file)."""
    n = 0
    try:
        for _ in can.LogReader(str(path)):
            n += 1
    except Exception:      # the cut tail: whatever python-can raises there
        pass
    return n


def assert_incomplete(capsys, trace, *words, manifest=None):
    extra = ["--manifest", manifest] if manifest else []
    code, out = check_cli(capsys, trace, *extra)
    assert code == INCOMPLETE, out
    assert len(out) == 1 and out[0].startswith(f"{trace}: incomplete: "), out
    assert "identical" not in out[0] and "model change" not in out[0]
    for w in words:
        assert w in out[0], (w, out[0])
    return out[0]


def assert_partial(capsys, trace, read: int, total: int, manifest=None):
    """--allow-partial: exit 0 (the part is identical) and how much was checked."""
    extra = ["--manifest", manifest] if manifest else []
    code, out = check_cli(capsys, trace, "--allow-partial", *extra)
    assert code == 0, out
    assert "identical" in out[0]
    how = f"checked the first {read:,} of {total:,} frames ({math.floor(100 * read / total)} %)"
    assert any(how in line for line in out), (how, out)


def blf_header(path) -> dict:
    r = canblf.BLFReader(str(path))
    out = {"objects": r.object_count, "bytes": r.file_size}
    r.stop()
    return out


@pytest.fixture
def cut_dir(run, tmp_path):
    """A run directory to put a cut trace in, with the run's manifest beside it."""
    d = tmp_path / "cut"
    d.mkdir()
    shutil.copy(run / "manifest.json", d)
    return d


# -- the file says it is cut -----------------------------------------------------------------
def test_a_blf_cut_in_half_is_incomplete(run, tmp_path, capsys):
    # away from its manifest: the BLF's own header is all that says it is cut
    whole = (run / "frames.blf").read_bytes()
    cut = tmp_path / "alone" / "frames.blf"
    cut.parent.mkdir()
    cut.write_bytes(whole[:len(whole) // 2])
    header = blf_header(cut)
    assert header["bytes"] == len(whole)                # the header is the whole file's
    line = assert_incomplete(capsys, cut, f"{len(whole) // 2:,} of the {len(whole):,} bytes "
                                          f"its header counts", manifest=run / "manifest.json")
    assert "--allow-partial" in line
    read = readable_frames(cut)
    assert 0 < read < header["objects"]
    assert_partial(capsys, cut, read, header["objects"], manifest=run / "manifest.json")


def test_a_blf_cut_beside_its_manifest_is_incomplete(run, cut_dir, capsys):
    whole = (run / "frames.blf").read_bytes()
    (cut_dir / "frames.blf").write_bytes(whole[:len(whole) // 2])
    assert_incomplete(capsys, cut_dir / "frames.blf", f"of the {len(whole):,} bytes")


def test_a_blf_short_of_its_object_count_is_incomplete(run, cut_dir, capsys):
    # the header's file size made to agree with the cut: only the object count tells
    whole = (run / "frames.blf").read_bytes()
    cut = bytearray(whole[:len(whole) * 2 // 3])
    fields = list(canblf.FILE_HEADER_STRUCT.unpack_from(cut))
    fields[10] = len(cut)                                # file size (python-can's header layout)
    canblf.FILE_HEADER_STRUCT.pack_into(cut, 0, *fields)
    (cut_dir / "frames.blf").write_bytes(bytes(cut))
    objects = blf_header(cut_dir / "frames.blf")["objects"]
    read = readable_frames(cut_dir / "frames.blf")
    assert 0 < read < objects
    # whole objects read: the ones python-can yields (every object of this trace is a frame)
    assert_incomplete(capsys, cut_dir / "frames.blf", f"of the {objects:,} frames its header counts",
                      manifest=run / "manifest.json")


def test_an_unclosed_blf_cut_inside_a_frame_is_incomplete(run, cut_dir, capsys):
    # the header of a file its writer never closed (a crash): no size, no object count
    data = bytearray((run / "frames.blf").read_bytes())
    fields = list(canblf.FILE_HEADER_STRUCT.unpack_from(data))
    fields[10], fields[12] = canblf.FILE_HEADER_SIZE, 0
    canblf.FILE_HEADER_STRUCT.pack_into(data, 0, *fields)
    (cut_dir / "frames.blf").write_bytes(bytes(data[:len(data) // 2]))
    read = readable_frames(cut_dir / "frames.blf")
    assert_incomplete(capsys, cut_dir / "frames.blf", f"ends inside object {read + 1:,}",
                      manifest=run / "manifest.json")


def test_an_asc_cut_short_is_incomplete(run, cut_dir, capsys):
    msgs = frames(run / "frames.blf")
    asc = cut_dir / "frames.asc"
    with can.Logger(str(asc)) as log:
        for m in msgs:
            log.on_message_received(m)
    lines = asc.read_text().splitlines(keepends=True)
    asc.write_text("".join(lines[:len(lines) // 2]))   # cut at a line: every line left parses
    assert_incomplete(capsys, asc, "End TriggerBlock")
    # the total is the run's, from its manifest (this ASC is in the host's own order)
    assert_partial(capsys, asc, readable_frames(asc), len(msgs))


def test_a_gzip_log_cut_short_is_incomplete(run, cut_dir, capsys):
    msgs = frames(run / "frames.blf")
    log = cut_dir / "frames.log"
    write_candump(log, msgs)
    packed = gzip.compress(log.read_bytes())
    log.unlink()
    gz = cut_dir / "frames.log.gz"
    gz.write_bytes(packed[:len(packed) // 2])
    assert_incomplete(capsys, gz, "unreadable after frame")
    assert_partial(capsys, gz, readable_frames(gz), len(msgs))


def test_a_difference_in_a_partial_trace(run, cut_dir, capsys):
    # a command changed at tick 200 (recomputed otherwise), the trace cut after it: without
    # --allow-partial the cut is the verdict, with it the difference in the part (exit 1)
    from enps_drivers.codec import Codec
    fc = Codec().by_id[HOST_CMD]
    msgs = frames(run / "frames.blf")
    for m in msgs:
        if m.arbitration_id == HOST_CMD and fc.decode(bytes(m.data))["Tick"] == 200:
            v = fc.decode(bytes(m.data))
            v["SpeedRef"] += 12.3
            m.data = bytearray(fc.encode({k: x for k, x in v.items() if k != "CRC"}))
    log = cut_dir / "frames.log"
    write_candump(log, msgs)
    with open(log, "a") as f:
        f.write("(9.999000) can0 18")                  # a truncated last line
    assert_incomplete(capsys, log, "unreadable after frame")
    code, out = check_cli(capsys, log, "--allow-partial")
    assert code == 1 and "different at tick 200" in out[0], out
    assert any("partial" in line and "unreadable after frame" in line for line in out), out


def test_a_nan_timestamp_is_incomplete(run, cut_dir, capsys):
    msgs = frames(run / "frames.blf")
    bad = len(msgs) // 3
    msgs[bad].timestamp = math.nan
    log = cut_dir / "frames.log"
    write_candump(log, msgs)
    assert_incomplete(capsys, log, f"frame {bad + 1:,}", "nan")
    assert_partial(capsys, log, bad, len(msgs))


def test_frames_of_two_runs_are_incomplete(run, cut_dir, capsys):
    # the run's frames twice over: the second copy starts its clock again at 0
    msgs = frames(run / "frames.blf")
    assert msgs[-1].timestamp - msgs[0].timestamp > 1.0
    log = cut_dir / "frames.log"
    write_candump(log, msgs + frames(run / "frames.blf"))
    assert_incomplete(capsys, log, f"frame {len(msgs) + 1:,}", "back")
    assert_partial(capsys, log, len(msgs), len(msgs))


def test_a_lost_line_in_an_asc_is_found_by_the_runs_frame_count(run, cut_dir, capsys):
    # python-can's ASC reader skips a line it does not understand, so nothing in the file
    # tells; the manifest says how many frames the run wrote
    msgs = frames(run / "frames.blf")
    asc = cut_dir / "frames.asc"
    with can.Logger(str(asc)) as log:
        for m in msgs:
            log.on_message_received(m)
    lines = asc.read_text().splitlines(keepends=True)
    i = next(i for i in range(len(lines) // 2, len(lines)) if " Rx " in lines[i])
    lines[i] = "garbage where a frame was\n"
    asc.write_text("".join(lines))
    assert readable_frames(asc) == len(msgs) - 1
    assert_incomplete(capsys, asc, f"{len(msgs) - 1:,} of the {len(msgs):,} frames its run wrote")


# -- the run directory's files disagree --------------------------------------------------------
def short_sil(tmp_path, *args) -> int:
    (tmp_path / "ramp.yaml").write_text(RAMP)
    return main(["sil", "--cycle", str(tmp_path / "ramp.yaml"), "--mechanical", "--duration",
                 "0.5", "--no-figures", *map(str, args)])


def test_a_manifest_of_a_run_without_frames_beside_older_frames(run, tmp_path, capsys):
    # a run without --trace whose folder got an older run's frames (a run folder now refuses a
    # second run, so the files are put together by hand, as a copy would)
    new = tmp_path / "new"
    code = short_sil(tmp_path, "--out", new)
    assert code == 0
    capsys.readouterr()
    shutil.copy(run / "frames.blf", new / "frames.blf")
    assert_incomplete(capsys, new / "frames.blf", "manifest.json", "wrote no frames")


def test_frames_of_another_run_beside_the_manifest(run, tmp_path, capsys):
    other = tmp_path / "other"
    code = short_sil(tmp_path, "--trace", "--out", other)
    assert code == 0
    shutil.copy(other / "frames.blf", run / "frames.blf")
    size = (other / "frames.blf").stat().st_size
    wrote = json.loads((run / "manifest.json").read_text())["trace"]["bytes"]
    assert size != wrote
    assert_incomplete(capsys, run / "frames.blf", f"{size:,}", f"{wrote:,} bytes its run wrote")


def test_a_manifest_never_completed(run, capsys):
    m = json.loads((run / "manifest.json").read_text())
    m["completed"] = False                             # what a run that crashed leaves
    (run / "manifest.json").write_text(json.dumps(m))
    assert_incomplete(capsys, run / "frames.blf", "never completed")
    code, out = check_cli(capsys, run / "frames.blf", "--allow-partial")
    assert code == 0 and "identical" in out[0] and "never completed" in "\n".join(out)


def test_the_whole_run_is_complete(run, capsys):
    # the same checks pass the run's own directory untouched, and a conversion of its trace
    code, out = check_cli(capsys, run / "frames.blf")
    assert code == 0 and "incomplete" not in "\n".join(out) and "partial" not in "\n".join(out)
    asc = run / "frames.asc"
    with can.Logger(str(asc)) as log:
        for m in frames(run / "frames.blf"):
            log.on_message_received(m)
    code, out = check_cli(capsys, asc)
    assert code == 0 and "incomplete" not in "\n".join(out)
