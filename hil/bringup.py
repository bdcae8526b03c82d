"""Bring-up check of a bench on a bus, before any torque (``hil check``).

With everything disabled and zero references it asks each controller for its protocol
(VERSION_REQ), sends N HOST_CMDs at the tick rate and judges, one line each: the bus (state,
error frames — a bit-rate mismatch shows as stuff, form and bit errors), every expected
controller (answers, E2E, counter, protocol version, round-trip latency against the link
timeout) and frames of IDs the DBC does not know. A silent controller fails its answers line
and leaves its other lines unjudged, so each fault has one line of its own.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import asdict, dataclass, field

import can

from enps_drivers.codec import Codec
from enps_drivers.dbc import load_protocol, protocol_number
from enps_drivers.node import Node
from enps_drivers.receiver import Verdict

# node → (its answer to every HOST_CMD, its answer to VERSION_REQ)
CONTROLLERS = {"DRIVE": ("DRIVE_FB", "DRIVE_VERSION"), "LOAD": ("LOAD_FB", "LOAD_VERSION")}
_SEQUENCE = (Verdict.REPEATED_COUNTER, Verdict.SKIPPED_COUNTER)

# SocketCAN error frames (linux/can/error.h): class bits in the ID, details in the data
_ERR_CLASS = {0x001: "TX timeout", 0x002: "lost arbitration", 0x004: "controller",
              0x008: "protocol", 0x010: "transceiver", 0x020: "no ACK", 0x040: "bus-off",
              0x080: "bus error", 0x100: "restarted"}
_ERR_PROT = {0x01: "bit", 0x02: "form", 0x04: "stuff", 0x08: "bit0", 0x10: "bit1"}
_ERR_CTRL_PASSIVE = 0x30   # RX_PASSIVE | TX_PASSIVE
_ERR_CNT = 0x200           # data[6], data[7] hold the TX and RX error counters


@dataclass(frozen=True)
class Line:
    check: str
    ok: bool | None          # None: not judged (its controller is silent)
    text: str


@dataclass
class Report:
    lines: list[Line] = field(default_factory=list)
    latency_ms: dict[str, dict[str, float]] = field(default_factory=dict)
    unknown_ids: dict[str, float] = field(default_factory=dict)    # "0x123" → Hz

    @property
    def ok(self) -> bool:
        return all(line.ok is not False for line in self.lines) and bool(self.lines)

    def to_json(self) -> dict:
        return {"ok": self.ok, "lines": [asdict(x) for x in self.lines],
                "latency_ms": self.latency_ms, "unknown_ids_hz": self.unknown_ids}


class _Prober(Node):
    """The check's end of the link: sends VERSION_REQ and disabled HOST_CMDs, classifies the
    answers with the host's reception rules."""

    def __init__(self, codec: Codec):
        consumes = [f.name for f in codec.protocol.frames if "HOST" in f.receivers]
        super().__init__(codec, consumes=consumes, sends=("VERSION_REQ", "HOST_CMD"))

    def command(self, tick: int) -> can.Message:
        return self._frame("HOST_CMD", {"DriveEnable": 0, "LoadEnable": 0, "FtcEnable": 0,
                                        "Tick": tick & 0xFFFF, "SpeedRef": 0.0,
                                        "LoadTorqueRef": 0.0})

    def version_request(self) -> can.Message:
        return self._frame("VERSION_REQ", {})


def error_frame_text(frames: list[can.Message]) -> tuple[str, bool]:
    """What the error frames say, and whether they look like a bit-rate mismatch."""
    classes, kinds, counters, passive = Counter(), Counter(), None, False
    for m in frames:
        cls = m.arbitration_id
        classes.update(name for bit, name in _ERR_CLASS.items() if cls & bit)
        data = bytes(m.data) + bytes(8)
        if cls & 0x008:
            kinds.update(name for bit, name in _ERR_PROT.items() if data[2] & bit)
        if cls & 0x004 and data[1] & _ERR_CTRL_PASSIVE:
            passive = True
        if cls & _ERR_CNT:
            counters = (data[6], data[7])
    # a wrong bit rate: every frame seen is a stuff, form or bit error, the adapter's own
    # frames go unacknowledged and its error counters climb to error passive
    mismatch = bool(kinds) or (bool(classes["no ACK"]) and passive) or bool(classes["bus-off"])
    parts = [f"{len(frames)} error frames"]
    parts += [", ".join(f"{n} {k}" for k, n in classes.most_common())]
    if kinds:
        parts.append("protocol errors: " + ", ".join(f"{n} {k}" for k, n in kinds.most_common()))
    if passive:
        parts.append("error passive")
    if counters:
        parts.append(f"TEC {counters[0]} REC {counters[1]}")
    return "; ".join(parts), mismatch


def _percentile(sorted_ms: list[float], q: float) -> float:
    # nearest rank: an observed latency, never an interpolated one
    return sorted_ms[min(len(sorted_ms) - 1, max(0, int(round(q * len(sorted_ms) + 0.5)) - 1))]


def check(bus: can.BusABC, rate_hz: float, commands: int, link_timeout_ticks: int,
          bitrate: int | None = None, listen_s: float = 0.2, version_wait_s: float = 0.1,
          codec: Codec | None = None) -> Report:
    """Run the bring-up check on an open ``bus`` (receiving everything, error frames included)."""
    codec = codec if codec is not None else Codec(load_protocol())
    expected_version = protocol_number(codec.protocol)
    node = _Prober(codec)
    dt = 1.0 / rate_hz
    timeout_s = link_timeout_ticks * dt
    t0 = time.perf_counter()
    errors: list[can.Message] = []
    unknown: Counter[int] = Counter()
    versions: dict[str, int] = {}
    sent_at: dict[int, tuple[int, float]] = {}   # tick echo → (command, when it left)
    sent_at_k: set[int] = set()
    answered: dict[str, set[int]] = {n: set() for n in CONTROLLERS}
    latency: dict[str, list[float]] = {n: [] for n in CONTROLLERS}
    by_frame = {fb: n for n, (fb, _) in CONTROLLERS.items()}
    by_version = {v: n for n, (_, v) in CONTROLLERS.items()}

    def pump(until: float, done=lambda: False) -> None:
        while (left := until - time.perf_counter()) > 0 and not done():
            msg = bus.recv(timeout=left)
            now = time.perf_counter()
            if msg is None:
                continue
            if msg.is_error_frame:
                errors.append(msg)
                continue
            if msg.arbitration_id not in codec.by_id or msg.is_extended_id:
                unknown[msg.arbitration_id] += 1
                continue
            reception = node.receiver.classify(msg, int((now - t0) / dt))
            if reception.verdict is not Verdict.GOOD:
                continue
            name, values = reception.frame, reception.values
            if name in by_version:
                versions[by_version[name]] = int(values["Protocol"])
            elif name in by_frame:
                sent = sent_at.get(int(values["TickEcho"]))
                n = by_frame[name]
                if sent is not None and sent[0] not in answered[n]:   # a repeat is not an answer
                    answered[n].add(sent[0])
                    latency[n].append((now - sent[1]) * 1e3)

    send_errors: list[str] = []

    def send(msg: can.Message) -> bool:
        try:
            bus.send(msg, timeout=dt)
            return True
        except can.CanError as exc:   # a full queue: frames nobody acknowledges
            send_errors.append(str(exc).strip().splitlines()[0] if str(exc).strip()
                               else type(exc).__name__)
            return False

    pump(t0 + listen_s)                       # what talks before we do
    send(node.version_request())
    # a lead-in command, not timed: a controller that saw another host's counter drops the
    # first one of ours (a skipped counter) and resynchronises on it
    send(node.command(0))
    pump(time.perf_counter() + version_wait_s)
    start = time.perf_counter()
    for k in range(1, commands + 1):
        pump(start + k * dt)
        if send(node.command(k)):
            sent_at[k & 0xFF] = (k, time.perf_counter())
            sent_at_k.add(k)
    # the last answers, late ones included: a late answer is still an answer
    pump(time.perf_counter() + max(1.0, 10 * timeout_s),
         lambda: all(len(a) == len(sent_at_k) for a in answered.values()))
    span = time.perf_counter() - t0

    report = Report()
    state = getattr(bus, "state", None)
    state_text = f"state {state.name}" if isinstance(state, can.BusState) else "state not reported"
    if send_errors:
        report.lines.append(Line("bus", False, f"{state_text}; {len(send_errors)} frames could "
                                 f"not be sent ({send_errors[0]}): no node acknowledges them — "
                                 "bit rate, wiring or termination?"))
    elif errors:
        text, mismatch = error_frame_text(errors)
        if mismatch:
            text += (f" — bit rate mismatch: the adapter's "
                     f"{bitrate if bitrate else 'configured'} bit/s is not the bench's "
                     f"(DBC {codec.protocol.baudrate} bit/s)?")
        report.lines.append(Line("bus", False, f"{state_text}; {text}"))
    else:
        bad_state = isinstance(state, can.BusState) and state is not can.BusState.ACTIVE
        report.lines.append(Line("bus", not bad_state, f"{state_text}; no error frames"))

    counts = node.receiver.frame_counts
    for n, (fb, ver) in CONTROLLERS.items():
        got = len(answered[n])
        if got == 0:
            rejected = {v.value: c for v, c in counts[fb].items() if v is not Verdict.GOOD}
            why = f" ({', '.join(f'{c} {v}' for v, c in rejected.items())} rejected)" \
                if rejected else ""
            report.lines.append(Line(f"{n} answers", False,
                                     f"silent: no good {fb} to {commands} commands{why}"))
            for what in ("E2E", "counter", "protocol", "latency"):
                report.lines.append(Line(f"{n} {what}", None, "not judged: controller silent"))
            continue
        report.lines.append(Line(f"{n} answers", got == commands,
                                 f"{got}/{commands} commands answered with a good {fb}"))
        e2e = {v.value: c for f in (fb, ver) for v, c in counts[f].items()
               if v not in (Verdict.GOOD, *_SEQUENCE)}
        report.lines.append(Line(f"{n} E2E", not e2e, "CRC, DLC and ranges valid" if not e2e
                                 else "rejected: " + ", ".join(f"{c} {v}" for v, c in e2e.items())))
        seq = {v.value: counts[fb][v] for v in _SEQUENCE if counts[fb][v]}
        report.lines.append(Line(f"{n} counter", not seq, "advancing by one a frame" if not seq
                                 else ", ".join(f"{c} {v}" for v, c in seq.items())))
        if n not in versions:
            report.lines.append(Line(f"{n} protocol", False,
                                     f"no {ver} answer to VERSION_REQ (firmware before "
                                     f"protocol {expected_version}?)"))
        else:
            same = versions[n] == expected_version
            report.lines.append(Line(f"{n} protocol", same,
                                     f"protocol {versions[n]}" + (" as the DBC's" if same else
                                     f", the DBC is protocol {expected_version}")))
        ms = sorted(latency[n])
        late = sum(x > timeout_s * 1e3 for x in ms)
        figures = {"p50": _percentile(ms, 0.50), "p99": _percentile(ms, 0.99), "max": ms[-1],
                   "late": late, "timeout": timeout_s * 1e3}
        report.latency_ms[n] = figures
        report.lines.append(Line(f"{n} latency", late == 0,
                                 f"p50 {figures['p50']:.2f} ms, p99 {figures['p99']:.2f} ms, "
                                 f"max {figures['max']:.2f} ms; {late} late of {len(ms)} "
                                 f"(link timeout {timeout_s * 1e3:g} ms)"))

    report.unknown_ids = {f"0x{i:03X}": round(c / span, 1) for i, c in sorted(unknown.items())}
    report.lines.append(Line("unknown IDs", not unknown, "none" if not unknown else
                             ", ".join(f"{i} at {hz:g} Hz" for i, hz in report.unknown_ids.items())
                             + " (not in the DBC)"))
    return report
