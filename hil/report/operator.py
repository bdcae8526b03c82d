"""The operator's actions of a run (the console's tick inputs in manifest.json: markers,
throttle, faults, parameter changes, ESTOP) placed on the figures' time axis, the cycle's."""

from __future__ import annotations

from hil.host.inputs import OPERATOR_KINDS, Kind, from_records

_WORDS = {Kind.ESTOP: "ESTOP", Kind.MARK: "mark", Kind.FTC: "FTC", Kind.THROTTLE: "throttle",
          Kind.PARAM: "set", Kind.PHASE: ""}


def label(i) -> str:
    if i.kind is Kind.MARK:
        return f"mark: {i.text}"
    if i.kind is Kind.THROTTLE:
        return "throttle back to the cycle" if i.value is None else f"throttle {i.value:g} rpm"
    if i.kind is Kind.PARAM:
        return f"{i.name} = {i.value:g}"
    if i.kind is Kind.PHASE:
        return f"{i.name} phase {i.value:g}"
    if i.kind is Kind.FTC:
        return "FTC " + ("on" if i.value else "off")
    return _WORDS[i.kind]


def operator_actions(manifest: dict | None, events, rate_hz: float | None) -> list[tuple[int, float, str]]:
    """(tick, cycle time s, label) of each operator input; the cycle's clock starts at the
    tick the host entered RUN and runs at the time scale the operator set."""
    if not manifest or not rate_hz:
        return []
    by_tick = from_records(manifest.get("inputs"), "manifest.json")
    k_run = next((k for k, text in events or () if text.endswith("→ RUN")), None)
    dt = 1.0 / rate_hz
    t0, k0, scale = 0.0, k_run, 1.0
    out = []
    for k in sorted(by_tick):
        for i in by_tick[k]:
            if i.kind not in OPERATOR_KINDS:
                continue
            t = t0 + (k - k0) * dt * scale if k_run is not None and k >= k_run else 0.0
            out.append((k, t, label(i)))
            if i.kind is Kind.PARAM and i.name == "time_scale" and k_run is not None and k >= k_run:
                t0, k0, scale = t, k, i.value
    return out
