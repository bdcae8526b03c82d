"""A CAN node without I/O: the frame rules (reception classes, counters, CRC) written once.

:class:`Node` is the template both ends of the link share. ``receive`` classifies a frame with
:class:`~enps_drivers.receiver.Receiver` and hands only good frames to the hook ``_on_good``; ``_frame``
encodes an outgoing frame with this node's own alive counter and the E2E CRC. Subclasses
(:class:`enps_drivers.host.HostDrivers`, :class:`enps_drivers.bench_node.BenchNode`) say what the values
mean. Nothing here reads a clock or touches a bus: time is the tick index the caller passes.
"""

from __future__ import annotations

from typing import Iterable, Mapping

import can

from enps_drivers.codec import Codec, Values
from enps_drivers.dbc import COUNTER_SIGNAL
from enps_drivers.e2e import next_counter
from enps_drivers.receiver import Receiver, Reception, Verdict


class Node:
    def __init__(self, codec: Codec, consumes: Iterable[str], sends: Iterable[str]):
        self.codec = codec
        self.receiver = Receiver(codec, consumes)
        self._tx = {}
        for name in sends:
            fc = codec[name]
            modulus = fc.spec.counter_modulus if fc.spec.protected else 0
            self._tx[name] = [fc, 0, modulus]  # codec, next counter, modulus
        self.last_reception: Reception | None = None

    # -- reception (template method) ---------------------------------------------------------
    def receive(self, msg, tick: int) -> Verdict:
        """Classify ``msg`` (``can.Message`` or ``(arbitration_id, data)``) received at ``tick``.

        Only a good frame reaches :meth:`_on_good`; every class is counted in
        ``self.receiver.counts``. Never raises for anything a bus can deliver.
        """
        reception = self.receiver.classify(msg, tick)
        self.last_reception = reception
        if reception.verdict is Verdict.GOOD:
            self._on_good(reception.frame, reception.values, tick)
        return reception.verdict

    def _on_good(self, frame: str, values: Values, tick: int) -> None:
        """Hook: a good frame ``frame`` with DBC values ``values`` arrived at ``tick``."""

    # -- transmission ------------------------------------------------------------------------
    def _payload(self, name: str, values: Mapping[str, float]) -> tuple[int, bytes]:
        """(arbitration_id, payload) of ``name`` with this node's counter and the CRC filled.

        ``values`` is completed in place with the counter; the counter advances only when the
        frame was encoded (a refused value does not consume one).
        """
        entry = self._tx[name]
        fc, counter, modulus = entry
        if modulus:
            values[COUNTER_SIGNAL] = counter  # type: ignore[index]
        payload = fc.encode(values)
        if modulus:
            entry[1] = next_counter(counter, modulus)
        return fc.frame_id, payload

    def _frame(self, name: str, values: Mapping[str, float]) -> can.Message:
        frame_id, payload = self._payload(name, values)
        return can.Message(arbitration_id=frame_id, data=payload, is_extended_id=False,
                           dlc=len(payload), check=False)

    def _sender(self, name: str, order: tuple[str, ...],
                divisors: Mapping[str, float] | None = None):
        """``send(*values) -> can.Message``: :meth:`_frame` of ``name`` for values given
        positionally in ``order`` (every input signal but the counter; ``divisors`` as in
        :meth:`enps_drivers.codec.FrameCodec.packer`), built once for a frame sent every tick."""
        entry = self._tx[name]
        fc, _, modulus = entry
        frame_id, message = fc.frame_id, can.Message
        if not modulus:
            pack = fc.packer(order, divisors)

            def send(*values):
                payload = pack(*values)
                return message(arbitration_id=frame_id, data=payload, is_extended_id=False,
                               dlc=len(payload), check=False)
            return send
        pack = fc.packer((COUNTER_SIGNAL, *order), divisors)

        def send_counted(*values):
            counter = entry[1]
            payload = pack(counter, *values)
            entry[1] = (counter + 1) % modulus   # e2e.next_counter; only once encoded
            return message(arbitration_id=frame_id, data=payload, is_extended_id=False,
                           dlc=len(payload), check=False)
        return send_counted
