"""``hil monitor``: live decoded view of the bench traffic, usable beside any run."""

from __future__ import annotations

import argparse
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from hil.cli import add_bus_arguments, add_mapping_argument, bus_from_args, duration_s

KEYS = "space or p: pause/resume the table (frames are still counted and recorded); r: raw bytes; q: quit"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "monitor",
        description="Decode every bench frame with the DBC: latest values in DBC units and "
                    "value-table names, rate and age of each frame, bad frames by class, bus "
                    f"load. Listen-only: sends nothing. Keys in a terminal: {KEYS}.",
        epilog="examples:\n  hil monitor --bus socketcan:vcan0\n"
               "  hil monitor -i socketcan -c can0 --filter HOST_CMD 180:7F0 --raw -l",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bus_arguments(p)
    p.add_argument("--filter", nargs="+", action="extend", default=[], metavar="ID",
                   help="show (and record) only these: ID:MASK or ID~MASK in hex as candump and "
                        "python-can take them, an ID in hex, or a DBC frame name")
    p.add_argument("--raw", action="store_true", help="show each frame's last payload bytes")
    p.add_argument("-l", "--log", action="store_true",
                   help="record the frames to candump-YYYY-MM-DD_HHMMSS.log, as candump -l")
    p.add_argument("--log-file", type=Path, default=None, metavar="FILE",
                   help="record the frames to FILE (candump's log format)")
    p.add_argument("--duration", type=duration_s, default=None, metavar="S",
                   help="stop after S seconds (a day at most)")
    add_mapping_argument(p, "to decode by", "the bench DBC")
    p.set_defaults(func=run)


def table(view, now: float, raw: bool = False, recording: Path | None = None):
    from rich.table import Table

    state = "PAUSED — " if view.paused_rows is not None else ""
    t = Table(title=f"{state}bench traffic — {view.frames:,} frames, bus load "
                    f"{100 * view.bus_load(now):.1f} %", expand=True)
    for col in ("frame", "ID", "Hz", "age", "bad", "latest good values (DBC units)") + \
            (("last bytes",) if raw else ()):
        t.add_column(col, overflow="fold")
    for row in view.rows(now, raw):
        t.add_row(*row)
    rejected = view.rejected()
    t.caption = "rejected: " + (", ".join(f"{k} {v}" for k, v in rejected.items()) if rejected else "none") \
        + (f"; recording to {recording}" if recording else "")
    return t


def log_path(args) -> Path | None:
    if args.log_file is not None:
        return args.log_file
    if args.log:
        return Path(time.strftime("candump-%Y-%m-%d_%H%M%S.log"))
    return None


def run(args) -> int:
    # imported here, not at the top: `hil monitor --help` should not pay for them
    from rich.console import Console
    from rich.live import Live

    from enps_drivers.bus import bus_settings, open_bus
    from enps_drivers.mapping import load_mapping
    from hil.errors import ConfigError
    from hil.monitor import TrafficView, parse_filter

    settings = bus_settings(bus_from_args(args))
    try:
        filters = [parse_filter(f) for f in args.filter]
    except ValueError as exc:
        raise ConfigError("command line", "--filter", str(exc)) from None
    protocol = load_mapping(args.mapping).protocol if args.mapping else None
    view = TrafficView(settings.get("bitrate"), filters, protocol)
    path = log_path(args)
    console = Console(stderr=False)
    raw = args.raw
    with open_bus(settings) as bus, _recorder(path, settings) as record, _keys() as keys:
        t0 = time.monotonic()
        live = Live(table(view, t0, raw, path), console=console, auto_refresh=False) \
            if console.is_terminal else None
        try:
            if live:
                live.start()
            last_draw = 0.0
            while args.duration is None or time.monotonic() - t0 < args.duration:
                msg = bus.recv(timeout=0.05)
                now = time.monotonic()
                if msg is not None and view.add(msg, now) is not None and record:
                    record(msg)
                key = keys()
                if key == "q":
                    break
                if key in (" ", "p"):
                    view.resume() if view.paused_rows is not None else view.pause(now, raw)
                elif key == "r":
                    raw = not raw
                    view.resume()
                if live and (key or now - last_draw > 0.25):
                    live.update(table(view, now, raw, path), refresh=True)
                    last_draw = now
        except KeyboardInterrupt:
            pass
        finally:
            if live:
                live.stop()
    if not console.is_terminal:
        view.resume()
        console.print(table(view, time.monotonic(), raw, path))
    return 0


@contextmanager
def _recorder(path: Path | None, settings: dict):
    """candump's log format through python-can's writer (each line names the channel)."""
    if path is None:
        yield None
        return
    from can.io.canutils import CanutilsLogWriter

    from hil.errors import ConfigError
    try:
        writer = CanutilsLogWriter(path, channel=str(settings.get("channel") or "can0"))
    except OSError as exc:
        raise ConfigError(path, None, f"cannot write: {exc.strerror or exc}") from None
    try:
        yield writer.on_message_received
    finally:
        writer.stop()


@contextmanager
def _keys():
    """A function returning the key pressed since the last call ('' none); stdin in cbreak
    mode while the block runs, when it is a terminal."""
    if not sys.stdin.isatty():
        yield lambda: ""
        return
    import select
    import termios
    import tty

    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    tty.setcbreak(fd)
    try:
        yield lambda: sys.stdin.read(1).lower() if select.select([fd], [], [], 0)[0] else ""
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
