"""Helpers of the replay tests (a module of its own name: tests/ directories are not packages)."""

from __future__ import annotations

import json
from pathlib import Path

import can

RAMP = "description: replay test ramp\npoints: [[0, 0], [0.3, 0], [1.3, 500], [3, 500]]\n"
FAULT = "description: one open phase\nevents:\n  - {t: 0.8, open_phases: [1]}\n"
RAMP_START_S = 0.3          # the cycle above
RAMP_RPM_PER_S = 500.0


def manifest(run: Path) -> dict:
    return json.loads((run / "manifest.json").read_text())


def run_tick(run: Path) -> int:
    """The tick the recorded run entered RUN (from its own manifest)."""
    return next(k for k, text in manifest(run)["events"] if text.endswith("→ RUN"))


def frames(path: Path) -> list[can.Message]:
    """All frames of a trace read by python-can itself (independent of hil.replay)."""
    return list(can.LogReader(str(path)))


def write_candump(path: Path, msgs, direction: bool = True) -> None:
    """A candump -L style log (python-can's writer adds R/T; ``direction=False`` strips it)."""
    with can.Logger(str(path)) as log:
        for m in msgs:
            log.on_message_received(m)
    if not direction:
        text = path.read_text().splitlines()
        path.write_text("".join(line.removesuffix(" R").removesuffix(" T") + "\n"
                                for line in text))


def wire_without_receipt(tmp: Path):
    """The replay's view of the bench protocol with a mapping that has no receipt (what another
    bench's protocol may be): a bus recording is then grouped by the bus order alone."""
    import yaml

    from enps_drivers.dbc import BENCH_DBC
    from enps_drivers.mapping import BENCH_MAPPING, load_mapping
    from hil.replay.ticks import Wire

    data = yaml.safe_load(BENCH_MAPPING.read_text())
    del data["receipt"]
    data["dbc"] = str(BENCH_DBC)
    (tmp / "mapping.yaml").write_text(yaml.safe_dump(data))
    return Wire(load_mapping(tmp / "mapping.yaml"))
