"""The test harness's end of BENCH_CTRL: fault-injection frames for the software bench emulator
(never for a real bench, which ignores the frame). Pure: builds frames, sends nothing."""

from __future__ import annotations

import can

from enps_drivers.codec import Codec
from enps_drivers.dbc import Protocol, load_protocol
from enps_drivers.node import Node


class Harness(Node):
    """Builds BENCH_CTRL frames with their own counter and CRC."""

    def __init__(self, protocol: Protocol | None = None):
        protocol = protocol if protocol is not None else load_protocol()
        super().__init__(Codec(protocol), consumes=(), sends=("BENCH_CTRL",))
        spec = self.codec["BENCH_CTRL"].spec
        self._faults = {str(v).lower(): k for k, v in spec.signal("CommFault").choices.items()}
        self._targets = {str(v).lower(): k for k, v in spec.signal("CommTarget").choices.items()}

    def phase_mask(self, mask: int) -> can.Message:
        """Open exactly the phases of ``mask`` (bit i = phase i+1); 0 heals them all."""
        return self.control(mask=mask, apply=1)

    def comm_fault(self, kind: str, target: str, value: int = 1, duration: int = 0) -> can.Message:
        """Arm a comm fault (a CommFault name, e.g. 'drop'; 'none' clears) on a target node."""
        if kind not in self._faults:
            raise ValueError(f"unknown comm fault {kind!r} (known: {', '.join(self._faults)})")
        if target not in self._targets:
            raise ValueError(f"unknown comm target {target!r} (known: {', '.join(self._targets)})")
        return self.control(fault=self._faults[kind], target=self._targets[target],
                            value=value, duration=duration)

    def control(self, mask: int = 0, apply: int = 0, fault: int = 0, target: int = 0,
                value: int = 0, duration: int = 0) -> can.Message:
        """Any BENCH_CTRL the DBC can carry, from raw codes — also what a bench must refuse (a
        mask and a comm fault in one frame, three open phases): the emulator judges, not this."""
        return self._frame("BENCH_CTRL", {
            "CommFault": fault, "OpenPhaseMask": mask, "ApplyPhaseMask": apply,
            "CommTarget": target, "CommParam": value, "CommDuration": duration})
