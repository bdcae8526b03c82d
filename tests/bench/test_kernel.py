"""The compiled bench kernel against the readable reference model, in every mode.

Each scenario runs 10 s of 1 ms ticks through both paths (the same BenchModel parameters, one
``compiled=True``, one ``compiled=False``) and compares the whole state at the end, quantity by
quantity, within 1e-9 relative to that quantity's own size in the run (the largest magnitude it
took in the reference run, so a current crossing zero is not asked for an impossible digit).
"""

import dataclasses
import math
import subprocess
import sys

import pytest

from hil.bench import kernel
from hil.bench.model import BenchCommand, BenchModel
from hil.bench.profile import load_bench

P = load_bench()
W = P.pmsm.omega_rated
DT = 1e-3
needs_numba = pytest.mark.skipif(not kernel.available(), reason="numba not installed")


def _flat(s):
    """The state as named floats (tuples flattened, modes as numbers)."""
    d, lo = s.drive, s.load
    out = {"omega": s.omega, "theta": s.theta, "torque": s.torque, "load_torque": s.load_torque}
    for name in ("speed_int", "t_ref", "torque", "temp", "mode", "energy_in"):
        out["drive." + name] = float(getattr(d, name))
    for name in ("i", "dq_int", "nat_int"):
        for k, v in enumerate(getattr(d, name)):
            out[f"drive.{name}[{k}]"] = v
    for name in ("ia", "integral", "va", "mode", "energy_returned"):
        out["load." + name] = float(getattr(lo, name))
    return out


def _schedule(kind):
    """(command, open-phase mask) for tick k of a 10 s scenario."""
    run = BenchCommand(speed_ref=W, tl_ref=P.pmsm.torque_rated, drive_enable=True,
                       load_enable=True)
    derated = BenchCommand(speed_ref=0.8 * W, tl_ref=1.4, drive_enable=True, load_enable=True)
    ftc = dataclasses.replace(derated, ftc_enable=True)
    if kind == "healthy":
        return lambda k: (run, 0)
    if kind == "one open":                       # phase a opens at 2 s, no reconfiguration
        return lambda k: (derated, 1 if k >= 2000 else 0)
    if kind == "one open, reconfigured":         # opens at 2 s, reconfigured at 4 s
        return lambda k: (ftc if k >= 4000 else derated, 1 if k >= 2000 else 0)
    if kind == "two open, reconfigured":         # phases a and c at 2 s, reconfigured at 3 s
        return lambda k: (ftc if k >= 3000 else derated, 5 if k >= 2000 else 0)
    if kind == "torque mode, off and on":        # torque reference, gates off from 5 s to 6 s
        tq = dataclasses.replace(derated, torque_ref=2.0, tl_ref=1.0)
        off = dataclasses.replace(tq, drive_enable=False, load_enable=False)
        return lambda k: (off if 5000 <= k < 6000 else tq, 0)
    raise KeyError(kind)


def _run(model, schedule, ticks):
    s = model.reset()
    peak = {}
    for k in range(ticks):
        cmd, mask = schedule(k)
        s, fb = model.step(s, cmd, mask)
        for name, v in _flat(s).items():
            peak[name] = max(peak.get(name, 0.0), abs(v))
    return s, fb, peak


def _assert_equal_states(params, kind, ticks=10_000):
    ref, ref_fb, peak = _run(BenchModel(params, DT, compiled=False), _schedule(kind), ticks)
    fast, fast_fb, _ = _run(BenchModel(params, DT, compiled=True), _schedule(kind), ticks)
    a, b = _flat(ref), _flat(fast)
    bad = {n: (a[n], b[n]) for n in a
           if not math.isclose(a[n], b[n], rel_tol=1e-9, abs_tol=1e-9 * peak[n])}
    assert not bad, f"{kind}: compiled kernel differs from the reference in {bad}"
    assert fast.k == ref.k == ticks
    # the compiled path builds its dataclasses without __init__: every field is there
    for obj in (fast, fast.drive, fast.load, fast_fb, fast_fb.drive, fast_fb.load):
        assert obj == dataclasses.replace(obj)
    assert fast_fb.drive.state is ref_fb.drive.state
    assert math.isclose(fast_fb.drive.iq_main, ref_fb.drive.iq_main, rel_tol=1e-9,
                        abs_tol=1e-9 * P.drive.i_max)


@needs_numba
@pytest.mark.parametrize("kind", ["healthy", "one open", "one open, reconfigured",
                                  "two open, reconfigured", "torque mode, off and on"])
def test_compiled_kernel_equals_the_reference_averaged_vsi(kind):
    _assert_equal_states(P, kind)


@needs_numba
def test_compiled_tick_steps_from_any_state_not_only_the_last():
    # the compiled model keeps the last state's vector and reuses it in place: stepping again
    # from an older state (a second emulator's view, a test's branch) must repack that one
    cmd = _schedule("one open, reconfigured")(4000)[0]
    ref, fast = BenchModel(P, DT, compiled=False), BenchModel(P, DT, compiled=True)
    r, f = ref.reset(), fast.reset()
    for _ in range(500):
        r, _ = ref.step(r, cmd, 1)
        f, _ = fast.step(f, cmd, 1)
    f_after, _ = fast.step(f, cmd, 1)            # the model moves on from f ...
    fast.step(f_after, cmd, 1)
    f_again, _ = fast.step(f, cmd, 1)            # ... then steps from f once more
    r_after, _ = ref.step(r, cmd, 1)
    assert _flat(f_again) == _flat(f_after)
    assert all(math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)
               for a, b in zip(_flat(r_after).values(), _flat(f_again).values()))


@needs_numba
@pytest.mark.parametrize("compiled", [False, True])
def test_phase_currents_are_the_drive_records(compiled):
    # what the open-phase detector samples each tick, read without building the record
    model = BenchModel(P, DT, compiled=compiled)
    s, cmd = model.reset(), _schedule("one open")(3000)[0]
    for _ in range(300):
        s, _ = model.step(s, cmd, 1)
    currents = list(model.phase_currents(s))
    assert currents == list(s.drive.i) and currents[0] == 0.0 and max(map(abs, currents)) > 0.1


@needs_numba
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["one open, reconfigured", "two open, reconfigured"])
def test_compiled_kernel_equals_the_reference_switching_vsi(kind):
    switching = dataclasses.replace(P, drive=dataclasses.replace(P.drive, vsi="switching"))
    _assert_equal_states(switching, kind)


def test_reference_path_is_selected_without_numba(monkeypatch):
    monkeypatch.setattr(kernel, "njit", None)
    assert not BenchModel(P, DT).compiled
    with pytest.raises(RuntimeError, match="numba"):
        BenchModel(P, DT, compiled=True)


@needs_numba
def test_environment_forces_the_reference_path(monkeypatch):
    assert BenchModel(P, DT).compiled
    monkeypatch.setenv("HIL_BENCH_KERNEL", "reference")
    forced = BenchModel(P, DT)
    assert not forced.compiled
    # the forced path is the reference itself: bit-identical to compiled=False
    ref = BenchModel(P, DT, compiled=False)
    sched = _schedule("one open, reconfigured")
    assert _run(forced, sched, 4100)[0] == _run(ref, sched, 4100)[0]


def test_a_process_without_numba_imports_and_runs_the_reference(tmp_path):
    # numba made unimportable (as after a plain `pip install enps-hil`): the model still runs
    code = ("import sys; sys.modules['numba'] = None\n"
            "from hil.bench.model import BenchCommand, BenchModel\n"
            "from hil.bench.profile import load_bench\n"
            "m = BenchModel(load_bench(), 1e-3)\n"
            "s, fb = m.step(m.reset(), BenchCommand(speed_ref=10.0, drive_enable=True))\n"
            "print(m.compiled, fb.drive.state.name)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "RUN"]
