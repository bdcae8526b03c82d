"""The per-tick paths generated once from the mapping (enps_drivers.host's command, enps_drivers.bench_node's
feedback senders, enps_drivers.host's ingests) against the dict paths they replace, which stay the
reference: the same bytes for the same values, bit for bit, and the same SI values taken in."""

from __future__ import annotations

import math
import random

import pytest

from enps_drivers.bench_node import BenchNode
from enps_drivers.host import HostDrivers
from enps_drivers.mapping import DIMENSIONLESS, load_mapping


RAD_S_PER_RPM = 2 * math.pi / 60     # by definition


def _half_step(rng, sig, to_si: float) -> float:
    """An SI value half a DBC step from two raw values: where the last bit of the scaling
    decides the raw value, so that another arithmetic shows."""
    lo, hi = round(sig.minimum / sig.scale), round(sig.maximum / sig.scale)
    return (rng.randrange(lo, hi) + 0.5) * sig.scale * to_si


def _commands(rng, n=600):
    speed = MAPPING.protocol.frame("HOST_CMD").signal("SpeedRef")      # rpm in the DBC
    torque = MAPPING.protocol.frame("HOST_CMD").signal("LoadTorqueRef")
    for k in range(n):
        if k % 2:
            w, tl = _half_step(rng, speed, RAD_S_PER_RPM), _half_step(rng, torque, 1.0)
        else:
            w, tl = rng.uniform(-300.0, 300.0), rng.uniform(-30.0, 30.0)
        yield (rng.randrange(1 << 20), w, tl, rng.random() < 0.5, rng.random() < 0.5,
               rng.random() < 0.5)


def test_the_generated_command_sends_the_bytes_of_the_dict_path():
    generated, reference = HostDrivers(), HostDrivers()
    for args in _commands(random.Random(1)):
        msg = generated.command(*args)
        (frame_id, payload), = reference.command_payloads(*args)    # HostDrivers._encode
        assert (msg.arbitration_id, bytes(msg.data)) == (frame_id, payload), args


MAPPING = load_mapping()


def _feedback(rng):
    """SI values of every mapped feedback value, each within its DBC signal's range."""
    out = {"drive": {}, "load": {}}
    for section in out:
        for b in getattr(MAPPING, section):
            sig = MAPPING.protocol.frame(b.frame).signal(b.signal)
            if b.domain == "state":
                out[section][b.domain] = rng.choice(sorted(b.states.values()))
            elif b.domain in DIMENSIONLESS:
                out[section][b.domain] = rng.randint(int(sig.minimum), int(sig.maximum))
            elif rng.random() < 0.5:
                out[section][b.domain] = _half_step(rng, sig, b.to_si)
            else:
                out[section][b.domain] = rng.uniform(sig.minimum, sig.maximum) * b.to_si
    return out["drive"], out["load"]


@pytest.mark.parametrize("frame", ["DRIVE_FB", "DRIVE_FB2", "LOAD_FB"])
def test_the_generated_feedback_sender_sends_the_bytes_of_the_dict_path(frame):
    generated, reference = BenchNode(), BenchNode()
    rng = random.Random(frame)
    for tick in range(300):
        drive, load = _feedback(rng)
        msg = generated.feedback_frame(frame, tick, drive, load)
        ref = reference._frame(frame, reference.feedback_values(frame, tick, drive, load))
        assert bytes(msg.data) == bytes(ref.data), (frame, tick, drive, load)


def test_the_generated_ingest_takes_in_what_the_reference_ingest_does():
    bench, host = BenchNode(), HostDrivers()
    rng = random.Random(3)
    for tick in range(1, 200):
        drive, load = _feedback(rng)
        for msg in bench.answer(tick, drive, load, {}):
            values = host.codec.by_id[msg.arbitration_id].decode(bytes(msg.data))
            frame = host.codec.by_id[msg.arbitration_id].name
            for ctl in (host.drive, host.load):
                if frame not in ctl.frames:
                    continue
                before = dict(ctl.si), ctl.main_tick, ctl.answered_tick
                ctl.ingests[frame](values, tick)
                generated = (dict(ctl.si), ctl.main_tick, ctl.answered_tick)
                ctl.si.clear()
                ctl.si.update(before[0])
                ctl.main_tick, ctl.answered_tick = before[1:]
                ctl.ingest(frame, values, tick)
                assert generated == (dict(ctl.si), ctl.main_tick, ctl.answered_tick), frame


def test_the_generated_command_of_the_bench_node_is_the_assembled_one():
    host, generated, reference = HostDrivers(), BenchNode(), BenchNode()
    reference._command_of = None                          # BenchNode._assemble's loop
    for k, args in enumerate(_commands(random.Random(4))):
        msg = host.command(*args)
        for node in (generated, reference):
            node.receive(msg, k)
        assert generated.command is not None and generated.command == reference.command, args
