"""The console's ESTOP sender: a process of its own, under SCHED_FIFO when the OS allows it.

``python -m hil.console.estop --bus JSON --host-port N [--bind ADDR] [--mapping FILE]`` (started
by the console server; the bus as a spec or enps_drivers.bus.bus_settings' dict, in JSON) opens the bus and one WebSocket, ``/estop``, to which every page sends the word
``estop`` and nothing else; a datagram ``estop`` on its UDP port (the server's fallback, when a
page's own ESTOP socket is down) does the same. On either it tells the host (a datagram) and
puts ESTOP OPERATOR on the bus, before anything else: no parsing, no validation, no reply.

Why a process: under load the server's event loop, which also streams the snapshots, woke
milliseconds late; a thread of its own would still wait for that loop's GIL. The snapshot
stream cannot delay ESTOP here (docs/design/realtime.md, "The console's ESTOP").
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import sys
import time

from aiohttp import WSMsgType, web

from hil.host.rt import request_realtime

# below the host (hil.host.rt.request_realtime's 80) and the bench emulator (70): the sender
# runs for a fraction of a millisecond per click, above every process that is not real-time
PRIORITY = 60
HOST_MSG = json.dumps({"op": "estop", "text": "console"}).encode()
TOKEN_ENV = "HIL_CONSOLE_TOKEN"


def ask_realtime(priority: int = PRIORITY) -> str:
    """SCHED_FIFO at ``priority``, locked memory and no collector pauses for this process (the
    host's own request, hil.host.rt); the one line that says what was granted."""
    grants = request_realtime(priority=priority)
    line = f"hil console: ESTOP sender {grants.line()}"
    if not grants.fifo:
        line += " (without SCHED_FIFO it shares the CPU with every other process)"
    return line


class Sender:
    """The host's datagram, then the bus frame; each ESTOP's times kept for measurements."""

    def __init__(self, bus, frames, udp, host_addr):
        self.bus, self.frames, self.udp, self.host_addr = bus, frames, udp, host_addr
        self.sent: list[dict] = []      # time.time() of each: asked, on the bus

    def fire(self, asked: float) -> None:
        # the host first (microseconds), so that it takes the ESTOP as the operator's before
        # the controllers' ESTOP state reaches it
        try:
            self.udp.sendto(HOST_MSG, self.host_addr)
        except OSError:
            pass                          # a host gone: the bus frame below still goes
        if self.bus is not None:
            try:
                for frame in self.frames:      # none: the run's protocol has no stop frame
                    self.bus.send(frame)
            except Exception as exc:      # noqa: BLE001 - the host was told; say why the bus was not
                print(f"hil console: ESTOP on the bus failed: {exc}", file=sys.stderr, flush=True)
                return
        self.sent.append({"asked": asked, "sent": time.time()})


def on_virtual(bus: str | dict) -> bool:
    """The bus (a spec or enps_drivers.bus.bus_settings' dict) is python-can's in-process ``virtual``,
    which no other process reaches."""
    return (bus["interface"] if isinstance(bus, dict) else bus.partition(":")[0]) == "virtual"


def open_estop_bus(bus: str | dict, mapping: str | None):
    """The bus and the ESTOP OPERATOR frames in the run's protocol (``mapping``; the bench DBC's
    when None); no bus on python-can's in-process ``virtual``, which another process cannot reach."""
    if on_virtual(bus):
        return None, []
    from enps_drivers.bus import open_bus
    from enps_drivers.host import HostDrivers
    from enps_drivers.mapping import load_mapping
    drivers = HostDrivers(load_mapping(mapping) if mapping else None)
    return open_bus(bus, receive_ids=[0x7FF]), drivers.estops("OPERATOR")   # sends only


class _Udp(asyncio.DatagramProtocol):
    def __init__(self, sender_ref: list):
        self.ref = sender_ref

    def datagram_received(self, data, addr) -> None:
        if data == b"estop" and self.ref:
            self.ref[0].fire(time.time())


def build_app(sender: Sender, token: str | None) -> web.Application:
    async def estop_ws(request):
        if token is not None and request.query.get("token") != token:
            raise web.HTTPForbidden(text="hil console: this address needs the token printed at start")
        ws = web.WebSocketResponse(heartbeat=10)
        await ws.prepare(request)
        async for m in ws:
            if m.type == WSMsgType.TEXT and m.data == "estop":
                sender.fire(time.time())
        return ws

    async def estops(request):      # for measurement scripts: when each ESTOP was asked and sent
        return web.json_response(sender.sent)

    app = web.Application()
    app.add_routes([web.get("/estop", estop_ws), web.get("/estops", estops)])
    return app


async def serve(bus: str | dict, mapping: str | None, host_port: int, bind: str,
                token: str | None) -> None:
    bus, frames = open_estop_bus(bus, mapping)
    loop = asyncio.get_running_loop()
    ref: list = []
    udp, _ = await loop.create_datagram_endpoint(lambda: _Udp(ref), local_addr=("127.0.0.1", 0))
    sender = Sender(bus, frames, udp, ("127.0.0.1", host_port))
    ref.append(sender)
    runner = web.AppRunner(build_app(sender, token), access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, bind, 0)
    await site.start()
    ws_port = site._server.sockets[0].getsockname()[1]
    print(json.dumps({"ws_port": ws_port, "udp_port": udp.get_extra_info("sockname")[1]}),
          flush=True)
    parent = os.getppid()
    while os.getppid() == parent:     # the server gone (even killed): so is its sender
        await asyncio.sleep(1.0)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="hil.console.estop")
    p.add_argument("--bus", type=json.loads, required=True)
    p.add_argument("--mapping", default=None)
    p.add_argument("--host-port", type=int, required=True)
    p.add_argument("--bind", default="127.0.0.1")
    a = p.parse_args(argv)
    print(ask_realtime(), file=sys.stderr, flush=True)
    try:
        asyncio.run(serve(a.bus, a.mapping, a.host_port, a.bind, os.environ.get(TOKEN_ENV)))
    except KeyboardInterrupt:
        pass
    except Exception as exc:          # noqa: BLE001 - the server reports this process's end
        print(f"hil: console ESTOP sender: {exc}", file=sys.stderr, flush=True)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
