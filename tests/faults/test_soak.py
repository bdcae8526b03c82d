"""A short soak in lockstep SIL (python -m hil.lab.soak runs the full hour: 3.6 M ticks). It
starts 5,000 ticks before HOST_CMD's 16-bit Tick wraps (DBC: "Host tick index k modulo 65536"),
so the counters wrap in 25,000 ticks as they do over an hour: the 16-bit tick once, the 8-bit
echo ~100 times, the 4-bit alive counters (0..14, E2E profile 1) ~1,700 times. And the soak's
own verdict fails when the run did not soak: a host that faulted early, a run shorter than
asked, no echo checked."""

import pytest

from hil.host.inputs import Input, Kind
from hil.host.reasons import Reason
from hil.host.tick import HostTick
from hil.lab import soak


def test_counters_wrap_cleanly_and_memory_stays_flat():
    r = soak.soak(25_000, start_tick=65_536 - 5_000, every=5_000, cycle="maneuver_120s",
                  echo_every=101)
    assert r.ticks == 25_000 and r.final_mode == "RUN"
    assert r.wraps16 == 1 and r.tick_mismatches == 0
    assert r.echo_checks > 200 and r.echo_mismatches == 0
    assert not r.host_rejected and not r.bench_rejected     # no counter misread at a wrap
    assert r.model_steps == r.commands + 1                    # one step at rest, then one each
    # a leak of one object per tick would add 20,000 blocks between the samples
    assert abs(r.blocks_growth) < 2_000
    assert abs(r.rss_growth) < 2 * 2**20
    assert r.problems(rss_limit=2 * 2**20, blocks_limit=2_000) == []


def test_a_host_that_faults_early_fails_the_soak(monkeypatch):
    step = HostTick.step

    def faulting(self, k, frames, inputs=()):
        if k == 305:
            inputs = (*inputs, Input(Kind.FAIL, Reason.ABORTED, "broken on purpose"))
        return step(self, k, frames, inputs)
    monkeypatch.setattr(HostTick, "step", faulting)
    r = soak.soak(3_000, every=1_000, cycle="maneuver_120s", echo_every=101)
    # the soak stops with the host: 306 ticks run (0..305), the FAULT its last mode
    assert r.ticks == 306 and r.final_mode == "FAULT"
    assert r.problems()[:2] == ["ran 306 of 3,000 ticks",
                                "ended FAULT (broken on purpose), not still running"]


def test_a_run_shorter_than_asked_fails_the_soak(monkeypatch):
    # a host whose cycle is over early: it ramps down and the soak ends SAFE before its ticks
    done = HostTick.done
    monkeypatch.setattr(HostTick, "done", property(lambda self: done.fget(self) or self.k_run is not None))
    r = soak.soak(3_000, every=1_000, cycle="maneuver_120s", echo_every=101)
    assert r.ticks < 3_000 and r.final_mode == "RUN"
    assert r.problems() == [f"ran {r.ticks:,} of 3,000 ticks"]


def test_a_soak_that_checked_no_echo_fails():
    r = soak.soak(3_000, every=1_000, cycle="maneuver_120s", echo_every=10_000)
    assert r.echo_checks == 0 and r.ticks == 3_000 and r.final_mode == "RUN"
    assert r.problems() == ["no feedback echo checked"]


@pytest.mark.parametrize("ticks", ["0", "-5"])
def test_no_ticks_is_a_usage_error(ticks, capsys):
    with pytest.raises(SystemExit) as exc:
        soak.main(["--ticks", ticks])
    assert exc.value.code == 2 and "at least one tick" in capsys.readouterr().err
