"""Frames from ``Signal=value`` words, encoded by the DBC with this sender's own counter."""

from __future__ import annotations

import math

import can

from enps_drivers.codec import Codec
from enps_drivers.dbc import COUNTER_SIGNAL, CRC_SIGNAL
from enps_drivers.node import Node
from hil.errors import ProtocolError


class FrameSender(Node):
    """One frame's encoder for ``hil send``: values fixed, Counter advancing, CRC computed."""

    def __init__(self, codec: Codec, frame: str, words: list[str]):
        fc = codec[frame]                           # ProtocolError: no frame named …
        super().__init__(codec, consumes=(), sends=(fc.name,))
        self.name, self.spec = fc.name, fc.spec
        self.values = {s: 0.0 for s in fc.inputs if s != COUNTER_SIGNAL}
        for word in words:
            name, value = self._parse(word)
            self.values[name] = value
        fc.encode({**self.values, COUNTER_SIGNAL: 0} if fc.spec.protected else self.values)

    def _parse(self, word: str) -> tuple[str, float]:
        name, eq, text = word.partition("=")
        fid = self.spec.frame_id
        if not eq or not name:
            raise ProtocolError(fid, f"{self.name}: {word!r}: expected Signal=value")
        if name in (CRC_SIGNAL, COUNTER_SIGNAL) and self.spec.protected:
            raise ProtocolError(fid, f"{self.name}.{name}: filled by the codec, not given")
        if name not in self.values:
            raise ProtocolError(fid, f"{self.name}: no signal {name!r} (signals: "
                                     f"{', '.join(self.values)})")
        choices = {v: k for k, v in self.spec.signal(name).choices.items()}
        if text in choices:
            return name, float(choices[text])
        try:
            value = float(text)
        except ValueError:
            names = f" or one of {', '.join(choices)}" if choices else ""
            raise ProtocolError(fid, f"{self.name}.{name}: {text!r} is not a number{names}") \
                from None
        if not math.isfinite(value):
            raise ProtocolError(fid, f"{self.name}.{name}: {text!r} is not a finite number")
        return name, value

    def next(self) -> can.Message:
        """The frame with the next counter value (EncodeError names a value out of range)."""
        return self._frame(self.name, dict(self.values))

    def describe(self) -> str:
        return ", ".join(f"{k}={v:g}" for k, v in self.values.items())
