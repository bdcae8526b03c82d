"""The console's ESTOP sender (hil.console.estop): the word ``estop`` on its WebSocket, and nothing
else, tells the host and puts ESTOP OPERATOR on the bus (decoded with the DBC's value table);
another address needs the token; the process asks for SCHED_FIFO below the host's priority
(hil.host.rt's default) and says in one line when it is refused; it ends with its server."""

from __future__ import annotations

import asyncio
import inspect
import json
import os
import socket
import subprocess
import sys
import time

import can
import cantools
import pytest

pytest.importorskip("aiohttp")
from aiohttp import WSServerHandshakeError  # noqa: E402
from aiohttp.test_utils import TestClient, TestServer  # noqa: E402

from enps_drivers.dbc import BENCH_DBC  # noqa: E402
from hil.console import estop  # noqa: E402
from hil.host.rt import request_realtime  # noqa: E402

DBC = cantools.database.load_file(str(BENCH_DBC))


@pytest.fixture
def wired():
    """A sender on a python-can virtual bus, a UDP socket standing for the host."""
    host = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    host.bind(("127.0.0.1", 0))
    host.settimeout(1.0)
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx = can.Bus(interface="virtual", channel="estop-test")
    rx = can.Bus(interface="virtual", channel="estop-test")
    from enps_drivers.host import HostDrivers
    sender = estop.Sender(tx, HostDrivers().estops("OPERATOR"), out, host.getsockname())
    yield sender, host, rx
    for b in (tx, rx):
        b.shutdown()
    host.close()
    out.close()


def _ws(sender, token, *texts, query=""):
    """The handshake's status, and ``texts`` sent when it was accepted."""
    async def go():
        async with TestClient(TestServer(estop.build_app(sender, token))) as client:
            try:
                async with client.ws_connect("/estop" + query) as ws:
                    for t in texts:
                        await ws.send_str(t)
                    await asyncio.sleep(0.2)
            except WSServerHandshakeError as exc:
                return exc.status
            return 101
    return asyncio.run(go())


def test_the_word_estop_tells_the_host_and_puts_estop_operator_on_the_bus(wired):
    sender, host, rx = wired
    _ws(sender, None, '{"op": "estop"}', "stop", "estop")
    assert json.loads(host.recvfrom(100)[0]) == {"op": "estop", "text": "console"}
    m = rx.recv(1.0)
    spec = DBC.get_message_by_name("ESTOP")
    assert m.arbitration_id == spec.frame_id
    assert str(spec.decode(bytes(m.data))["Reason"]) == "OPERATOR"
    assert rx.recv(0.2) is None and len(sender.sent) == 1     # the other texts did nothing


def test_another_address_needs_the_token(wired):
    sender, _, rx = wired
    assert _ws(sender, "s3cret", "estop") == 403
    assert _ws(sender, "s3cret", "estop", query="?token=wrong") == 403
    assert rx.recv(0.2) is None
    assert _ws(sender, "s3cret", "estop", query="?token=s3cret") == 101
    assert rx.recv(1.0) is not None


def test_the_sender_runs_under_sched_fifo_below_the_host_and_ends_with_its_server():
    host_priority = inspect.signature(request_realtime).parameters["priority"].default
    assert 0 < estop.PRIORITY < host_priority
    if os.geteuid() != 0:
        pytest.skip("SCHED_FIFO needs root here")
    # the sender's parent: a shell that starts it and exits once it listens
    parent = subprocess.Popen(
        [sys.executable, "-c", "import subprocess, sys; p = subprocess.Popen([sys.executable, '-m', "
         "'hil.console.estop', '--bus', '\"virtual:x\"', '--host-port', '9'], stdout=subprocess.PIPE, "
         "stderr=subprocess.PIPE, text=True); print(p.pid, p.stdout.readline().strip(), "
         "p.stderr.readline().strip(), flush=True); sys.stdin.readline()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    pid, ports, line = parent.stdout.readline().split(" ", 2)
    pid = int(pid)
    assert os.sched_getscheduler(pid) == os.SCHED_FIFO
    assert os.sched_getparam(pid).sched_priority == estop.PRIORITY
    assert f"SCHED_FIFO {estop.PRIORITY} yes" in line and "ws_port" in ports
    parent.communicate("\n", timeout=5)           # the server gone: the sender follows
    for _ in range(40):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("the ESTOP sender outlived its server")


def test_a_refused_sched_fifo_says_so_in_one_line():
    code = ("import os, errno\n"
            "def refuse(*a): raise PermissionError(errno.EPERM, 'no')\n"
            "os.sched_setscheduler = refuse\n"
            "from hil.console.estop import ask_realtime\n"
            "print(ask_realtime())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 1 and "SCHED_FIFO no (permission denied)" in lines[0]
    assert "without SCHED_FIFO it shares the CPU" in lines[0]
