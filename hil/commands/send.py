"""``hil send``: put one bench frame on a bus, encoded by the DBC (Counter and CRC filled)."""

from __future__ import annotations

import argparse
import time

from hil.cli import add_bus_arguments, add_mapping_argument, bus_from_args, number


def add_parser(sub) -> None:
    p = sub.add_parser(
        "send", help="send a DBC frame by signal values (Counter and CRC filled)",
        description="Encode FRAME from Signal=value pairs (DBC units, or a value-table name) "
                    "through the bench codec: the alive counter and the E2E CRC are filled, "
                    "signals not given are 0, an unknown signal or a value outside the DBC "
                    "range is refused before anything is sent.",
        epilog="example: hil send --bus socketcan:vcan0 BENCH_CTRL CommFault=SILENT "
               "CommTarget=DRIVE",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bus_arguments(p)
    p.add_argument("frame", metavar="FRAME", help="frame name from the DBC, e.g. HOST_CMD")
    p.add_argument("signals", metavar="Signal=value", nargs="*", help="signal values")
    p.add_argument("--count", type=number(int, ge=1, le=1_000_000), default=1, metavar="N",
                   help="send N frames, the counter advancing (default 1)")
    p.add_argument("--period", type=number(unit="s", ge=0, le=3600), default=0.1, metavar="S",
                   help="seconds between frames (default 0.1)")
    add_mapping_argument(p, "to encode by", "the bench DBC")
    p.set_defaults(func=run)


def run(args) -> int:
    from enps_drivers.bus import open_bus
    from enps_drivers.codec import Codec
    from hil.sender import FrameSender

    from enps_drivers.mapping import load_mapping

    bus_cfg = bus_from_args(args)
    protocol = load_mapping(args.mapping).protocol if args.mapping else None
    sender = FrameSender(Codec(protocol), args.frame, args.signals)
    first = sender.next()   # encoded before the bus opens: a bad value never reaches it
    with open_bus(bus_cfg) as bus:
        msg = first
        for i in range(args.count):
            if i:
                time.sleep(args.period)
                msg = sender.next()
            bus.send(msg)
    print(f"hil send: {args.count} × {sender.name} 0x{msg.arbitration_id:03X} "
          f"[{first.dlc}] {first.data.hex(' ')} ({sender.describe()})")
    return 0
