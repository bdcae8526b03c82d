"""Drive a console on an emulated run with a real headless Chromium, and say what was seen.

Run inside a private network namespace (tools/netns run -- python tests/console/drive.py ...):
``hil bench`` and ``hil run --console`` on python-can's udp_multicast bus, a bus listener
timing each ESTOP frame, one controlling page and one watching page (Playwright with the
system's chromium), with the helpers of hil.lab.bench_console (which measures the console's
cost and ESTOP latency). Writes its observations as JSON (--json) for tests/console.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from hil.lab.bench_console import Listener, finish, host_profile, launch, open_page, start, wait_for

ROOT = Path(__file__).resolve().parents[2]
THROTTLE_RPM = 100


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
        seen["estop_socket_open"] = page.evaluate("window.hil.estopReady === true")
        before = len(listener.estops)
        t_click = time.time()
        page.keyboard.press("Escape")
        deadline = time.time() + 5
        while len(listener.estops) == before and time.time() < deadline:
            time.sleep(0.001)
        time.sleep(1.5)                  # the host's own ESTOP frame follows at its next tick
        seen["estop_frames"] = [(t - t_click, d.hex()) for t, d in listener.estops[before:]]
        seen["final_mode_on_page"] = page.evaluate("window.hil.last.mode")
        browser.close()
    return seen


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--json", type=Path, required=True)
    p.add_argument("--rate", type=float, default=250.0)
    p.add_argument("--screenshot", type=Path, default=None)
    a = p.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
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
