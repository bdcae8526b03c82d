"""Encode and decode frames by the DBC: cantools for reference, a compiled fast path for the tick.

:class:`FrameCodec` is built once per frame from its :class:`~enps_drivers.dbc.FrameSpec`. Its fast
path is Python source generated at start-up from the DBC signals (start bit, length, sign,
scale, offset, range) and compiled, so the per-tick work is a handful of integer operations on
one 64-bit word; tests prove it byte-identical to cantools over every signal's whole range.
Frames the fast path cannot express (Motorola byte order, float signals, more than 8 bytes) use
cantools for both directions.

Encoding is strict: a missing signal, a non-number, NaN or a value outside the DBC min/max raises
:class:`EncodeError` naming the frame, the signal, the limit and the value, so a bad value never
reaches the bench. On an E2E-protected frame the caller gives ``Counter`` and the codec computes
``CRC`` (see :mod:`enps_drivers.e2e`).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

from enps_drivers.errors import ProtocolError

from enps_drivers import e2e
from enps_drivers.dbc import CRC_SIGNAL, FrameSpec, Protocol, SignalSpec, load_protocol
from enps_drivers.generated import define

Values = dict[str, float]


class EncodeError(ProtocolError, ValueError):
    """A value cannot be put on the wire (missing, not a number, NaN, outside the DBC range)."""


def raw_bounds(sig: SignalSpec) -> tuple[int, int]:
    """The raw integers an in-range physical value can encode to (what the receiver accepts)."""
    field_lo = -(1 << (sig.length - 1)) if sig.signed else 0
    field_hi = (1 << (sig.length - 1)) - 1 if sig.signed else (1 << sig.length) - 1
    lo = field_lo if sig.minimum is None else _to_raw(sig, sig.minimum)
    hi = field_hi if sig.maximum is None else _to_raw(sig, sig.maximum)
    if sig.scale < 0:
        lo, hi = hi, lo
    return max(lo, field_lo), min(hi, field_hi)


def _to_raw(sig: SignalSpec, value: float) -> int:
    # the same expression cantools uses (LinearConversion.numeric_scaled_to_raw)
    return round((value - sig.offset) / sig.scale)


def _raw_expr(sig: SignalSpec, var: str) -> str:
    if sig.scale == 1 and sig.offset == 0:
        return f"_round({var})"
    if sig.offset == 0:
        return f"_round({var} / {sig.scale!r})"
    return f"_round(({var} - {sig.offset!r}) / {sig.scale!r})"


def _phys_expr(sig: SignalSpec, raw: str) -> str:
    # cantools: raw * scale + offset, identity when scale 1 and offset 0
    # (adding an offset of 0 changes no value, so it is left out)
    if sig.scale == 1 and sig.offset == 0:
        return raw
    if sig.offset == 0:
        return f"{raw} * {sig.scale!r}"
    return f"{raw} * {sig.scale!r} + {sig.offset!r}"


def _field_expr(sig: SignalSpec, word: str, halves: bool = False) -> str:
    """The raw integer of ``sig`` cut from ``word``; with ``halves``, from ``lo``/``hi`` (the
    word's 32-bit halves) when the field lies inside one: on those smaller integers the shift
    and the mask cost a third less, and the decoder cuts eight fields a frame."""
    start = sig.start
    if halves and start >= 32:
        word, start = "hi", start - 32
    elif halves and start + sig.length <= 32:
        word = "lo"
    mask = (1 << sig.length) - 1
    expr = f"({word} >> {start} & {mask:#x})" if start else f"({word} & {mask:#x})"
    if sig.signed:
        sign = 1 << (sig.length - 1)
        expr = f"(({expr} ^ {sign:#x}) - {sign:#x})"
    return expr


class FrameCodec:
    """Encoder/decoder of one frame. ``encode``/``decode`` are the fast path when available."""

    def __init__(self, spec: FrameSpec):
        self.spec = spec
        self.name = spec.name
        self.frame_id = spec.frame_id
        self._message = spec.message
        self._crc = (e2e.p01_crc_function(spec.data_id, spec.crc_byte, spec.dlc)
                     if spec.protected else None)
        self.inputs: tuple[str, ...] = tuple(
            s.name for s in spec.signals if not (spec.protected and s.name == CRC_SIGNAL))
        self.bounds = {s.name: raw_bounds(s) for s in spec.signals}
        for s in spec.signals:
            for limit in (s.minimum, s.maximum):
                if limit is not None and not s.is_float and \
                        not self.bounds[s.name][0] <= _to_raw(s, limit) <= self.bounds[s.name][1]:
                    raise ProtocolError(spec.frame_id, f"{spec.name}.{s.name}: DBC limit {limit!r} "
                                                       f"does not fit {s.length} bits")
        self.fast = all(s.little_endian and not s.is_float for s in spec.signals) and spec.dlc <= 8
        self.source = self._generate() if self.fast else ""
        if self.fast:
            ns = define(self.source, f"<codec {spec.name}>", self._namespace())
            self.encode: Callable[[Mapping[str, float]], bytes] = ns["encode"]
            self.decode: Callable[[bytes], Values] = ns["decode"]
            self.decode_checked: Callable[[bytes], Values | None] = ns["decode_checked"]
        else:
            self.encode = self.encode_cantools
            self.decode = self.decode_cantools
            self.decode_checked = self._decode_checked_cantools

    # -- code generation ---------------------------------------------------------------------
    def _generate(self) -> str:
        spec = self.spec
        names = ", ".join(f"v[{n!r}]" for n in self.inputs)
        lines = ["def encode(v):", "    try:", f"        args = ({names},)",
                 "    except (KeyError, TypeError) as exc:", "        _fail(v, exc)",
                 "    return pack(*args)", ""]
        lines += self._pack_source("pack", self.inputs).splitlines()
        lines.append("")
        halves = spec.dlc > 4
        lines += ["", "def decode(p):", *self._unpack_lines(), "    return {"]
        for s in spec.signals:
            lines.append(f"        {s.name!r}: {_phys_expr(s, _field_expr(s, 'w', halves))},")
        lines.append("    }")

        lines += ["", "def decode_checked(p):", *self._checked_lines("None")]
        return "\n".join(lines) + "\n"

    def _unpack_lines(self) -> list[str]:
        """``w``, the payload ``p`` as one integer, and its 32-bit halves (see _field_expr)."""
        lines = ["    w = int.from_bytes(p, 'little')"]
        if self.spec.dlc > 4:
            lines.append("    lo, hi = w & 0xffffffff, w >> 32")
        return lines

    def _checked_lines(self, fail: str) -> list[str]:
        """Body lines decoding ``p`` with every raw value in its DBC range: the values, or
        ``fail`` (an expression) when one is outside."""
        spec = self.spec
        halves = spec.dlc > 4
        lines = self._unpack_lines()
        conds = []
        for i, s in enumerate(spec.signals):
            lines.append(f"    r{i} = {_field_expr(s, 'w', halves)}")
            a, b = self.bounds[s.name]
            full = (-(1 << (s.length - 1)), (1 << (s.length - 1)) - 1) if s.signed \
                else (0, (1 << s.length) - 1)
            if (a, b) != full:
                conds.append(f"{a} <= r{i} <= {b}")
        if conds:
            lines.append("    if not (" + " and ".join(conds) + "):")
            lines.append(f"        return {fail}")
        lines.append("    return {")
        for i, s in enumerate(spec.signals):
            lines.append(f"        {s.name!r}: {_phys_expr(s, f'r{i}')},")
        lines.append("    }")
        return lines

    def verifier(self, wrong_dlc, bad_crc, out_of_range) -> Callable[[bytes, int], Any]:
        """``verify(payload, dlc)``: the decoded values of a frame whose DLC and length are
        the DBC's, whose E2E CRC is right and whose raw values are all in range; otherwise the
        object given for the first check that fails, in that order. One generated function
        (the CRC inline) for a receiver's per-frame path; the same checks as :meth:`crc` and
        :meth:`decode_checked`."""
        spec = self.spec
        n = spec.dlc
        if not self.fast:
            crc_byte = spec.crc_byte if self._crc is not None else None

            def verify(p, dlc):
                if dlc != n or len(p) != n:
                    return wrong_dlc
                if crc_byte is not None and p[crc_byte] != self.crc(p):
                    return bad_crc
                values = self.decode_checked(p)
                return out_of_range if values is None else values
            return verify
        lines = ["def verify(p, dlc, t=_t):", f"    if dlc != {n} or len(p) != {n}:",
                 "        return _wrong_dlc"]
        if self._crc is not None:
            lines.append(e2e.p01_crc_source(spec.data_id, spec.crc_byte, n).rstrip("\n"))
            lines += [f"    if p[{spec.crc_byte}] != r:", "        return _bad_crc"]
        lines += self._checked_lines("_out_of_range")
        ns = {"_t": e2e.CRC_TABLE, "_wrong_dlc": wrong_dlc, "_bad_crc": bad_crc,
              "_out_of_range": out_of_range}
        return define("\n".join(lines) + "\n", f"<codec {self.name} verify>", ns)["verify"]

    def _pack_source(self, fname: str, order: tuple[str, ...],
                     divisors: Mapping[str, float] | None = None) -> str:
        """Source of ``fname(...)``: the payload from every input signal's DBC value given
        positionally in ``order``; a signal with a divisor takes its value divided by it first
        (an SI value and the factor to the DBC unit). The checks and the arithmetic are the
        dict encoder's, so the bytes are the same."""
        spec = self.spec
        if sorted(order) != sorted(self.inputs):
            raise ValueError(f"{self.name}: a packer takes every input signal once "
                             f"({', '.join(self.inputs)}), got {', '.join(order)}")
        divisors = divisors or {}
        index = {n: i for i, n in enumerate(self.inputs)}
        sigs = [s for s in spec.signals if s.name in self.inputs]
        lines = [f"def {fname}({', '.join(f'x{index[n]}' for n in order)}):", "    try:"]
        for n in order:
            if divisors.get(n, 1.0) != 1.0:
                lines.append(f"        x{index[n]} = x{index[n]} / {divisors[n]!r}")
        checks = []
        for i, s in enumerate(sigs):
            lo = s.minimum if s.minimum is not None else None
            hi = s.maximum if s.maximum is not None else None
            if lo is None or hi is None:  # no DBC range: the raw field is the limit
                a, b = raw_bounds(s)
                lo, hi = (a * s.scale + s.offset, b * s.scale + s.offset)
                lo, hi = min(lo, hi), max(lo, hi)
            checks.append(f"{lo!r} <= x{i} <= {hi!r}")
        args = ", ".join(f"x{i}" for i in range(len(sigs)))
        lines.append("        if not (" + " and ".join(checks) + "):")
        lines.append(f"            _fail(_values(({args},)), None)")
        terms = []
        for i, s in enumerate(sigs):
            mask = (1 << s.length) - 1
            terms.append(f"(({_raw_expr(s, f'x{i}')} & {mask:#x}) << {s.start})")
        lines.append("        w = " + " | ".join(terms))
        lines.append("    except TypeError as exc:")
        lines.append(f"        _fail(_values(({args},)), exc)")
        if self._crc is not None:
            crc = spec.signal(CRC_SIGNAL)
            shift = f" << {crc.start}" if crc.start else ""
            lines.append(f"    return (w | _crc(w.to_bytes({spec.dlc}, 'little')){shift})"
                         f".to_bytes({spec.dlc}, 'little')")
        else:
            lines.append(f"    return w.to_bytes({spec.dlc}, 'little')")
        return "\n".join(lines) + "\n"

    def packer(self, order: tuple[str, ...], divisors: Mapping[str, float] | None = None
               ) -> Callable[..., bytes]:
        """An encoder taking the input signals' values positionally in ``order`` (each input
        once; see :meth:`_pack_source` for ``divisors``): what a sender calls every tick,
        without building a dict of values. Same bytes and errors as :meth:`encode`."""
        if not self.fast:
            def pack(*args):
                values = dict(zip(order, args))
                for n, k in (divisors or {}).items():
                    values[n] = values[n] / k if k != 1.0 else values[n]
                return self.encode_cantools(values)
            return pack
        return define(self._pack_source("pack", tuple(order), divisors),
                      f"<codec {self.name} packer>", self._namespace())["pack"]

    def _namespace(self) -> dict[str, Any]:
        inputs = self.inputs
        return {"_round": round, "_fail": self._fail, "_crc": self._crc,
                "_values": lambda args: dict(zip(inputs, args))}

    # -- errors ------------------------------------------------------------------------------
    def _fail(self, values: Mapping[str, Any], exc: BaseException | None):
        """Find the first bad signal in ``values`` and raise an EncodeError that names it."""
        if not isinstance(values, Mapping):
            raise EncodeError(self.frame_id, f"{self.name}: values must be a mapping, got "
                                             f"{type(values).__name__}") from None
        for s in self.spec.signals:
            if s.name not in self.inputs:
                continue
            if s.name not in values:
                raise EncodeError(self.frame_id, f"{self.name}.{s.name}: missing") from None
            x = values[s.name]
            if isinstance(x, str) or not isinstance(x, (int, float)) and not hasattr(x, "__float__"):
                raise EncodeError(self.frame_id, f"{self.name}.{s.name}: not a number: "
                                                 f"{x!r}") from None
            xf = float(x)
            if math.isnan(xf):
                raise EncodeError(self.frame_id, f"{self.name}.{s.name}: NaN") from None
            if s.minimum is not None and xf < s.minimum:
                raise EncodeError(self.frame_id, f"{self.name}.{s.name}: {x!r} {s.unit} below "
                                                 f"minimum {s.minimum!r}".replace("  ", " ")) from None
            if s.maximum is not None and xf > s.maximum:
                raise EncodeError(self.frame_id, f"{self.name}.{s.name}: {x!r} {s.unit} above "
                                                 f"maximum {s.maximum!r}".replace("  ", " ")) from None
            lo, hi = self.bounds[s.name]
            if not lo <= _to_raw(s, xf) <= hi:
                raise EncodeError(self.frame_id, f"{self.name}.{s.name}: {x!r} does not fit "
                                                 f"{s.length} bits") from None
        raise EncodeError(self.frame_id, f"{self.name}: cannot encode: {exc}") from None

    # -- the cantools path (reference, and fallback) -----------------------------------------
    def encode_cantools(self, values: Mapping[str, float]) -> bytes:
        data = dict(values)
        for name in self.inputs:
            if name not in data:
                self._fail(values, None)
        for name in self.inputs:
            x = data[name]
            if isinstance(x, float) and math.isnan(x):
                self._fail(values, None)
        if self._crc is not None:
            data[CRC_SIGNAL] = 0
        try:
            payload = bytes(self._message.encode(data, scaling=True, strict=True))
        except Exception as exc:  # cantools EncodeError / TypeError / KeyError
            self._fail(values, exc)
        if self._crc is not None:
            i = self.spec.crc_byte
            payload = payload[:i] + bytes((self._crc(payload),)) + payload[i + 1:]
        return payload

    def decode_cantools(self, data: bytes) -> Values:
        return dict(self._message.decode(bytes(data), decode_choices=False, scaling=True))

    def _decode_checked_cantools(self, data: bytes) -> Values | None:
        values = self.decode_cantools(data)
        for s in self.spec.signals:
            lo, hi = self.bounds[s.name]
            if not lo <= _to_raw(s, values[s.name]) <= hi:
                return None
        return values

    def crc(self, payload: bytes) -> int | None:
        """The E2E CRC this frame's payload must carry (None for an unprotected frame)."""
        return self._crc(payload) if self._crc is not None else None

    def out_of_range(self, payload: bytes) -> list[str]:
        """Names of the signals whose raw value in ``payload`` is outside the DBC range."""
        w = int.from_bytes(payload, "little") if self.fast else None
        bad = []
        for s in self.spec.signals:
            if w is not None:
                raw = (w >> s.start) & ((1 << s.length) - 1)
                if s.signed and raw >> (s.length - 1):
                    raw -= 1 << s.length
            else:
                raw = _to_raw(s, self.decode_cantools(payload)[s.name])
            lo, hi = self.bounds[s.name]
            if not lo <= raw <= hi:
                bad.append(s.name)
        return bad


class Codec:
    """The codecs of every frame of a protocol, by name and by ID."""

    def __init__(self, protocol: Protocol | None = None):
        self.protocol = protocol if protocol is not None else load_protocol()
        self.frames = {f.name: FrameCodec(f) for f in self.protocol.frames}
        self.by_id = {c.frame_id: c for c in self.frames.values()}

    def __getitem__(self, name: str) -> FrameCodec:
        try:
            return self.frames[name]
        except KeyError:
            raise ProtocolError(None, f"{self.protocol.path.name}: no frame named {name}") from None
