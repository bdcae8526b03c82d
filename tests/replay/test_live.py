"""replay live: the recorded commands drive a plant; its answers are compared with the recorded
ones. The same emulator that made the trace must answer identically (it is deterministic); a
bench with another inertia must diverge, and not before the speed ramp starts (before it every
command is a zero speed reference to a plant at rest — conftest cycle)."""

from __future__ import annotations

import threading

import can
from replay_helpers import RAMP_START_S, frames, manifest, run_tick

from enps_drivers.dbc import load_protocol
from hil.bench.emulator import Emulator
from hil.cli import main
from hil.replay.pacer import Pacer
from hil.profiles import resolve
from hil.replay.live import BusPlant, EmulatorPlant, emulator_for, live
from hil.replay.ticks import Wire

PROTOCOL = load_protocol()
HOST_CMD, DRIVE_FB, LOAD_FB = (
    PROTOCOL.frame("HOST_CMD").frame_id,
    PROTOCOL.frame("DRIVE_FB").frame_id,
    PROTOCOL.frame("LOAD_FB").frame_id)
ANSWERS = (DRIVE_FB, LOAD_FB)   # the main answers to each HOST_CMD


def n_answers(path) -> int:
    return sum(1 for m in frames(path) if m.arbitration_id in ANSWERS)


def test_same_emulator_answers_identically(recorded):
    res = live(recorded / "frames.blf", EmulatorPlant(emulator_for(recorded / "frames.blf")))
    assert not res.diverged
    assert res.pairs == n_answers(recorded / "frames.blf")
    assert all(c.max_abs == 0 and c.n > 0 for c in res.channels)
    assert res.unmatched_recorded == 0


def test_heavier_bench_diverges_after_the_ramp_starts(recorded, tmp_path):
    text = resolve("bench", "").read_text()
    assert "j_coupling: 0.0005" in text
    heavy = tmp_path / "heavy_bench.yaml"
    heavy.write_text(text.replace("j_coupling: 0.0005", "j_coupling: 0.02"))
    res = live(recorded / "frames.blf",
               EmulatorPlant(emulator_for(recorded / "frames.blf", bench=str(heavy))))
    assert res.diverged
    dt = 1.0 / manifest(recorded)["rate_hz"]
    ramp_t = run_tick(recorded) * dt + RAMP_START_S
    assert res.first_divergence_s >= ramp_t - 1e-9
    speed = next(c for c in res.channels if c.name == "drive speed")
    assert speed.max_abs > 0 and speed.rms > 0


def test_live_over_a_virtual_bus(recorded):
    """An emulator answering on a virtual bus from a thread, the replay on another end."""
    channel = "replay-live"
    plant_bus = can.Bus(interface="virtual", channel=channel)
    host_bus = can.Bus(interface="virtual", channel=channel)
    info_emulator = emulator_for(recorded / "frames.blf")
    stop = threading.Event()

    def serve(em: Emulator):
        k = 0
        while not stop.is_set():
            msg = plant_bus.recv(0.01)
            if msg is None:
                continue
            for a in em.handle(msg, k):
                plant_bus.send(a)
            if msg.arbitration_id == HOST_CMD:
                k += 1
    t = threading.Thread(target=serve, args=(info_emulator,), daemon=True)
    t.start()
    try:
        wire = Wire()
        res = live(recorded / "frames.blf", BusPlant(host_bus, frozenset(wire.echo)), wire,
                   pacer=Pacer(4.0), settle_s=0.5)
    finally:
        stop.set()
        t.join(2)
        plant_bus.shutdown()
        host_bus.shutdown()
    assert not res.diverged
    assert res.pairs == n_answers(recorded / "frames.blf")


def test_cli_live_exit_status(recorded, capsys, tmp_path):
    assert main(["replay", "live", str(recorded / "frames.blf")]) == 0
    assert "no divergence" in capsys.readouterr().out
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text(resolve("bench", "").read_text().replace("j_coupling: 0.0005", "j_coupling: 0.02"))
    assert main(["replay", "live", str(recorded / "frames.blf"), "--bench", str(heavy)]) == 1
    assert "first divergence" in capsys.readouterr().out
