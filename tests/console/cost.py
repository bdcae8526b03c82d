"""The host-side cost of the console link: a snapshot packed as a struct against a JSON dump of
the same fields, an empty drain, a tick without a console (medians of 7 x 2,000).

    .venv/bin/python tests/console/cost.py
"""
import json, timeit, statistics
from hil.console.link import HostLink, FIELDS
from hil.session.config import open_session
from hil.host.tick import HostTick
s = open_session(mechanical=True)
host = HostTick(s.settings, s.plant, s.cycle, s.scenario)
host.step(0, (), ())
link = HostLink(); link.start(s.settings.dt)
def med(f, n=2000):
    return statistics.median(timeit.repeat(f, number=n, repeat=7)) / n * 1e6
snap = lambda: link._snapshot(0, host, 0, 0)
d = dict(zip(FIELDS, [1.234567] * len(FIELDS)))
print(f"snapshot struct pack (with its reads) µs: {med(snap):.2f}")
print(f"json.dumps of the same fields µs: {med(lambda: json.dumps(d)):.2f}")
print(f"drain, nothing waiting µs: {med(link.drain):.2f}")
print(f"after_tick, no console µs: {med(lambda: link.after_tick(1, host, 1.0, 0, 0)):.3f}")
