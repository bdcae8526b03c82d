"""A short soak in lockstep SIL (python -m hil.lab.soak runs the full hour: 3.6 M ticks). It starts 5,000
ticks before HOST_CMD's 16-bit Tick wraps (DBC: "Host tick index k modulo 65536"), so the
counters wrap in 25,000 ticks as they do over an hour: the 16-bit tick once, the 8-bit echo
~100 times, the 4-bit alive counters (0..14, E2E profile 1) ~1,700 times."""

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
