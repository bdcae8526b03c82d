"""Shared by the CiA 402 tests: the mapping with the DC load as node 2 of dc_load.eds, a short
cycle, and a lockstep loop of the host tick with the emulator whose load is that node."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

pytest.importorskip("canopen")

from enps_drivers.cia402_bringup import Loopback, bring_up   # noqa: E402
from enps_drivers.mapping import load_mapping                # noqa: E402
from hil.bench.cia402_node import Cia402Emulator        # noqa: E402
from hil.host.tick import HostTick        # noqa: E402
from hil.session.config import open_session                    # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
MAPPING = ROOT / "drivers" / "cia402_mapping.yaml"
# rest 1 s, up to 300 rpm in 1 s, hold 1 s
SHORT_CYCLE = {"description": "CiA 402 test: 300 rpm", "points": [[0, 0], [1, 0], [2, 300], [3, 300]]}


@pytest.fixture(scope="session")
def mapping():
    return load_mapping(MAPPING)


@pytest.fixture(scope="session")
def short_cycle(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("cycles") / "short.yaml"
    p.write_text(yaml.safe_dump(SHORT_CYCLE))
    return p


@pytest.fixture
def lockstep(mapping, short_cycle):
    """``lockstep(emulator_cls=Cia402Emulator) -> (host, emulator)``: brought up, not run."""
    def build(emulator_cls=Cia402Emulator):
        s = open_session(cycle=str(short_cycle), mechanical=True, mapping=MAPPING)
        emu = emulator_cls(s.bench, s.settings.dt, mapping.cia402)
        bring_up(Loopback(lambda msg: emu.handle(msg, 0)), mapping.cia402, s.settings.dt)
        host = HostTick(s.settings, s.plant, s.cycle, s.scenario)
        return host, emu
    return build
