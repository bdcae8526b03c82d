"""The run report: one HTML page from a run directory of ``hil simulate``, ``sil``, ``run`` or
``demo``. It shows what the directory holds and says what it does not."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from hil.errors import ConfigError, HilError
from hil.report import html as h
from hil.report.context import EMULATED, RunContext, run_context
from hil.report.operator import operator_actions
from hil.report.plots import (Figure, bench_figure, overlay, paper_figures, timing_figure,
                              timing_stats)
from hil.report.rundir import FRAME_LOGS, KNOWN_FILES, RunDir, load_run

MAX_EVENTS = 300   # event-log rows shown; the rest are counted


def write_report(run_dir: Path, out: Path | None = None, *, reference: bool = True,
                 beside: Path | None = None) -> Path:
    """Write the report of ``run_dir`` to ``out`` (default RUN_DIR/report.html); returns its path.

    ``reference=False`` skips recomputing the full-scale reference of an emulated run whose
    directory holds no overlay figure (it costs a ``simulate`` of the cycle at the tick rate).
    ``beside``: a healthy run to show the figures beside (hil.report.faulty).
    Raises ConfigError when ``run_dir`` is not a run directory or a file in it is unreadable.
    """
    run_dir = Path(run_dir)
    run = load_run(run_dir)
    healthy = load_run(Path(beside)) if beside is not None else None
    out = Path(out) if out is not None else run_dir / "report.html"
    ctx = run_context(run)
    with tempfile.TemporaryDirectory(prefix="hil-report-") as tmp:
        text = render(run, ctx, Path(tmp), reference, healthy)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ConfigError(out, None, f"cannot write the report: {exc.strerror or exc}") from None
    return out


def render(run: RunDir, ctx: RunContext, work: Path, reference: bool = True,
           healthy: RunDir | None = None) -> str:
    paper = paper_figures(run, ctx, work)
    bench = bench_figure(ctx, work)
    if reference or run.png("overlay_reference"):
        ov, recomputed = overlay(run, ctx, work)
    else:
        ov, recomputed = None, None
        if run.command in EMULATED:
            ctx.notes.append("reference overlay skipped (--no-reference)")
    period_us = 1e6 / run.rate_hz if run.rate_hz else None
    sections = [
        _what_ran(run, ctx),
        _comparison(run, ov, recomputed),
        _figures(run, paper, bench),
        _beside(run, healthy, work),
        _timing(run, period_us, work),
        _frames(run),
        _events(run),
        _operator(run),
        _peaks(run),
        _files(run, ctx),
    ]
    title = f"hil {run.command} — {run.fact('cycle', '?')}"
    scenario = run.fact("scenario")
    if scenario:
        title += f" ({scenario})"
    subtitle = f"{run.path} · report written {time.strftime('%Y-%m-%d %H:%M:%S')}"
    return h.page(title, subtitle, _badge(run), [s for s in sections if s])


# ---- sections -------------------------------------------------------------------------------

def _badge(run: RunDir) -> tuple[str, str]:
    mode, failed = run.fact("final_mode"), run.fact("failed")
    if mode is None:
        done = run.command == "simulate" and run.summary
        return ("completed", "ok") if done else ("unknown", "unk")
    return (str(mode), "bad" if failed or mode == "FAULT" else "ok")


def _what_ran(run: RunDir, ctx: RunContext) -> str:
    s = ctx.session
    opts = (run.manifest or {}).get("options", {})
    rate = run.rate_hz
    ticks = run.fact("ticks")
    simulated = run.fact("duration_s")
    if simulated is None and ticks and rate:
        simulated = ticks / rate
    wall, rtf = run.fact("wall_time_s"), run.fact("real_time_factor")
    if rtf is None and wall and simulated:
        rtf = simulated / wall
    electrical = run.fact("electrical")
    if electrical is None and s is not None:
        electrical = s.bench.electrical
    pairs = [
        ("command", f"hil {run.command}"),
        ("cycle", run.fact("cycle", s.cycle.name if s else None)),
        ("scenario", run.fact("scenario", s.scenario.name if s else None)),
        ("estimator", run.fact("estimator", s.settings.emulation.estimator if s else None)),
        ("bench model",
         None if electrical is None else ("electrical" if electrical else "mechanical")),
        ("final state", run.fact("final_mode", "completed" if run.command == "simulate" else None)),
        ("reason", run.fact("reason") or ("—" if run.fact("final_mode") else None)),
        ("simulated", f"{simulated:,.1f} s" if simulated else None),
        ("ticks", ticks),
        ("tick rate", f"{rate:g} Hz" if rate else None),
        ("wall time", _seconds(wall)),
        ("real-time factor", _times(rtf)),
        ("bus", run.fact("bus")),
        ("bus load", f"{100 * run.fact('bus_load'):.1f} % worst case"
         if run.fact("bus_load") is not None else None),
        ("real-time grants", run.fact("realtime")),
        ("error", run.fact("error")),
        ("power ratio k", run.fact("k")),
        ("extra delay", f"{run.fact('extra_delay_ticks')} ticks"
         if run.fact("extra_delay_ticks") is not None else None),
        ("duration option", _seconds(opts.get("duration"))),
        ("hil version", (run.manifest or {}).get("versions", {}).get("hil")),
    ]
    body = h.facts((k, v) for k, v in pairs if v is not None and v != "")
    for n in ctx.notes:
        body += h.note(n)
    return h.section("What ran", body, "what")


def _comparison(run: RunDir, ov: Figure | None, recomputed: dict | None) -> str:
    c = (run.summary or {}).get("comparison") or recomputed
    if not c and run.command not in EMULATED:
        return ""
    if not c:
        return h.section("Against the full-scale reference",
                         h.absent("no comparison: summary.json has none and no reference "
                                  "was computed"))
    rows = [("shaft speed, max |Δ|", c.get("speed_max_diff_pct_rated"), "% of rated"),
            ("shaft speed, max |Δ| at", c.get("speed_max_diff_at_s"), "s"),
            ("shaft speed, rms Δ", c.get("speed_rms_diff_pct_rated"), "% of rated"),
            ("propeller torque Qp, max |Δ|", c.get("qp_max_diff_Nm"), "N·m"),
            ("ship speed Vs, max |Δ|", c.get("vs_max_diff_kt"), "kt")]
    body = h.table(("figure", "value", "unit"), rows, (False, True, False))
    if recomputed and not (run.summary or {}).get("comparison"):
        body += h.note("computed by the report against a reference rebuilt from manifest.json")
    body += h.note("the reference is hil simulate at the tick rate under the bench drive's speed "
                   "PI scaled to full size (1/k); Δ is emulated minus reference over the cycle")
    if ov is not None:
        body = f'<div class="grid"><div>{body}</div>{h.figure(ov.path, ov.title, ov.note)}</div>'
    return h.section("Against the full-scale reference", body, "reference")


def _figures(run: RunDir, paper: list[Figure], bench: Figure | None) -> str:
    figs = paper + ([bench] if bench else [])
    if not figs:
        return h.section("Figures", h.absent("no figures: signals.csv is absent or empty"))
    cells = "".join(h.figure(f.path, f.title, f.note) for f in figs)
    body = f'<div class="grid">{cells}</div>'
    if bench is None and run.signals is not None and "i_a_A" not in run.signals:
        body += h.note("no DC-load current: signals.csv has no i_a_A column (not an emulated run)")
    return h.section("Figures (cf. the paper's §IV–V)", body, "figures")


def _beside(run: RunDir, healthy: RunDir | None, work: Path) -> str:
    if healthy is None:
        return ""
    for r in (run, healthy):
        if r.signals is None or r.manifest is None or "i_a_A" not in r.signals:
            return h.section("Beside the healthy run", h.absent(
                f"{r.path}: not an emulated run with signals.csv and manifest.json"))
    from hil.report.faulty import section
    return section(run, healthy, work)


def _timing(run: RunDir, period_us: float | None, work: Path) -> str:
    if run.timing is None:
        why = "timing.csv absent"
        why += (": simulate and sil are not paced by a clock" if run.command in ("simulate", "sil")
                else " (hil run and demo write it)")
        return h.section("Timing", h.absent(why))
    stats = timing_stats(run.timing, period_us)
    keys = ("count", "p50", "p99", "p99.9", "max", "mean")
    extra = sorted({k for r in stats for k in r} - set(keys) - {"what"})
    rows = [[r["what"]] + [r.get(k) for k in keys + tuple(extra)] for r in stats]
    body = h.table(("µs", *keys, *extra), rows, (False,) + (True,) * (len(keys) + len(extra)))
    sched = (run.summary or {}).get("scheduler") or {}
    counts = {k: v for k, v in sched.items() if not isinstance(v, dict)}
    if counts:
        body += h.facts((k.replace("_", " "), v) for k, v in counts.items())
    if period_us:
        body += h.note(f"tick period {period_us:g} µs; percentiles by nearest rank")
    fig = timing_figure(run.timing, period_us, work)
    if fig is not None:
        body += h.figure(fig.path, fig.title)
    return h.section("Timing (timing.csv)", body, "timing")


def _frames(run: RunDir) -> str:
    counts = (run.summary or {}).get("frame_counts")
    parts = []
    if counts:
        total = sum(int(n) for n in counts.values()) or 1
        rows = [(name, int(n), 100.0 * int(n) / total) for name, n in counts.items()]
        parts.append(h.table(("received frames, by verdict", "count", "%"), rows,
                             (False, True, True)))
    else:
        parts.append(h.absent("no frame statistics (summary.json has no frame_counts"
                              + (": simulate exchanges no frames)" if run.command == "simulate"
                                 else ")")))
    log = run.frame_log()
    if log:
        parts.append(h.note(f"frame log: {log}, {run.sizes[log]:,} bytes (hil replay reads it)"))
    else:
        parts.append(h.note(f"no frame log ({' / '.join(FRAME_LOGS)})"))
    return h.section("Frames", "".join(parts), "frames")


def _events(run: RunDir) -> str:
    host = run.fact("host_events") or (run.manifest or {}).get("events")
    emu = (run.summary or {}).get("emulator_events")
    if not host and not emu:
        return h.section("Event log", h.absent("no event log (summary.json host_events / "
                                               "manifest.json events)"))
    rate = run.rate_hz
    rows = [(int(k), k / rate if rate else None, "host", text) for k, text in host or ()]
    rows += [(int(k), k / rate if rate else None, "bench emulator", text) for k, text in emu or ()]
    rows.sort(key=lambda r: r[0])
    body = h.table(("tick", "t (s)", "from", "event"), rows[:MAX_EVENTS],
                   (True, True, False, False))
    if len(rows) > MAX_EVENTS:
        body += h.note(f"… and {len(rows) - MAX_EVENTS:,} more events (summary.json)")
    return h.section("Event log", body, "events")


_UNITS = (("_rpm", "rpm"), ("_Nm", "N·m"), ("_kt", "kt"), ("_N", "N"), ("_W", "W"), ("_A", "A"))


def _operator(run: RunDir) -> str:
    """The operator console's actions, on the figures' time axis (hil.report.operator)."""
    try:
        rows = operator_actions(run.manifest, run.fact("host_events"), run.rate_hz)
    except HilError:
        return ""
    if not rows:
        return ""
    return h.section("Operator actions", h.table(("tick", "cycle time s", "action"),
                                                 [(k, f"{t:.2f}", text) for k, t, text in rows],
                                                 (True, True, False)), "operator")


def _peaks(run: RunDir) -> str:
    peaks = (run.summary or {}).get("peaks")
    if not peaks:
        return ""
    rows = []
    for name, v in peaks.items():
        if name in ("mode", "guard"):
            continue
        unit = next((u for suffix, u in _UNITS if name.endswith(suffix)), "")
        rows.append((name, v, unit))
    body = h.table(("signal", "largest |value|", "unit"), rows, (False, True, False))
    ratio = (run.summary or {}).get("pe_over_pa_at_peak_pe")
    if ratio is not None:
        body += h.note(f"Pe/Pa where Pe peaks: {h.fmt(ratio)}")
    return h.section("Peaks (summary.json)", body, "peaks")


def _files(run: RunDir, ctx: RunContext) -> str:
    rows = []
    for name, who in KNOWN_FILES:
        if name == "frames.blf" and run.frame_log():
            name = run.frame_log()
        size = run.sizes.get(name)
        rows.append((name, f"{size:,} bytes" if size is not None else "absent", who))
    pngs = sorted(n for n in run.sizes if n.endswith(".png"))
    rows.append(("*.png", f"{len(pngs)} figures" if pngs else "absent",
                 "simulate, sil (not with --no-figures)"))
    body = h.table(("file", "here", "written by"), rows)
    sources = (run.manifest or {}).get("sources") or {}
    if sources:
        body += h.table(("profile", "path at run time", "sha256"),
                        [(k, v.get("path"), str(v.get("sha256", ""))[:16])
                         for k, v in sources.items()])
    return h.section("Run directory", body, "files")


def _seconds(x) -> str | None:
    return None if x is None else f"{x:,.2f} s"


def _times(x) -> str | None:
    return None if x is None else f"{x:,.1f}×"
