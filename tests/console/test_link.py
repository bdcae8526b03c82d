"""The host's end of the console (hil.console.link): what it takes as an operator input, how
much it reads per tick, and that a console slow or gone never stops it."""

from __future__ import annotations

import json
import socket

from hil.console.link import DRAIN_MAX, FIELDS, HostLink, operator_input, unpack_snapshot
from hil.host.inputs import Kind
from hil.host.tick import HostTick
from hil.session.config import open_session


def test_operator_input_takes_well_formed_messages_only():
    good = operator_input({"op": "throttle", "value": 300})
    assert good.kind is Kind.THROTTLE and good.value == 300.0
    assert operator_input({"op": "stop"}).text == "console"
    for bad in ([], {"op": "launch"}, {"op": "param", "name": "sea_margin", "value": float("nan")},
                {"op": "param", "name": 3, "value": 1.0}, {"op": "mark", "text": 5},
                {"op": "throttle", "value": "fast"}, {"op": "throttle", "value": True}):
        assert operator_input(bad) is None, bad


def _client(link):
    c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    c.bind(("127.0.0.1", 0))
    c.settimeout(2.0)
    c.sendto(b'{"op": "hello"}', ("127.0.0.1", link.port))
    return c


def test_drain_reads_at_most_drain_max_per_tick_and_keeps_the_rest():
    link = HostLink()
    c = _client(link)
    for i in range(DRAIN_MAX + 5):
        c.sendto(json.dumps({"op": "mark", "text": f"m{i}"}).encode(), ("127.0.0.1", link.port))
    first = link.drain()              # the hello, then DRAIN_MAX - 1 marks
    second = link.drain()
    assert len(first) == DRAIN_MAX - 1 and len(second) == 6
    assert [i.text for i in first + second] == [f"m{i}" for i in range(DRAIN_MAX + 5)]
    assert link.peer == c.getsockname()
    link.close()


def test_a_snapshot_goes_to_the_console_and_a_console_gone_changes_nothing():
    s = open_session(mechanical=True)
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario)
    link = HostLink()
    link.start(s.settings.dt)
    c = _client(link)
    link.drain()
    host.step(0, (), ())
    link.after_tick(0, host, 123.0, 0, 0)
    snap = unpack_snapshot(c.recv(4096))
    assert set(FIELDS) <= set(snap) and snap["tick"] == 0 and snap["compute_max_us"] == 123.0
    c.close()                         # gone: sends fail or vanish, the tick goes on
    for n in range(1, 2000):
        link.after_tick(n, host, 100.0, 0, 0)
        link.drain()
    link.close()
