"""``hil busload``: worst-case CAN bus load of the cyclic schedule, refused above a limit."""

from __future__ import annotations

import argparse

from enps_drivers.busload import DEFAULT_LIMIT, check_bus_load
from hil.cli import add_mapping_argument, load_fraction, number
from hil.errors import ConfigError
from hil.host.config import HostFile


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "busload",
        description="Compute the worst-case load (bit stuffing included) of the cyclic frames of "
                    "drivers/bench.dbc at a host tick rate and bit rate; exit 2 above the limit.",
        epilog="example: hil busload --rate 1000 --bitrate 1000000   (about 42 %)",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rate", type=number(like=(HostFile, "rate_hz")), default=None, metavar="HZ",
                   help="host tick rate (default: the DBC's NominalTickRate)")
    # classic CAN: 1 Mbit/s at most (ISO 11898-1); 5 kbit/s the slowest rate controllers offer
    p.add_argument("-b", "--bitrate", type=number(int, ge=5000, le=1_000_000), default=None, metavar="B",
                   help="bit rate in bit/s (default: the DBC's Baudrate)")
    p.add_argument("--limit", type=load_fraction, default=DEFAULT_LIMIT,
                   help=f"largest acceptable load as a fraction (default {DEFAULT_LIMIT})")
    add_mapping_argument(p, "whose frames a run sends", "the bench DBC's cyclic frames")
    p.set_defaults(func=run)


def run(args) -> int:
    from enps_drivers.dbc import load_protocol
    from enps_drivers.mapping import load_mapping
    mapping = load_mapping(args.mapping) if args.mapping else None
    rate = args.rate if args.rate is not None else \
        (mapping.protocol if mapping else load_protocol()).nominal_tick_rate
    if rate is None:
        raise ConfigError("--rate", None, f"{mapping.protocol.path.name} has no NominalTickRate: "
                                          "give the host's tick rate")
    result = check_bus_load(rate, args.bitrate, args.limit, mapping=mapping)
    print("\n".join(result.lines()))
    return 0
