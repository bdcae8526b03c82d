"""Open a python-can bus from one spec string, with receive filters and one-line errors.

Spec: ``INTERFACE:CHANNEL[@BITRATE]``, for every python-can interface, e.g. ``socketcan:vcan0``,
``socketcan:can0@1000000``, ``virtual:bench``, ``pcan:PCAN_USBBUS1@500000``, ``kvaser:0``,
``udp_multicast:239.74.163.2``. Without a spec, python-can's own configuration (``~/.canrc``,
``can.ini``, ``CAN_INTERFACE``/``CAN_CHANNEL``/``CAN_BITRATE``) decides.

Receive filters for the IDs a node consumes are passed as ``can_filters``: the kernel applies them
on socketcan, python-can filters in software on interfaces without hardware filtering.

``udp_multicast`` is refused unless the process's network namespace holds only loopback: its
datagrams would otherwise leave through the machine's network interfaces.
"""

from __future__ import annotations

import errno
import socket
from typing import Iterable

import can

from drivers.errors import BusError

STANDARD_MASK = 0x7FF


def parse_spec(spec: str) -> tuple[str, str | None, int | None]:
    """``"socketcan:can0@500000"`` → ``("socketcan", "can0", 500000)``; BusError if malformed."""
    text = spec.strip()
    interface, sep, rest = text.partition(":")
    if not interface or not sep:
        raise BusError(f"bus spec {spec!r}: expected INTERFACE:CHANNEL[@BITRATE], "
                       "e.g. socketcan:vcan0 or virtual:bench")
    channel, at, rate = rest.rpartition("@") if "@" in rest else (rest, "", "")
    bitrate = None
    if at:
        try:
            bitrate = int(rate.replace("_", ""))
        except ValueError:
            raise BusError(f"bus spec {spec!r}: bit rate {rate!r} is not an integer") from None
        if bitrate <= 0:
            raise BusError(f"bus spec {spec!r}: bit rate must be positive")
    return interface, channel or None, bitrate


def filters_for(receive_ids: Iterable[int]) -> list[dict]:
    """One exact-match 11-bit filter per ID (python-can ``can_filters`` format)."""
    return [{"can_id": i, "can_mask": STANDARD_MASK, "extended": False}
            for i in sorted(set(receive_ids))]


def open_bus(spec: str | None, receive_ids: Iterable[int] = ()) -> can.BusABC:
    """Open the bus described by ``spec`` (None: python-can's config), filtered to ``receive_ids``.

    An empty ``receive_ids`` receives everything.

    :raises hil.errors.BusError: unknown interface, channel absent or down, vendor library
        missing, no CAN in this kernel, a malformed spec — one line naming what is wrong
    """
    kwargs: dict = {}
    if spec is None:
        try:
            config = can.util.load_config()
        except Exception as exc:  # python-can raises CanInterfaceNotImplementedError for "None"
            raise BusError("no bus given (--bus) and python-can's configuration names none: "
                           f"{exc}") from None
        interface, channel, bitrate = config.get("interface"), config.get("channel"), \
            config.get("bitrate")
        where = f"python-can config ({interface}:{channel})"
    else:
        interface, channel, bitrate = parse_spec(spec)
        where = spec
    if interface not in can.interfaces.VALID_INTERFACES:
        raise BusError(f"{where}: unknown CAN interface {interface!r} (python-can knows: "
                       f"{', '.join(sorted(can.interfaces.VALID_INTERFACES))})")
    if interface == "udp_multicast":
        _require_loopback_only(where)
    if channel is not None:
        kwargs["channel"] = channel
    if bitrate is not None:
        kwargs["bitrate"] = bitrate
    receive_ids = tuple(receive_ids)
    if receive_ids:
        kwargs["can_filters"] = filters_for(receive_ids)
    try:
        return can.Bus(interface=interface, **kwargs)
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
