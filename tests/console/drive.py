"""Drive a console on an emulated run with a real headless Chromium, and say what was seen.

Run inside a private network namespace (tools/netns run -- python tests/console/drive.py ...):
``hil bench`` and ``hil run --console`` on python-can's udp_multicast bus, a bus listener
timing each ESTOP frame, one controlling page and one watching page (Playwright with the
system's chromium). Writes its observations as JSON (--json) for tests/console and for the
figures in docs/console.md; --measure runs the host-cost comparison instead.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import yaml

from drivers.dbc import load_protocol

ROOT = Path(__file__).resolve().parents[2]
BUS = "udp_multicast:239.74.163.2"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ESTOP_ID = load_protocol().frame("ESTOP").frame_id
THROTTLE_RPM = 100


def host_profile(out: Path, rate: float, link_timeout: int) -> Path:
    data = yaml.safe_load((ROOT / "profiles" / "host.yaml").read_text())
    data["rate_hz"] = rate
    data["supervisor"]["link_timeout_ticks"] = link_timeout
    path = out / "host.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


class Listener(threading.Thread):
    """Every ESTOP frame on the bus, with the time it arrived (time.time())."""

    def __init__(self):
        super().__init__(daemon=True)
        self.bus = can.Bus(interface="udp_multicast", channel=BUS.split(":", 1)[1])
        self.estops: list[tuple[float, bytes]] = []
        self.running = True

    def run(self):
        while self.running:
            m = self.bus.recv(0.05)
            if m is not None and m.arbitration_id == ESTOP_ID:
                self.estops.append((time.time(), bytes(m.data)))

    def stop(self):
        self.running = False
        self.join(1)
        self.bus.shutdown()


def start(out: Path, profile: Path, cycle: str, console: bool, extra=()) -> tuple:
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


def wait_for(page, expr: str, timeout: float = 10.0):
    page.wait_for_function(expr, timeout=timeout * 1000)
    return page.evaluate(expr)


def browse(url: str, out: Path, listener: Listener, screenshot: Path | None) -> dict:
    from playwright.sync_api import sync_playwright

    seen: dict = {}
    with sync_playwright() as pw:
        browser = launch(pw)
        page = open_page(browser, url)
        wait_for(page, "window.hil && window.hil.controller === true && window.hil.n > 5", 20)
        watcher = open_page(browser, url)
        seen["watcher_role"] = watcher.evaluate("window.hil.controller")
        # the speed trace updates: ticks and shaft speed move on the page
        wait_for(page, "window.hil.last.mode === 2", 20)          # RUN
        a = page.evaluate("[window.hil.n, window.hil.last.tick, window.hil.last.omega_rpm]")
        time.sleep(2.0)
        b = page.evaluate("[window.hil.n, window.hil.last.tick, window.hil.last.omega_rpm]")
        seen["trace"] = [a, b]
        # open phase 1: the drive reports it open
        page.click("#open-1")
        seen["open_ack"] = wait_for(page, "window.hil.acks.includes('phase')", 5)
        seen["open_mask"] = wait_for(page, "window.hil.last.open_mask === 1 && window.hil.last.open_mask", 10)
        # the throttle moves the shaft: to 100 rpm once the cycle asks 250 and more (rising)
        wait_for(page, "window.hil.last.omega_ref_rpm >= 250", 20)
        page.evaluate(f"document.getElementById('thr').value = {THROTTLE_RPM}")
        page.click("#thr-take")
        t0 = time.time()
        wait_for(page, f"window.hil.last.manual_rpm <= {THROTTLE_RPM + 1} && "
                       f"Math.abs(window.hil.last.omega_rpm - {THROTTLE_RPM}) < 25", 15)
        seen["throttle"] = {"after_s": time.time() - t0,
                            "omega_rpm": page.evaluate("window.hil.last.omega_rpm"),
                            "cycle_ref_rpm": page.evaluate("window.hil.last.omega_ref_rpm")}
        page.fill("#mark-text", f"throttle at {THROTTLE_RPM} rpm")
        page.click("#mark")
        # a watcher's control is refused with its reason
        watcher.click("#thr-take")
        seen["watcher_refused"] = wait_for(watcher, "window.hil.refused.length > 0 && window.hil.refused[0]", 5)
        time.sleep(1.0)
        if screenshot is not None:
            page.screenshot(path=str(screenshot))
        # ESTOP by the keyboard: the frame on the bus, and the run ends
        before = len(listener.estops)
        t_click = time.time()
        page.keyboard.press("Escape")
        deadline = time.time() + 5
        while len(listener.estops) == before and time.time() < deadline:
            time.sleep(0.001)
        seen["estop_frames"] = [(t - t_click, d.hex()) for t, d in listener.estops[before:]]
        time.sleep(1.5)
        seen["final_mode_on_page"] = page.evaluate("window.hil.last.mode")
        browser.close()
    return seen


def launch(pw):
    return pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)


def open_page(browser, url: str):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    for _ in range(40):
        try:
            page.goto(url)
            page.wait_for_function("window.hil !== undefined && window.hil.hello !== undefined",
                                   timeout=20000)
            return page
        except Exception:
            time.sleep(0.5)
    raise RuntimeError(f"the console at {url} did not answer")


def measure(out: Path, listener: Listener, seconds: float, window: float) -> dict:
    """One run at the shipped 1 kHz: windows with a page attached and streaming, alternating
    with windows without; then ESTOP click → frame on the bus from a console attached to the
    finished run's directory (no host answering)."""
    from playwright.sync_api import sync_playwright

    profile = host_profile(out, 1000.0, 500)
    bench, host, url = start(out, profile, "maneuver_120s", True, ["--duration", f"{seconds:g}"])
    windows = []
    with sync_playwright() as pw:
        browser = launch(pw)
        page = open_page(browser, url)
        page.wait_for_function("window.hil.last && window.hil.last.mode === 2", timeout=30000)
        page.close()
        t_end = time.time() + seconds - 2 * window
        while time.time() < t_end:
            time.sleep(window)                              # no page
            page = open_page(browser, url)
            a = page.evaluate("window.hil.last.tick")
            time.sleep(window)                              # a page streaming
            windows.append((a, page.evaluate("window.hil.last.tick")))
            page.close()
        browser.close()
    code, stdout = finish(bench, host, timeout=seconds + 60)
    # ESTOP latency: the console alone on the bus, the host gone
    server = subprocess.Popen([sys.executable, "-m", "hil.console.server", str(out / "run")],
                              stdout=subprocess.PIPE, text=True)
    url = re.search(r"(http\S+)", server.stdout.readline()).group(1)
    latencies = []
    with sync_playwright() as pw:
        browser = launch(pw)
        page = open_page(browser, url)
        for _ in range(60):
            before = len(listener.estops)
            page.click("#estop")
            deadline = time.time() + 2
            while len(listener.estops) == before and time.time() < deadline:
                time.sleep(0.0005)
            click = page.evaluate("window.hil.estopClicks[window.hil.estopClicks.length - 1]")
            if len(listener.estops) > before:
                latencies.append(listener.estops[before][0] * 1e3 - click)
            time.sleep(0.05)
        browser.close()
    server.terminate()
    return {"windows": windows, "host_exit": code, "host_stdout": stdout,
            "estop_ms": latencies}


def side_by_side(run: Path, windows: list, rate: float) -> dict:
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


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--json", type=Path, required=True)
    p.add_argument("--rate", type=float, default=250.0)
    p.add_argument("--screenshot", type=Path, default=None)
    p.add_argument("--measure", type=float, default=None, metavar="SECONDS",
                   help="measure the host's cost with and without a page instead")
    p.add_argument("--window", type=float, default=8.0)
    a = p.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    if a.measure:
        listener = Listener()
        listener.start()
        r = measure(a.out, listener, a.measure, a.window)
        listener.stop()
        r["side_by_side"] = side_by_side(a.out / "run", r["windows"], 1000.0)
        import numpy as np
        lat = np.array(r["estop_ms"])
        r["estop"] = {"n": len(lat), "median_ms": float(np.median(lat)),
                      "p99_ms": float(np.percentile(lat, 99)), "max_ms": float(lat.max())}
        print(json.dumps({k: r[k] for k in ("side_by_side", "estop")}, indent=1))
        a.json.write_text(json.dumps(r, indent=1))
        return 0
    profile = host_profile(a.out, a.rate, 50)
    listener = Listener()
    listener.start()
    bench, host, url = start(a.out, profile, "maneuver_120s", True)
    result: dict = {"url": url}
    try:
        result["seen"] = browse(url, a.out, listener, a.screenshot)
    except Exception as exc:
        result["error"] = f"{type(exc).__name__}: {exc}"
        host.send_signal(2)
    finally:
        result["host_exit"], result["host_stdout"] = finish(bench, host)
        listener.stop()
    run = a.out / "run"
    if (run / "summary.json").exists():
        result["summary"] = json.loads((run / "summary.json").read_text())
        result["manifest_inputs"] = json.loads((run / "manifest.json").read_text())["inputs"]
    check = subprocess.run([sys.executable, "-m", "hil", "replay", "check", str(run / "frames.blf")],
                           capture_output=True, text=True)
    result["replay"] = {"code": check.returncode, "out": check.stdout + check.stderr}
    a.json.write_text(json.dumps(result, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
