"""The one place a python-can bus is opened: from the command line's options, with receive
filters and one-line errors.

The command line (hil.cli.add_bus_arguments) gives python-can's own options (``-i``, ``-c``,
``-b``, ``--data-bitrate``, ``--fd``, ``--bus-kwargs``, as ``can.logger`` and ``can.viewer``
take them) and the shorthand ``--bus INTERFACE:CHANNEL[@BITRATE]`` for every python-can
interface, e.g. ``socketcan:vcan0``, ``socketcan:can0@1000000``, ``virtual:bench``,
``pcan:PCAN_USBBUS1@500000``, ``kvaser:0``, ``udp_multicast:239.74.163.2``,
``slcan:/dev/ttyACM0@115200`` (there the serial speed, as python-can's slcan reads it).
What they leave out, python-can's own configuration fills, as ``can.Bus`` does.

Receive filters for the IDs a node consumes are passed as ``can_filters``: the kernel applies them
on socketcan, python-can filters in software on interfaces without hardware filtering.

``udp_multicast`` is refused unless the process's network namespace holds only loopback: its
datagrams would otherwise leave through the machine's network interfaces.
"""

from __future__ import annotations

import errno
import socket
from dataclasses import dataclass, field
from typing import Iterable

import can

from enps_drivers.errors import BusError

STANDARD_MASK = 0x7FF


#: what a BusConfig names itself; --bus-kwargs carries any other keyword of the interface
BUS_KEYS = ("interface", "channel", "bitrate", "data_bitrate", "fd")
#: keywords a command sets itself, never taken from --bus-kwargs
OWN_KEYS = ("can_filters",)
#: the bit rate of classic CAN and of CAN FD's arbitration phase (ISO 11898-1: 1 Mbit/s at most)
BITRATE_RANGE = (1_000, 1_000_000)


@dataclass(frozen=True)
class BusConfig:
    """The bus as a command line gives it (None: not given). Whatever it leaves out,
    python-can's configuration fills as ``can.Bus`` does (see :func:`bus_settings`)."""
    interface: str | None = None
    channel: str | None = None
    bitrate: int | None = None
    data_bitrate: int | None = None
    fd: bool | None = None
    kwargs: dict = field(default_factory=dict)    # --bus-kwargs, a slcan spec's tty_baudrate

    @property
    def empty(self) -> bool:
        return all(getattr(self, k) is None for k in BUS_KEYS) and not self.kwargs

    def given(self) -> dict:
        own = {k: getattr(self, k) for k in BUS_KEYS if getattr(self, k) is not None}
        return {**self.kwargs, **own}


def parse_spec(spec: str) -> BusConfig:
    """``"socketcan:can0@500000"`` → interface socketcan, channel can0, bit rate 500000.

    slcan takes what follows ``@`` as its serial speed (``tty_baudrate``), as python-can's
    slcan interface reads its channel; its CAN bit rate is ``-b``. BusError if malformed."""
    text = spec.strip()
    interface, sep, rest = text.partition(":")
    if not interface or not sep:
        raise BusError(f"bus spec {spec!r}: expected INTERFACE:CHANNEL[@BITRATE], "
                       "e.g. socketcan:vcan0 or virtual:bench")
    channel, at, rate = rest.rpartition("@") if "@" in rest else (rest, "", "")
    if not at:
        return BusConfig(interface, channel or None)
    try:
        number = int(rate.replace("_", ""))
    except ValueError:
        raise BusError(f"bus spec {spec!r}: bit rate {rate!r} is not an integer") from None
    if interface == "slcan":
        if number <= 0:
            raise BusError(f"bus spec {spec!r}: serial speed must be positive")
        return BusConfig(interface, channel or None, kwargs={"tty_baudrate": number})
    low, high = BITRATE_RANGE
    if not low <= number <= high:
        raise BusError(f"bus spec {spec!r}: bit rate must be {low} to {high} bit/s")
    return BusConfig(interface, channel or None, number)


def bus_config(spec: str | None = None, *, interface: str | None = None,
               channel: str | None = None, bitrate: int | None = None,
               data_bitrate: int | None = None, fd: bool | None = None,
               bus_kwargs: dict | None = None) -> BusConfig:
    """The bus of a command line: the ``--bus`` shorthand, python-can's options, or both as
    long as they do not give the same thing twice (BusError naming both)."""
    bus_kwargs = dict(bus_kwargs or {})
    for key in bus_kwargs:
        if key in BUS_KEYS:
            flag = {"interface": "-i/--interface", "channel": "-c/--channel",
                    "bitrate": "-b/--bitrate"}.get(key, f"--{key.replace('_', '-')}")
            raise BusError(f"--bus-kwargs {key}=…: give it as {flag}")
        if key in OWN_KEYS:
            raise BusError(f"--bus-kwargs {key}=…: the command sets its own receive filters")
    base = parse_spec(spec) if spec is not None else BusConfig()
    given = {"-i/--interface": ("interface", interface), "-c/--channel": ("channel", channel),
             "-b/--bitrate": ("bitrate", bitrate)}
    for flag, (key, value) in given.items():
        if value is not None and getattr(base, key) is not None:
            what = "bit rate" if key == "bitrate" else key
            raise BusError(f"--bus {spec} and {flag} {value} both give the {what}; give one of them")
    for key in sorted(set(base.kwargs) & set(bus_kwargs)):
        raise BusError(f"--bus {spec} and --bus-kwargs {key}={bus_kwargs[key]} both give "
                       f"{key}; give one of them")
    return BusConfig(interface=interface if interface is not None else base.interface,
                     channel=channel if channel is not None else base.channel,
                     bitrate=bitrate if bitrate is not None else base.bitrate,
                     data_bitrate=data_bitrate, fd=fd, kwargs={**base.kwargs, **bus_kwargs})


def bus_settings(bus: str | BusConfig | dict | None) -> dict:
    """The keyword arguments of ``can.Bus`` for ``bus`` (a spec, a BusConfig, settings this
    function returned, or None), completed by python-can's configuration exactly as
    ``can.Bus`` completes its own:
    ``can.util.load_config`` (the ``[default]`` section of ``~/can.conf``, ``/etc/can.conf``,
    ``~/.can``, ``~/.canrc``; ``CAN_INTERFACE``, ``CAN_CHANNEL``, ``CAN_BITRATE``,
    ``CAN_CONFIG``), what the command line gives taking precedence.

    :raises hil.errors.BusError: nothing names an interface, an unknown one, a data bit rate
        without CAN FD, a configuration python-can refuses
    """
    config = _config(bus)
    if config.interface is not None and config.interface not in can.interfaces.VALID_INTERFACES:
        raise BusError(f"{describe(config.given())}: unknown CAN interface {config.interface!r} "
                       f"(python-can knows: {', '.join(sorted(can.interfaces.VALID_INTERFACES))})")
    try:
        settings = dict(can.util.load_config(config=config.given()))
    except can.CanInterfaceNotImplementedError as exc:
        if config.interface is None and not _configured_interface():
            raise BusError("no bus given (--bus SPEC, or -i INTERFACE -c CHANNEL) and python-can's "
                           "configuration names none (~/.canrc, CAN_INTERFACE)") from None
        raise BusError(f"python-can's configuration (~/.canrc, CAN_INTERFACE): {exc}") from None
    except (ValueError, TypeError) as exc:
        raise BusError(f"python-can's configuration (~/.canrc, CAN_*): {exc}") from None
    if settings.get("data_bitrate") is not None and not settings.get("fd"):
        raise BusError(f"{describe(settings)}: a data bit rate "
                       f"({settings['data_bitrate']}) needs CAN FD (--fd)")
    return settings


def _config(bus: str | BusConfig | dict | None) -> BusConfig:
    if isinstance(bus, BusConfig):
        return bus
    if isinstance(bus, dict):
        return BusConfig(**{k: bus.get(k) for k in BUS_KEYS},
                         kwargs={k: v for k, v in bus.items() if k not in BUS_KEYS + OWN_KEYS})
    return parse_spec(bus) if bus else BusConfig()


def _configured_interface() -> bool:
    """python-can's environment or files name an interface (possibly one it does not know)."""
    return bool(can.util.load_environment_config().get("interface")
                or can.util.load_file_config().get("interface")
                or can.util.load_file_config().get("bustype"))


def describe(settings: dict) -> str:
    """``INTERFACE:CHANNEL[@BITRATE]`` and what else the bus is opened with, for messages and
    run records (slcan: ``@`` is the serial speed, as in its spec)."""
    interface, channel = settings.get("interface"), settings.get("channel")
    text = f"{interface}:{channel if channel is not None else ''}"
    rest = {k: v for k, v in settings.items()
            if k not in ("interface", "channel", "can_filters") and v is not None}
    speed = rest.pop("tty_baudrate" if interface == "slcan" else "bitrate", None)
    if speed is not None:
        text += f"@{speed}"
    if rest.pop("fd", False):
        text += " fd"
    ordered = sorted(rest.items(), key=lambda kv: (kv[0] != "data_bitrate", kv[0]))
    return text + "".join(f" {k}={v}" for k, v in ordered)


def filters_for(receive_ids: Iterable[int]) -> list[dict]:
    """One exact-match 11-bit filter per ID (python-can ``can_filters`` format)."""
    return [{"can_id": i, "can_mask": STANDARD_MASK, "extended": False}
            for i in sorted(set(receive_ids))]


def open_bus(bus: str | BusConfig | dict | None, receive_ids: Iterable[int] = ()) -> can.BusABC:
    """Open ``bus`` (a spec, a BusConfig, bus_settings' dict, or None: python-can's
    configuration alone; see :func:`bus_settings`), filtered to ``receive_ids``. An empty ``receive_ids`` receives
    everything.

    :raises hil.errors.BusError: unknown interface, channel absent or down, vendor library
        missing, no CAN in this kernel, a malformed spec — one line naming what is wrong
    """
    settings = bus_settings(bus)
    where = describe(settings)
    interface, channel = settings["interface"], settings.get("channel")
    if interface == "udp_multicast":
        _require_loopback_only(where)
    receive_ids = tuple(receive_ids)
    if receive_ids:
        settings["can_filters"] = filters_for(receive_ids)
    try:
        return can.Bus(**settings)
    except Exception as exc:  # vendor back-ends raise OSError, NameError, ImportError, CanError...
        raise BusError(f"{where}: {_explain(interface, channel, exc)}") from exc

def _explain(interface: str, channel: str | None, exc: Exception) -> str:
    code = getattr(exc, "errno", None)
    if interface == "socketcan" and code == errno.EAFNOSUPPORT:
        return ("this kernel has no SocketCAN (AF_CAN); run inside tools/vcan or use another "
                "interface")
    if code == errno.ENODEV:
        return f"no such CAN interface {channel!r} (ip link add dev {channel} type vcan?)"
    if code == errno.ENETDOWN:
        return f"{channel} is down (ip link set up {channel})"
    if isinstance(exc, (NameError, ImportError, can.CanInterfaceNotImplementedError)) or \
            "library" in str(exc).lower() or "dll" in str(exc).lower():
        return f"{interface} vendor library missing or unusable: {_first_line(exc)}"
    return _first_line(exc)


def _first_line(exc: Exception) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _require_loopback_only(where: str) -> None:
    # if_nameindex() lists the interfaces of this process's own network namespace
    others = [name for _, name in socket.if_nameindex() if name != "lo"]
    if others:
        raise BusError(f"{where}: udp_multicast is allowed only in a network namespace that holds "
                       f"only loopback (unshare --net); this one also has {', '.join(others)}")
