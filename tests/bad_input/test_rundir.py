"""A run directory is one run: an --out that holds files, is a file, or cannot be written is
refused before the run starts (one line, exit 2), and nothing reaches the bench."""

import os
import shutil
import subprocess
from contextlib import contextmanager

import can
import pytest

COMMANDS = {
    "sil": ["sil", "--duration", "1", "--mechanical", "--no-figures"],
    "run": ["run", "--bus", "virtual:hil-rundir-bad", "--duration", "1", "--no-rt"],
    "demo": ["demo", "--duration", "1", "--no-rt"],
}


@pytest.mark.parametrize("command", COMMANDS)
def test_a_non_empty_out_is_refused_and_left_as_it_was(fails, tmp_path, command):
    out = tmp_path / "old"
    out.mkdir()
    (out / "frames.blf").write_bytes(b"an earlier run's frames")
    fails(COMMANDS[command] + ["--out", out], str(out), "--out", "not empty", "--overwrite")
    assert [p.name for p in out.iterdir()] == ["frames.blf"]
    assert (out / "frames.blf").read_bytes() == b"an earlier run's frames"


def test_an_out_that_is_a_file_is_refused(fails, tmp_path):
    out = tmp_path / "file"
    out.write_text("not a directory")
    fails(COMMANDS["sil"] + ["--out", out], str(out), "not a directory")


def test_overwrite_clears_nothing_when_the_folder_holds_what_no_run_writes(fails, tmp_path):
    out = tmp_path / "mixed"
    out.mkdir()
    (out / "manifest.json").write_text("{}")
    (out / "notes.txt").write_text("mine")
    (out / "data").mkdir()
    fails(COMMANDS["sil"] + ["--out", out, "--overwrite"], "--overwrite", "notes.txt", "data",
          "not clearing")
    assert sorted(p.name for p in out.iterdir()) == ["data", "manifest.json", "notes.txt"]
    # a directory is never a run's, whatever its name
    (out / "notes.txt").unlink()
    (out / "data").rmdir()
    (out / "figure.png").mkdir()
    fails(COMMANDS["sil"] + ["--out", out, "--overwrite"], "figure.png")
    assert (out / "figure.png").is_dir() and (out / "manifest.json").exists()


@contextmanager
def read_only(path):
    """``path`` made unwritable, for root too (immutable attribute) or by its mode."""
    if os.geteuid() == 0:
        if not shutil.which("chattr") or subprocess.run(["chattr", "+i", str(path)]).returncode:
            pytest.skip("root, and no immutable attribute here to make a directory read-only")
        try:
            yield path
        finally:
            subprocess.run(["chattr", "-i", str(path)], check=True)
    else:
        path.chmod(0o555)
        try:
            yield path
        finally:
            path.chmod(0o755)


@pytest.mark.parametrize("command", COMMANDS)
def test_a_read_only_out_is_refused_before_anything_is_sent(fails, tmp_path, command):
    out = tmp_path / "ro"
    out.mkdir()
    with can.Bus(interface="virtual", channel="hil-rundir-bad") as bench, read_only(out):
        fails(COMMANDS[command] + ["--out", out], str(out), "cannot write")
        fails(COMMANDS[command] + ["--out", out / "new"], str(out / "new"), "cannot create")
        assert bench.recv(timeout=0.05) is None       # not one frame reached the bench
    assert list(out.iterdir()) == []
