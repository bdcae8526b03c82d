"""``hil monitor``: live decoded view of the bench traffic, usable beside any run."""

from __future__ import annotations

import argparse
import sys
import time

from hil.cli import add_bus_argument, add_mapping_argument, duration_s


def add_parser(sub) -> None:
    p = sub.add_parser(
        "monitor",
        description="Decode every bench frame with the DBC: latest values, frame rates, "
                    "bad-frame counts by class and bus load. Listen-only: sends nothing.",
        epilog="example: hil monitor --bus socketcan:vcan0",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bus_argument(p)
    p.add_argument("--duration", type=duration_s, default=None, metavar="S",
                   help="stop after S seconds (a day at most)")
    add_mapping_argument(p, "to decode by", "the bench DBC")
    p.set_defaults(func=run)


def table(view: TrafficView, now: float) -> Table:
    from rich.table import Table

    t = Table(title=f"bench traffic — {view.frames:,} frames, bus load {100 * view.bus_load(now):.1f} %",
              expand=True)
    for col in ("frame", "Hz", "bad", "latest good values (DBC units)"):
        t.add_column(col, overflow="fold")
    for row in view.rows(now):
        t.add_row(*row)
    rejected = view.rejected()
    t.caption = "rejected: " + (", ".join(f"{k} {v}" for k, v in rejected.items()) if rejected else "none")
    return t


def run(args) -> int:
    # imported here, not at the top: `hil monitor --help` should not pay for them
    from rich.console import Console
    from rich.live import Live

    from drivers.bus import open_bus, parse_spec
    from drivers.mapping import load_mapping
    from hil.monitor import TrafficView

    bitrate = parse_spec(args.bus)[2] if args.bus else None
    view = TrafficView(bitrate, load_mapping(args.mapping).protocol if args.mapping else None)
    console = Console(stderr=False)
    t0 = time.monotonic()
    with open_bus(args.bus) as bus:
        live = Live(table(view, t0), console=console, refresh_per_second=4,
                    auto_refresh=False) if console.is_terminal else None
        try:
            if live:
                live.start()
            last_draw = 0.0
            while args.duration is None or time.monotonic() - t0 < args.duration:
                msg = bus.recv(timeout=0.05)
                now = time.monotonic()
                if msg is not None:
                    view.add(msg, now)
                if live and now - last_draw > 0.25:
                    live.update(table(view, now), refresh=True)
                    last_draw = now
        except KeyboardInterrupt:
            pass
        finally:
            if live:
                live.stop()
    if not console.is_terminal:
        console.print(table(view, time.monotonic()))
    return 0
