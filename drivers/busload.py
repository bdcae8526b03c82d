"""Worst-case bus load of the cyclic schedule, from the DBC.

A classic CAN data frame with an 11-bit identifier and ``s`` data bytes takes at most

    47 + 8·s + floor((34 + 8·s − 1) / 4)   bits

on the wire: 34 bits subject to stuffing in the header and CRC fields plus 8·s data bits, 13 bits
of CRC delimiter, ACK, end of frame and interframe space that are never stuffed, and at most one
stuff bit per 4 stuffable bits after the first (Davis, Burns, Bril, Lukkien, "Controller Area
Network (CAN) schedulability analysis: Refuted, revisited and revised", Real-Time Systems 35,
239–272, 2007, §3, C_m with g = 34). 135 bits for 8 data bytes.

Each cyclic frame (``CycleTicks`` > 0) is sent once every ``CycleTicks`` host ticks; event frames
(ESTOP, BENCH_CTRL, and VERSION_REQ with its two answers, sent by ``hil check`` at bring-up and
never during a run) are left out of the steady-state load.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from enps_drivers.errors import ConfigError

if TYPE_CHECKING:
    from enps_drivers.dbc import FrameSpec, Protocol

DEFAULT_LIMIT = 0.7


def frame_bits(dlc: int, extended: bool = False) -> int:
    """Worst-case length in bits of one classic data frame (Davis et al. 2007)."""
    if not 0 <= dlc <= 8:
        raise ValueError("classic CAN carries 0..8 data bytes")
    g = 54 if extended else 34
    return g + 8 * dlc + 13 + (g + 8 * dlc - 1) // 4


@dataclass(frozen=True)
class BusLoad:
    rate_hz: float
    bitrate: int
    bits_per_tick: float
    load: float                       # fraction of the bit rate
    frames: tuple[tuple[str, int, int], ...]   # (name, bits, period in ticks)

    def lines(self) -> list[str]:
        out = [f"{name:<12} {bits:4d} bits every {period:2d} tick(s)"
               for name, bits, period in self.frames]
        out.append(f"{self.bits_per_tick:.1f} bits per tick at {self.rate_hz:g} Hz = "
                   f"{self.bits_per_tick * self.rate_hz / 1e3:.1f} kbit/s of "
                   f"{self.bitrate / 1e3:g} kbit/s: {100 * self.load:.1f} % worst case")
        return out


def mapping_schedule(mapping) -> tuple[tuple[FrameSpec, int], ...]:
    """(frame, period in ticks) of what a run on a driver mapping puts on the bus: its command
    and receipt frames every tick, each feedback frame every ``CycleTicks`` (every tick when
    the DBC gives none, as the bench emulator answers). On the bench DBC: its cyclic frames."""
    p = mapping.protocol
    every_tick = mapping.command_frames + mapping.frames_of("receipt")
    feedback = tuple(dict.fromkeys(mapping.frames_of("drive") + mapping.frames_of("load")))
    return tuple((p.frame(n), 1) for n in every_tick) + \
        tuple((p.frame(n), max(p.frame(n).cycle_ticks, 1)) for n in feedback)


def bus_load(rate_hz: float, bitrate: int | None = None,
             protocol: Protocol | None = None, mapping=None) -> BusLoad:
    """Worst-case load of the cyclic frames at host rate ``rate_hz`` (bitrate: DBC default),
    or of what a run on ``mapping`` (enps_drivers.mapping.DriverMapping) sends."""
    if mapping is not None:
        protocol = mapping.protocol
    if protocol is None:  # cantools (and python-can) load only when a load is computed
        from enps_drivers.dbc import load_protocol
        protocol = load_protocol()
    bitrate = bitrate if bitrate is not None else protocol.baudrate
    if not rate_hz > 0:
        raise ConfigError("--rate", None, f"must be positive, got {rate_hz}")
    if not bitrate or bitrate <= 0:
        raise ConfigError("--bitrate", None, f"must be positive, got {bitrate}")
    schedule = mapping_schedule(mapping) if mapping is not None else \
        tuple((f, f.cycle_ticks) for f in protocol.frames if f.cyclic)
    frames = tuple((f.name, frame_bits(f.dlc, f.extended), period) for f, period in schedule)
    if mapping is not None and getattr(mapping, "cia402", None) is not None:
        from enps_drivers.cia402 import cyclic_frames       # the CiA 402 load's (canopen reads its EDS)
        frames += tuple((name, frame_bits(dlc), period)
                        for name, dlc, period in cyclic_frames(mapping.cia402, 1.0 / rate_hz))
    per_tick = sum(bits / period for _, bits, period in frames)
    return BusLoad(rate_hz=rate_hz, bitrate=bitrate, bits_per_tick=per_tick,
                   load=per_tick * rate_hz / bitrate, frames=frames)


def check_bus_load(rate_hz: float, bitrate: int | None = None, limit: float = DEFAULT_LIMIT,
                   protocol: Protocol | None = None, mapping=None) -> BusLoad:
    """:func:`bus_load`, refusing a schedule above ``limit`` of the bus.

    :raises hil.errors.ConfigError: the worst-case load exceeds ``limit`` (one line, exit 2)
    """
    if not 0 < limit <= 1:
        raise ConfigError("--limit", None, f"must be in (0, 1], got {limit}")
    result = bus_load(rate_hz, bitrate, protocol, mapping)
    if result.load > limit:
        raise ConfigError("--rate", None, f"{rate_hz:g} Hz at {result.bitrate / 1e3:g} kbit/s loads "
                                         f"the bus to {100 * result.load:.1f} % worst case, above "
                                         f"the {100 * limit:.0f} % limit")
    return result
