"""Where a run writes: one directory per run.

Without ``--out`` a run gets a new dated folder, ``runs/<UTC time>-<command>-<cycle>/`` (as
``candump -l`` names its logs); ``runs/latest`` points at the newest run folder under ``runs/``.
An ``--out`` that already holds files is refused: a new manifest beside an older run's frames,
figures and report makes ``replay check`` compare the wrong things. ``--overwrite`` clears it
first, deleting only the files a run writes, and only when it holds nothing else.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from fnmatch import fnmatch
from pathlib import Path

from hil.errors import ConfigError

RUNS = Path("runs")
LATEST = "latest"
# what sil, run and demo write (the report and figures included): all --overwrite may delete
RUN_FILES = ("manifest.json", ".manifest.json.tmp", "summary.json", "signals.csv", "timing.csv",
             "frames.blf", "frames.asc", "frames.log", "checkpoints.jsonl", "report.html", "*.png")


def add_out_arguments(parser: argparse.ArgumentParser, command: str) -> None:
    """``--out`` and ``--overwrite``, spelled once for sil, run and demo."""
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help=f"run directory, new or empty (default: a new "
                             f"runs/<UTC time>-{command}-<cycle>/; runs/latest points at it)")
    parser.add_argument("--overwrite", action="store_true",
                        help="first delete the files an earlier run wrote in --out")


def add_checkpoint_argument(parser: argparse.ArgumentParser) -> None:
    """``--checkpoint-every S`` (the host profile's record.checkpoint_every_s otherwise)."""
    from hil.cli import number
    parser.add_argument("--checkpoint-every", type=number(unit="s", ge=0, le=86_400), default=None,
                        metavar="S", help="write the host's state beside the trace every S seconds "
                                          "(checkpoints.jsonl; 0: none; default: the host "
                                          "profile's record.checkpoint_every_s, 60 s)")


def checkpoint_ticks(settings, every_s: float | None) -> int:
    """Ticks between checkpoints: ``--checkpoint-every`` if given, else the profile's."""
    if every_s is None:
        return settings.checkpoint_every
    return max(1, round(every_s / settings.dt)) if every_s > 0 else 0


def run_folder(out: Path | None, command: str, cycle: str, overwrite: bool = False) -> Path:
    """The directory a run of ``command`` on ``cycle`` is to write, checked (and cleared with
    ``overwrite``) but not created: :func:`create_run_folder` does that when the run starts.

    :raises ConfigError: ``out`` is not a directory, is not empty (without ``overwrite``), holds
        what no run writes (with it), or cannot be cleared
    """
    if out is None:
        return _dated(RUNS, command, cycle)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(out, "--out", "not a directory")
    entries = sorted(out.iterdir()) if out.is_dir() else []
    if entries and not overwrite:
        raise ConfigError(out, "--out", "not empty (a run directory holds one run): give a new "
                                        "--out, or --overwrite to clear it")
    if entries:
        _clear(out, entries)
    return out


def create_run_folder(path: Path) -> Path:
    """Create ``path`` (and its parents); under ``runs/``, point ``runs/latest`` at it.

    :raises ConfigError: it cannot be created
    """
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(path, None, f"cannot create the run directory: {exc.strerror or exc}") from None
    if path.name != LATEST and path.resolve().parent == RUNS.resolve():
        point_latest(path.parent, path.name)
    return path


def point_latest(runs: Path, name: str) -> None:
    """Make ``runs/latest`` a symlink to ``name``, replaced in one step (never missing)."""
    tmp = runs / f".{LATEST}.{os.getpid()}"
    try:
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(name, target_is_directory=True)
        os.replace(tmp, runs / LATEST)
    except OSError as exc:   # a directory of that name, a file system without symlinks
        tmp.unlink(missing_ok=True)
        print(f"hil: {runs / LATEST}: not updated ({exc.strerror or exc})", file=sys.stderr)


def _clear(out: Path, entries: list[Path]) -> None:
    """Delete an earlier run's files, all or nothing: nothing if anything else is there."""
    foreign = [p.name for p in entries
               if (p.is_dir() and not p.is_symlink())
               or not any(fnmatch(p.name, pattern) for pattern in RUN_FILES)]
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise ConfigError(out, "--overwrite", f"holds what no run writes ({shown}): not clearing it")
    for p in entries:
        try:
            p.unlink()          # a symlink goes, never what it points at
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise ConfigError(p, "--overwrite", f"cannot delete: {exc.strerror or exc}") from None


def _dated(runs: Path, command: str, cycle: str) -> Path:
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    base = name = f"{stamp}-{command}-{re.sub(r'[^A-Za-z0-9_.-]+', '_', cycle)}"
    n = 1
    while (runs / name).exists() or (runs / name).is_symlink():   # two runs in one second
        n += 1
        name = f"{base}-{n}"
    return runs / name
