"""The console's web server (its own process): the page, the live stream, the controls.

``python -m hil.console.server RUN [--bind ADDR] [--port N]`` serves the run directory RUN's
host (its ``console.json``): snapshots from the host's link go to every page over a WebSocket;
the one controlling page's controls are validated here (the host profile's console section,
the mode of the last snapshot), then sent to the host as operator inputs. ESTOP is also put on
the bus from here, first, so that it works when the host does not answer.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import secrets
import socket
import sys
import time
from collections import deque
from pathlib import Path

from aiohttp import WSMsgType, web

from hil.console.launch import read_info
from hil.errors import HilError
from hil.console.link import FIELDS, TEXT_MAX, unpack_snapshot
from hil.host.config import console_settings, load_host_file

STATIC = Path(__file__).parent / "static"
HISTORY_S = 300.0          # what a page that opens gets of the past
CLIENT_QUEUE = 64          # messages waiting for a slow page before it misses some
# the modes each control is allowed in (the snapshot's mode number, hil.host.supervisor.Mode)
MODES = {0: "INIT", 1: "ARMED", 2: "RUN", 3: "STOPPING", 4: "SAFE", 5: "FAULT"}
ALLOWED = {"stop": {"INIT", "ARMED", "RUN"}, "throttle": {"RUN"}, "phase": {"RUN"},
           "ftc": {"ARMED", "RUN"}, "param": {"ARMED", "RUN", "STOPPING"},
           "mark": set(MODES.values())}


class Console:
    def __init__(self, run: Path, token: str | None):
        info = read_info(run)
        self.host_addr = ("127.0.0.1", int(info["host_port"]))
        self.inject = bool(info["inject"])
        h = load_host_file(info["host_profile"])
        self.dt = 1.0 / h.rate_hz
        self.limits = console_settings(h.console, self.dt)
        self.bus_spec = info["bus"]
        self.mapping = info.get("mapping")
        self.token = token
        self.history: deque = deque(maxlen=int(HISTORY_S * 25))
        self.slow: dict = {}
        self.events: list = []
        self.clients: dict[web.WebSocketResponse, asyncio.Queue] = {}
        self.controller: web.WebSocketResponse | None = None
        self.mode = "INIT"
        self.last_snapshot = 0.0
        self.bus = self.estop_frame = None
        self.estops: list[float] = []       # time.time() of each ESTOP put on the bus
        if not self.bus_spec.startswith("virtual"):
            self._open_bus()

    def _open_bus(self) -> None:
        from drivers.bus import open_bus
        from drivers.host import HostDrivers
        from drivers.mapping import load_mapping
        self.bus = open_bus(self.bus_spec, receive_ids=[0x7FF])   # sends only
        self.drivers = HostDrivers(load_mapping(self.mapping))  # the host's protocol

    # --- the host's side ---------------------------------------------------------------------
    def datagram(self, data: bytes) -> None:
        snap = unpack_snapshot(data)
        if snap is not None:
            self.mode = MODES.get(int(snap["mode"]), "?")
            self.last_snapshot = time.monotonic()
            row = [v if math.isfinite(v) else None for v in (snap[f] for f in FIELDS)]
            self.history.append(row)
            self._broadcast({"s": row})
            return
        try:
            slow = json.loads(data)
        except ValueError:
            return
        self.events += slow.pop("events", [])
        self.slow = slow
        self._broadcast({"slow": slow, "events": self.events[-200:]})

    def _broadcast(self, msg: dict) -> None:
        text = json.dumps(msg)
        for q in self.clients.values():
            if q.full():
                continue        # a slow page misses messages; nothing here waits for it
            q.put_nowait(text)

    def to_host(self, msg: dict) -> None:
        self.udp.sendto(json.dumps(msg).encode(), self.host_addr)

    # --- the page's side ---------------------------------------------------------------------
    def control(self, ws, msg: dict) -> str:
        """Validate and send one control; "" if sent, else why it is refused."""
        op = msg.get("op")
        if op == "estop":   # from any page: ESTOP from any node is obeyed
            self.estop()
            return ""
        if ws is not self.controller:
            return "this page is watching: another one controls"
        if op not in ALLOWED:
            return f"unknown control {op!r}"
        if self.mode not in ALLOWED[op]:
            return f"{op} is not allowed in {self.mode}"
        name, value = msg.get("name", ""), msg.get("value")
        out = {"op": op}
        if op == "throttle":
            if value is not None:
                why = _number(value, "throttle", -self.limits.throttle_max_rpm,
                              self.limits.throttle_max_rpm, "rpm")
                if why:
                    return why
            out["value"] = value
        elif op == "param":
            why = self.limits.refuse(name, value)
            if why:
                return why
            out.update(name=name, value=value)
        elif op == "phase":
            if name not in ("open", "close") or value not in (1, 2, 3, 4, 5):
                return "expected open or close of phase 1 to 5"
            if not self.inject:   # a real bench: the operator's mark instead
                out = {"op": "mark", "text": f"operator: {name} phase {value} (real bench)"}
            else:
                out.update(name=name, value=value)
        elif op == "ftc":
            if value not in (0, 1):
                return "ftc: expected 0 or 1"
            out["value"] = value
        elif op == "mark":
            text = msg.get("text", "")
            if not isinstance(text, str) or not text.strip() or len(text) > TEXT_MAX:
                return f"a marker needs a note of 1 to {TEXT_MAX} characters"
            out["text"] = text.strip()
        self.to_host(out)
        return ""

    def estop(self) -> None:
        # the host first (a datagram, microseconds), so that it takes the ESTOP as the
        # operator's before the controllers' ESTOP state reaches it; then the bus
        self.to_host({"op": "estop", "text": "console"})
        if self.bus is not None:
            try:
                for frame in self.drivers.estops("OPERATOR"):   # none: the host's stop only
                    self.bus.send(frame)
                    self.estops.append(time.time())
            except Exception as exc:   # the host's ESTOP still goes below
                print(f"hil console: ESTOP on the bus failed: {exc}", file=sys.stderr)


def _number(value, what: str, lo: float, hi: float, unit: str) -> str:
    if type(value) not in (int, float) or value != value or value in (float("inf"), float("-inf")):
        return f"{what}: expected a number, got {value!r}"
    if not lo <= value <= hi:
        return f"{what}: {value:g} outside [{lo:g}, {hi:g}] {unit}"
    return ""


class _Udp(asyncio.DatagramProtocol):
    def __init__(self, console: Console):
        self.console = console

    def datagram_received(self, data, addr) -> None:
        self.console.datagram(data)


def build_app(console: Console) -> web.Application:
    @web.middleware
    async def token_check(request, handler):
        if console.token is None:
            return await handler(request)
        if request.query.get("token") == console.token:   # the URL printed at start
            response = await handler(request)
            if not isinstance(response, web.WebSocketResponse):
                response.set_cookie("hil_console", console.token, httponly=True, samesite="Strict")
            return response
        if request.cookies.get("hil_console") == console.token:   # the page's own requests
            return await handler(request)
        raise web.HTTPForbidden(text="hil console: this address needs the token printed at start")

    async def index(request):
        return web.FileResponse(STATIC / "index.html")

    async def ws_handler(request):
        ws = web.WebSocketResponse(heartbeat=10)
        await ws.prepare(request)
        q: asyncio.Queue = asyncio.Queue(CLIENT_QUEUE)
        console.clients[ws] = q
        if console.controller is None:
            console.controller = ws
        await ws.send_str(json.dumps({
            "hello": {"fields": FIELDS, "dt": console.dt, "controller": ws is console.controller,
                      "inject": console.inject, "bus_estop": console.bus is not None,
                      "throttle_max_rpm": console.limits.throttle_max_rpm,
                      "live": console.limits.live},
            "history": list(console.history), "slow": console.slow,
            "events": console.events[-200:]}))

        async def sender():
            while True:
                await ws.send_str(await q.get())

        task = asyncio.create_task(sender())
        try:
            async for m in ws:
                if m.type != WSMsgType.TEXT:
                    continue
                try:
                    msg = json.loads(m.data)
                except ValueError:
                    msg = None
                if not isinstance(msg, dict):
                    await ws.send_str(json.dumps({"refused": "?", "why": "not a control"}))
                    continue
                if msg.get("op") == "claim":
                    if console.controller is None:
                        console.controller = ws
                    await ws.send_str(json.dumps({"role": ws is console.controller}))
                    continue
                why = console.control(ws, msg)
                reply = {"refused": msg.get("op"), "why": why} if why else {"ack": msg.get("op")}
                await ws.send_str(json.dumps(reply))
        finally:
            task.cancel()
            console.clients.pop(ws, None)
            if console.controller is ws:
                console.controller = None
        return ws

    async def estops(request):      # for measurement scripts: when ESTOPs went on the bus
        return web.json_response(console.estops)

    app = web.Application(middlewares=[token_check])
    app.add_routes([web.get("/", index), web.get("/ws", ws_handler), web.get("/estops", estops),
                    web.static("/static", STATIC)])
    return app


async def serve(run: Path, bind: str, port: int) -> None:
    token = None if bind in ("127.0.0.1", "localhost") else secrets.token_urlsafe(16)
    console = Console(run, token)
    loop = asyncio.get_running_loop()
    transport, _ = await loop.create_datagram_endpoint(lambda: _Udp(console),
                                                       local_addr=("127.0.0.1", 0))
    console.udp = transport
    runner = web.AppRunner(build_app(console), access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, bind, port)
    await site.start()
    real_port = site._server.sockets[0].getsockname()[1]
    url = f"http://{bind}:{real_port}/" + (f"?token={token}" if token else "")
    print(f"hil console: {url}", flush=True)
    while True:                  # hello: the host sends its snapshots to whoever said it last
        console.to_host({"op": "hello"})
        await asyncio.sleep(1.0)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="hil.console.server")
    p.add_argument("run", type=Path)
    p.add_argument("--bind", default="127.0.0.1")
    p.add_argument("--port", type=int, default=0)
    a = p.parse_args(argv)
    try:
        asyncio.run(serve(a.run, a.bind, a.port))
    except KeyboardInterrupt:
        pass
    except (HilError, OSError) as exc:
        print(f"hil: console: {exc}", flush=True)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
