"""The host's end of the operator console: loopback UDP datagrams, never waited on.

The console's server sends ``hello`` to the host's port (once a second) and operator inputs as
JSON; the host sends its snapshots back to whoever said hello last. Both directions are
non-blocking: a snapshot the console is too slow for, or gone for, is dropped; at most
``DRAIN_MAX`` datagrams are read per tick, at the tick boundary, and each operator input found
becomes a tick input of that tick (hil.host.inputs), recorded like a stop.

A snapshot is a fixed struct of float64 (``FIELDS``), 25 times a second: packing it costs
~2 µs, a JSON dump ~30 µs. What changes slowly (the log, the reason, frame counts by class) goes
as JSON once a second.
"""

from __future__ import annotations

import json
import math
import socket
import struct

from hil.host.inputs import Input, Kind
from hil.host.reasons import Reason
from hil.host.supervisor import Mode
from hil.units import m_s_to_kt, rad_s_to_rpm

DRAIN_MAX = 8          # datagrams read per tick at most: a flooding client cannot stall the tick
PUBLISH_HZ = 25.0
SLOW_EVERY_S = 1.0
# the snapshot's fields, in order (SI or the edge units named)
FIELDS = ("t_s", "tick", "mode", "omega_ref_rpm", "omega_rpm", "tl_wanted_Nm", "tl_sent_Nm",
          "tl_measured_Nm", "motor_torque_Nm", "vs_kt", "qp_Nm", "tp_N", "rt_N", "pe_W", "pa_W",
          "i_a_A", "iq_main_A", "iq_sec_A", "open_mask", "ftc_active", "drive_age", "load_age",
          "missed", "compute_max_us", "drained", "manual_rpm")
SNAPSHOT = struct.Struct("<2sH" + "d" * len(FIELDS))   # b"S1", sequence number
MAGIC = b"S1"

# operator input messages: {"op": kind, "name": ..., "value": ..., "text": ...}
_KINDS = {"estop": Kind.ESTOP, "throttle": Kind.THROTTLE, "param": Kind.PARAM,
          "phase": Kind.PHASE, "ftc": Kind.FTC, "mark": Kind.MARK, "stop": Kind.STOP}
_REASONS = {Kind.ESTOP: Reason.OPERATOR_ESTOP, Kind.STOP: Reason.OPERATOR_STOP}
TEXT_MAX = 200


def operator_input(msg) -> Input | None:
    """The tick input an operator's message asks for, or None if it is not one (the console
    validates before sending; the host takes only well-formed inputs and step() checks their
    values and the mode)."""
    if not isinstance(msg, dict) or msg.get("op") not in _KINDS:
        return None
    kind = _KINDS[msg["op"]]
    name, value, text = msg.get("name", ""), msg.get("value"), msg.get("text", "")
    if not isinstance(name, str) or not isinstance(text, str) or len(name) > 40:
        return None
    if value is not None and (type(value) not in (int, float) or not math.isfinite(value)):
        return None
    if kind is Kind.STOP:
        text = text or "console"
    return Input(kind, _REASONS.get(kind, Reason.NONE), text[:TEXT_MAX], name,
                 None if value is None else float(value))


class HostLink:
    """The host's socket: drain() at each tick boundary, publish() after the tick."""

    def __init__(self, port: int = 0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.peer = None            # the console's address, from its last hello
        self.dropped = 0            # snapshots not sent (console slow or gone)
        self.refused = 0            # datagrams that were not operator inputs
        self.seq = 0
        self._compute_max = 0.0
        self._every = self._slow_every = 1
        self._next_slow = 0
        self._events_sent = 0

    def start(self, dt: float) -> None:
        self._every = max(1, round(1.0 / (PUBLISH_HZ * dt)))
        self._slow_every = max(1, round(SLOW_EVERY_S / dt))

    def drain(self) -> tuple[Input, ...]:
        out = []
        recv = self.sock.recvfrom
        for _ in range(DRAIN_MAX):
            try:
                data, addr = recv(4096)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:         # an ICMP port-unreachable from a console gone
                continue
            try:
                msg = json.loads(data)
            except ValueError:
                self.refused += 1
                continue
            if msg == {"op": "hello"}:
                self.peer = addr
                continue
            inp = operator_input(msg)
            if inp is None:
                self.refused += 1
            else:
                out.append(inp)
        return tuple(out)

    def after_tick(self, n: int, host, compute_us: float, missed: int, drained: int) -> None:
        """Called after each tick: a snapshot every 1/PUBLISH_HZ, the slow part every second."""
        if compute_us > self._compute_max:
            self._compute_max = compute_us
        if self.peer is None or n % self._every:
            return
        self._send(self._snapshot(n, host, missed, drained))
        self._compute_max = 0.0
        if n >= self._next_slow:
            self._next_slow = n + self._slow_every
            self._send(self._slow(host))

    def _send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.peer)
        except OSError:             # full (BlockingIOError) or the console gone: drop
            self.dropped += 1

    def _snapshot(self, n: int, host, missed: int, drained: int) -> bytes:
        d = host.drivers
        dv, lv = d.drive.si, d.load.si
        omega = dv.get("speed", 0.0)
        vs = host.vs
        tp, qp, rt, _ = host.plant.forces(omega, vs)
        rt *= host.live["sea_margin"]
        k = host.s.emulation.k
        nan = math.nan
        da, la = d.drive.age(n), d.load.age(n)
        t_cycle = host.cycle_time(n)
        manual = host.manual_ref
        w_ref = host.cycle.reference(t_cycle) if host.mode is Mode.RUN else 0.0
        self.seq = (self.seq + 1) & 0xFFFF
        return SNAPSHOT.pack(
            MAGIC, self.seq, t_cycle, n, int(host.mode), rad_s_to_rpm(w_ref), rad_s_to_rpm(omega),
            host.emu.wanted, host.emu.tl, lv.get("torque", nan), dv.get("torque", nan) / k,
            m_s_to_kt(vs), qp, tp, rt, rt * vs, omega * qp, lv.get("i_a", nan),
            dv.get("iq_main", nan), dv.get("iq_sec", nan), dv.get("open_phase_mask", nan),
            dv.get("ftc_active", nan), nan if da is None else da, nan if la is None else la,
            missed, self._compute_max, drained,
            nan if manual is None else rad_s_to_rpm(manual))

    def _slow(self, host) -> bytes:
        events = host.events[self._events_sent:][-50:]
        self._events_sent = len(host.events)
        frames = {v.name: c for v, c in host.drivers.receiver.counts.items()}
        return json.dumps({
            "slow": 1, "reason": host.reason, "mode": host.mode.name, "events": events,
            "frames": frames, "dropped": self.dropped, "refused": self.refused,
            "live": host.live, "ftc": host.ftc}).encode()

    def close(self) -> None:
        self.sock.close()


def unpack_snapshot(data: bytes) -> dict | None:
    if len(data) != SNAPSHOT.size or data[:2] != MAGIC:
        return None
    values = SNAPSHOT.unpack(data)
    return {"seq": values[1], **dict(zip(FIELDS, values[2:]))}
