"""The console server's validation and access (hil.console.server), without a browser: one
page controls and the others watch; each control is refused in the modes it is not allowed in
and outside the host profile's ranges (read here from profiles/host.yaml); a real bench gets
the operator's mark instead of a fault; another address than loopback needs the token."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest
import yaml

pytest.importorskip("aiohttp")
from aiohttp.test_utils import TestClient, TestServer  # noqa: E402

from hil.console.server import Console, build_app  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
LIMITS = yaml.safe_load((ROOT / "profiles" / "host.yaml").read_text())["console"]


class Sent:
    def __init__(self):
        self.msgs = []

    def sendto(self, data, addr):
        self.msgs.append(json.loads(data) if data.startswith(b"{") else (data, addr))


def console(tmp_path, inject=True, token=None) -> Console:
    (tmp_path / "console.json").write_text(json.dumps({
        "host_port": 9, "bus": "virtual:test", "inject": inject,
        "host_profile": str(ROOT / "profiles" / "host.yaml")}))
    c = Console(tmp_path, token)
    c.udp = Sent()
    return c


def test_only_the_controller_sends_and_estop_is_anyones(tmp_path):
    c = console(tmp_path)
    me, other = object(), object()
    c.controller, c.mode = me, "RUN"
    assert "watching" in c.control(other, {"op": "throttle", "value": 300})
    assert c.control(other, {"op": "estop"}) == ""
    assert c.control(me, {"op": "throttle", "value": 300}) == ""
    # no ESTOP sender running: the stream socket's ESTOP goes to the host itself
    assert c.udp.msgs == [{"op": "estop", "text": "console"}, {"op": "throttle", "value": 300}]


def test_an_estop_on_the_stream_socket_goes_through_the_estop_sender(tmp_path):
    c = console(tmp_path)
    c.estop_ports = {"ws_port": 1, "udp_port": 7}     # the sender's, as it printed them
    assert c.control(object(), {"op": "estop"}) == ""
    assert c.udp.msgs == [(b"estop", ("127.0.0.1", 7))]


def test_each_control_is_refused_where_it_is_not_allowed(tmp_path):
    c = console(tmp_path)
    me = c.controller = object()
    lo, hi = LIMITS["sea_margin"]
    c.mode = "SAFE"
    assert "not allowed in SAFE" in c.control(me, {"op": "throttle", "value": 100})
    assert "not allowed in SAFE" in c.control(me, {"op": "phase", "name": "open", "value": 1})
    c.mode = "RUN"
    top = LIMITS["throttle_max_rpm"]
    assert f"outside [{-top:g}, {top:g}]" in c.control(me, {"op": "throttle", "value": top + 1})
    assert f"outside [{lo:g}, {hi:g}]" in c.control(me, {"op": "param", "name": "sea_margin",
                                                          "value": hi + 0.1})
    assert "not a live parameter" in c.control(me, {"op": "param", "name": "k", "value": 1})
    assert "phase 1 to 5" in c.control(me, {"op": "phase", "name": "open", "value": 6})
    assert "note" in c.control(me, {"op": "mark", "text": "  "})
    assert c.udp.msgs == []
    assert c.control(me, {"op": "param", "name": "sea_margin", "value": hi}) == ""


def test_a_real_bench_gets_the_operators_mark_instead_of_a_fault(tmp_path):
    c = console(tmp_path, inject=False)
    me = c.controller = object()
    c.mode = "RUN"
    assert c.control(me, {"op": "phase", "name": "open", "value": 2}) == ""
    assert c.udp.msgs == [{"op": "mark", "text": "operator: open phase 2 (real bench)"}]


def test_another_address_needs_the_token(tmp_path):
    c = console(tmp_path, token="s3cret")

    async def get(*paths):
        async with TestClient(TestServer(build_app(c))) as client:
            return [(await client.get(p)).status for p in paths]

    assert asyncio.run(get("/", "/static/console.js")) == [403, 403]
    assert asyncio.run(get("/?token=wrong")) == [403]
    # the page's own requests carry the cookie the token's URL set
    assert asyncio.run(get("/?token=s3cret", "/static/console.js")) == [200, 200]
