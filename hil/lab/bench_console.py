"""The operator console's cost on the host and its ESTOP latency, side by side in one run.

    tools/netns run -- .venv/bin/python -m hil.lab.bench_console [--seconds 64] [--window 8]
        [--clicks 60] [--note TEXT] [--write]

Inside a private network namespace (python-can's udp_multicast bus, loopback only):

1. **Cost on the host.** ``hil bench`` and ``hil run --console`` at the shipped 1 kHz; windows
   with a headless Chromium page attached and streaming alternate with as long windows without
   one. Tick compute p99 and missed deadlines (the run's timing.csv) in each, and their ratio
   (target ≤ 1.1).
2. **ESTOP click → ESTOP frame on the bus** (target ≤ 20 ms), with a page streaming the 25 Hz
   snapshots of a stand-in host (a real host would end its run at the first ESTOP): from the
   page's click handler to the kernel's receive timestamp of the frame at a listener on the
   bus, split at the ESTOP sender's receipt of the click; each click is followed by the same
   ESTOP on the page's stream socket (the fallback through the server's event loop).

Prints the table, with the load average before, between and after; ``--write`` adds it,
dated, to docs/measurements/console.md. Its helpers drive the browser test too
(tests/console/drive.py).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from datetime import datetime, timezone
from pathlib import Path

import can
import yaml

from hil.lab.benchmarks import machine

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "measurements" / "console.md"
BUS = "udp_multicast:239.74.163.2"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ESTOP_TARGET_MS = 20.0
RATIO_TARGET = 1.1
# the page's ESTOP when its own socket is down: on the stream's socket, through the server
FALLBACK_JS = ("() => { window.hil.estopClicks.push(performance.timeOrigin + performance.now()); "
               "ws.send(JSON.stringify({op: 'estop'})); }")


def estop_id() -> int:
    from enps_drivers.dbc import load_protocol
    return load_protocol().frame("ESTOP").frame_id


def host_profile(out: Path, rate: float, link_timeout: int) -> Path:
    data = yaml.safe_load((ROOT / "profiles" / "host.yaml").read_text())
    data["rate_hz"] = rate
    data["supervisor"]["link_timeout_ticks"] = link_timeout
    path = out / "host.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


class Listener(threading.Thread):
    """Every ESTOP frame on the bus: (kernel receive time, data), time.time()'s clock."""

    def __init__(self):
        super().__init__(daemon=True)
        self.bus = can.Bus(interface="udp_multicast", channel=BUS.split(":", 1)[1])
        self.id = estop_id()
        self.estops: list[tuple[float, bytes]] = []
        self.running = True

    def run(self):
        while self.running:
            m = self.bus.recv(0.05)
            if m is not None and m.arbitration_id == self.id:
                self.estops.append((m.timestamp, bytes(m.data)))

    def stop(self):
        self.running = False
        self.join(1)
        self.bus.shutdown()


def start(out: Path, profile: Path, cycle: str, console: bool, extra=()) -> tuple:
    """``hil bench`` and ``hil run`` on the bus; the console's URL when ``console``."""
    py = [sys.executable, "-m", "hil"]
    bench = subprocess.Popen(py + ["bench", "--bus", BUS, "--accept-bench-ctrl", "--host",
                                   str(profile), "--idle-exit", "20", "--watchdog-ms", "500"],
                             stdout=open(out / "bench.log", "w"), stderr=subprocess.STDOUT)
    time.sleep(1.0)
    cmd = py + ["run", "--bus", BUS, "--host", str(profile), "--cycle", cycle, "--inject",
                "--out", str(out / "run"), *extra] + (["--console"] if console else [])
    host = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=open(out / "run.err", "w"),
                            text=True)
    url = None
    if console:
        for line in host.stdout:
            m = re.search(r"hil console: (http\S+)", line)
            if m:
                url = m.group(1)
                break
    return bench, host, url


def finish(bench, host, timeout=120) -> tuple[int, str]:
    try:
        rest = host.communicate(timeout=timeout)[0]
    except subprocess.TimeoutExpired:
        host.send_signal(2)
        rest = host.communicate(timeout=30)[0]
    bench.send_signal(2)
    try:
        bench.wait(10)
    except subprocess.TimeoutExpired:
        bench.kill()
    return host.returncode, rest


def launch(pw):
    return pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)


def open_page(browser, url: str, tries: int = 40):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    for _ in range(tries):
        try:
            page.goto(url)
            page.wait_for_function("window.hil !== undefined && window.hil.hello !== undefined",
                                   timeout=20000)
            return page
        except Exception:
            time.sleep(0.5)
    raise RuntimeError(f"the console at {url} did not answer")


def wait_for(page, expr: str, timeout: float = 10.0):
    page.wait_for_function(expr, timeout=timeout * 1000)
    return page.evaluate(expr)


# --- 1. the host's cost ---------------------------------------------------------------------

def cost_windows(out: Path, seconds: float, window: float) -> dict:
    """One run at 1 kHz: windows without a page, each followed by one with a page streaming;
    the host's ticks at each window's ends."""
    from playwright.sync_api import sync_playwright

    profile = host_profile(out, 1000.0, 500)
    bench, host, url = start(out, profile, "maneuver_120s", True, ["--duration", f"{seconds:g}"])
    windows = []
    with sync_playwright() as pw:
        browser = launch(pw)
        page = open_page(browser, url)
        page.wait_for_function("window.hil.last && window.hil.last.mode === 2", timeout=30000)
        t_run_end = time.time() + seconds - page.evaluate("window.hil.last.t_s")
        page.close()
        # a page takes seconds to open on a loaded machine: stop while the run still goes
        while time.time() + 2 * window + 5 < t_run_end:
            time.sleep(window)                              # no page
            try:
                page = open_page(browser, url, tries=4)
            except RuntimeError:
                break
            a = page.evaluate("window.hil.last.tick")
            time.sleep(window)                              # a page streaming
            windows.append((a, page.evaluate("window.hil.last.tick")))
            page.close()
        browser.close()
    code, stdout = finish(bench, host, timeout=seconds + 60)
    return {"windows": windows, "host_exit": code, "host_stdout": stdout}


def side_by_side(run: Path, windows: list) -> dict:
    """Tick compute p99 and missed deadlines (timing.csv) in the windows with a page
    streaming and in the as long windows just before each, without one."""
    import numpy as np
    t = np.loadtxt(run / "timing.csv", delimiter=",", skiprows=1, ndmin=2)
    tick, deadline, compute = t[:, 0], t[:, 1], t[:, 4]
    skipped = np.diff(deadline, prepend=deadline[0] - 1) - 1   # deadlines skipped before a tick
    out = {}
    for name, spans in (("page", windows), ("none", [(a - (b - a), a) for a, b in windows])):
        sel = np.zeros(len(tick), bool)
        for a, b in spans:
            sel |= (tick >= a) & (tick < b)
        out[name] = {"ticks": int(sel.sum()), "compute_p50_us": float(np.percentile(compute[sel], 50)),
                     "compute_p99_us": float(np.percentile(compute[sel], 99)),
                     "missed": int(skipped[sel].sum())}
    out["p99_ratio"] = out["page"]["compute_p99_us"] / out["none"]["compute_p99_us"]
    return out


# --- 2. ESTOP latency -----------------------------------------------------------------------

class StandInHost(threading.Thread):
    """A host's end of the console link without a tick: 25 Hz snapshots and the slow part once a
    second to whoever said hello, and a count of the ESTOPs it is told of."""

    def __init__(self, run: Path, profile: Path):
        from hil.console.launch import INFO
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.04)
        run.mkdir(parents=True, exist_ok=True)
        (run / INFO).write_text(json.dumps({
            "host_port": self.sock.getsockname()[1], "bus": BUS, "inject": True,
            "host_profile": str(profile), "pid": os.getpid()}))
        self.peer, self.estops, self.running = None, 0, True

    def run(self):
        from hil.console.link import FIELDS, MAGIC, SNAPSHOT
        n, next_send = 0, time.monotonic()
        while self.running:
            try:
                data, addr = self.sock.recvfrom(4096)
                msg = json.loads(data)
                if msg == {"op": "hello"}:
                    self.peer = addr
                elif msg.get("op") == "estop":
                    self.estops += 1
            except (socket.timeout, ValueError):
                pass
            if self.peer is None or time.monotonic() < next_send:
                continue
            next_send += 0.04
            n += 40
            values = [math.sin(n / 4000 + i) * 100 for i in range(len(FIELDS))]
            values[:3] = [n / 1000, n, 2]                        # t_s, tick, RUN
            self.sock.sendto(SNAPSHOT.pack(MAGIC, n & 0xFFFF, *values), self.peer)
            if n % 1000 == 0:
                self.sock.sendto(json.dumps({
                    "slow": 1, "reason": "", "mode": "RUN", "events": [], "frames": {},
                    "dropped": 0, "refused": 0, "live": {}, "ftc": 0}).encode(), self.peer)

    def stop(self):
        self.running = False
        self.join(1)
        self.sock.close()


def estop_latency(out: Path, listener: Listener, clicks: int) -> dict:
    """``clicks`` ESTOP clicks on a page streaming a stand-in host's snapshots."""
    import numpy as np
    from playwright.sync_api import sync_playwright

    run = out / "estop"
    host = StandInHost(run, host_profile(out, 1000.0, 500))
    host.start()
    err = open(out / "estop-server.err", "w")
    server = subprocess.Popen([sys.executable, "-m", "hil.console.server", str(run)],
                              stdout=subprocess.PIPE, stderr=err, text=True)
    url = re.search(r"(http\S+)", server.stdout.readline()).group(1)
    t_click, t_bus, f_click, f_bus = [], [], [], []

    def one(page, act, clicks_at: list, bus_at: list) -> None:
        before = len(listener.estops)
        act()
        deadline = time.time() + 2
        while len(listener.estops) == before and time.time() < deadline:
            time.sleep(0.0005)
        clicks_at.append(page.evaluate("window.hil.estopClicks.at(-1)") / 1e3)
        bus_at.append(listener.estops[before][0] if len(listener.estops) > before else math.nan)
        time.sleep(0.05)

    try:
        with sync_playwright() as pw:
            browser = launch(pw)
            page = open_page(browser, url)
            wait_for(page, "window.hil.estopReady === true && window.hil.n > 25", 20)
            for _ in range(clicks):      # each click, then the same on the stream's socket
                one(page, lambda: page.click("#estop"), t_click, t_bus)
                one(page, lambda: page.evaluate(FALLBACK_JS), f_click, f_bus)
            port = page.evaluate("window.hil.hello.estop_port")
            streamed = page.evaluate("window.hil.n")
            browser.close()
        sent = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/estops").read())
    finally:
        server.terminate()
        server.wait(10)
        host.stop()
    err.close()
    grants = next((ln.strip() for ln in open(out / "estop-server.err")
                   if "ESTOP sender" in ln), "the ESTOP sender said nothing")
    c, b = np.array(t_click), np.array(t_bus)
    f = np.array(f_bus) - np.array(f_click)
    asked = np.array([s["asked"] for s in sent])
    # the sender's receipt of each click: the first one after it (a lost click has none)
    to_sender = np.array([asked[asked >= x].min() - x if (asked >= x).any() else math.nan for x in c])
    ms = lambda x: {"median_ms": float(np.nanmedian(x) * 1e3),   # noqa: E731
                    "p99_ms": float(np.nanpercentile(x, 99) * 1e3), "max_ms": float(np.nanmax(x) * 1e3)}
    return {"clicks": clicks, "frames": int(np.isfinite(b).sum()), "host_told": host.estops,
            "snapshots_on_page": streamed, "sender": grants,
            "click_to_frame": ms(b - c), "click_to_sender": ms(to_sender),
            "sender_to_frame": ms(b - c - to_sender),
            "fallback_frames": int(np.isfinite(f).sum()), "fallback_click_to_frame": ms(f)}


# --- the table ------------------------------------------------------------------------------

def table(r: dict) -> list[str]:
    s, e = r["side_by_side"], r["estop"]
    page, none = s["page"], s["none"]
    lat = lambda d: f"{d['median_ms']:.2f} / {d['p99_ms']:.2f} / {d['max_ms']:.2f} ms"  # noqa: E731
    ok = lambda good: "**holds**" if good else "**does not hold**"   # noqa: E731
    return [
        "| measured | page streaming | no page | ratio | target |",
        "| --- | --- | --- | --- | --- |",
        f"| tick compute p99 ({page['ticks']:,} ticks each) | {page['compute_p99_us']:.1f} µs | "
        f"{none['compute_p99_us']:.1f} µs | {s['p99_ratio']:.3f} | ≤ {RATIO_TARGET}: "
        f"{ok(s['p99_ratio'] <= RATIO_TARGET)} |",
        f"| tick compute p50 | {page['compute_p50_us']:.1f} µs | {none['compute_p50_us']:.1f} µs | "
        f"{page['compute_p50_us'] / none['compute_p50_us']:.3f} | — |",
        f"| missed deadlines | {page['missed']} | {none['missed']} | — | — |",
        "",
        "| ESTOP, page streaming | median / p99 / max | target |",
        "| --- | --- | --- |",
        f"| click → ESTOP frame on the bus ({e['frames']} of {e['clicks']} clicks) | "
        f"{lat(e['click_to_frame'])} | p99 ≤ {ESTOP_TARGET_MS:g} ms: "
        f"{ok(e['click_to_frame']['p99_ms'] <= ESTOP_TARGET_MS and e['frames'] == e['clicks'])} |",
        f"| of which click → the ESTOP sender (browser, WebSocket, wake-up) | "
        f"{lat(e['click_to_sender'])} | — |",
        f"| of which the sender → frame on the bus | {lat(e['sender_to_frame'])} | — |",
        f"| the same through the stream's socket and the server's event loop (the fallback; "
        f"ESTOP's path before it had its own), {e['fallback_frames']} of {e['clicks']} | "
        f"{lat(e['fallback_click_to_frame'])} | — |",
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=64.0, help="the measured run's length")
    ap.add_argument("--window", type=float, default=8.0, help="each window with or without a page")
    ap.add_argument("--clicks", type=int, default=60)
    ap.add_argument("--out", type=Path, default=Path("runs/bench_console"))
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--note", default="", help="what else ran beside it, for the table's heading")
    ap.add_argument("--write", action="store_true", help=f"add the table to {DOC}")
    a = ap.parse_args(argv)
    for f in ("run", "estop"):
        if (a.out / f).exists():
            print(f"hil.lab.bench_console: {a.out / f} exists: give a new --out", file=sys.stderr)
            return 2
    a.out.mkdir(parents=True, exist_ok=True)
    started = datetime.now(timezone.utc)
    load = [os.getloadavg()[0]]
    r = cost_windows(a.out, a.seconds, a.window)
    r["side_by_side"] = side_by_side(a.out / "run", r["windows"])
    load.append(os.getloadavg()[0])
    listener = Listener()
    listener.start()
    try:
        r["estop"] = estop_latency(a.out, listener, a.clicks)
    finally:
        listener.stop()
    load.append(os.getloadavg()[0])
    m = machine()
    r["load"] = load
    head = (f"## {started:%Y-%m-%d %H:%M} UTC{', ' + a.note if a.note else ''}\n\n"
            f"- **Machine**: {m['cpus']} vCPUs ({m['cpu']}), Linux {m['kernel']}, Python "
            f"{m['python']}; load average (1 min) {load[0]:.1f} before, {load[1]:.1f} between "
            f"the two parts, {load[2]:.1f} after\n"
            f"- **Command**: `tools/netns run -- python -m hil.lab.bench_console --seconds "
            f"{a.seconds:g} --window {a.window:g} --clicks {a.clicks}`\n"
            f"- **ESTOP sender**: {r['estop']['sender']}; the stand-in host was told of "
            f"{r['estop']['host_told']} ESTOPs; {r['estop']['snapshots_on_page']} snapshots "
            f"reached the page\n")
    text = head + "\n" + "\n".join(table(r)) + "\n"
    print(text)
    if a.json:
        a.json.write_text(json.dumps(r, indent=1, default=str))
    if a.write:
        if not DOC.exists():
            DOC.write_text(_DOC_HEAD, encoding="utf-8")
        with DOC.open("a", encoding="utf-8") as f:
            f.write("\n" + text)
        print(f"→ {DOC}", file=sys.stderr)
    return 0


_DOC_HEAD = """# The operator console: cost on the host, ESTOP latency

Written by `python -m hil.lab.bench_console --write` (docs/console.md says what is measured and
how the ESTOP path is built). Tick compute with a headless Chromium page attached and streaming
against as long windows just before, without one, in one 1 kHz run; then ESTOP clicks on a page
streaming a stand-in host's 25 Hz snapshots, from the page's click handler to the kernel's
receive timestamp of the ESTOP frame at a listener on the bus, each click followed by the same
ESTOP sent on the page's stream socket, through the server's event loop (the fallback, and the
path ESTOP took before it had a process of its own; the first two runs below predate that row).
One dated section per run; the load average is part of each figure.
"""


if __name__ == "__main__":
    sys.exit(main())
