"""Bad numbers, profiles, scenarios and cycles: each is refused with exit 2 and one line naming
what is wrong, never a traceback, a hang, or a run on a nonsense value.

Every bound asserted here is the one the profile or option declares (hil.config.param,
hil.cli.number); the bad files are the shipped profiles with one value changed, written to
tmp_path.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

PROFILES = Path(__file__).resolve().parents[2] / "profiles"


def profile(tmp_path: Path, name: str, path: str, value, text: str | None = None) -> str:
    """The shipped profile ``name`` (ship, bench, host) with the dotted key ``path`` set to
    ``value``, or the file ``text`` as given; returns where it was written."""
    out = tmp_path / f"{name}.yaml"
    if text is None:
        tree = yaml.safe_load((PROFILES / f"{name}.yaml").read_text())
        node, keys = tree, path.split(".")
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
        text = yaml.safe_dump(tree, sort_keys=False)
    out.write_text(text)
    return str(out)


def scenario(tmp_path: Path, *events: str) -> str:
    p = tmp_path / "scenario.yaml"
    p.write_text("description: test\nevents:\n" + "".join(f"  - {e}\n" for e in events))
    return str(p)


def cycle(tmp_path: Path, *points: str) -> str:
    p = tmp_path / "cycle.yaml"
    p.write_text("description: test\npoints:\n" + "".join(f"  - {q}\n" for q in points))
    return str(p)


def sil(tmp_path: Path, *argv) -> list:
    """A sil run into a new folder below ``tmp_path`` (a run folder holds one run)."""
    n = sum(1 for p in tmp_path.iterdir() if p.name.startswith("run")) if tmp_path.exists() else 0
    return ["sil", "--mechanical", "--no-figures", "--out", tmp_path / f"run{n}", *argv]


# --- the command line: (argv, words of the line) --------------------------------------------

BENCH = ["bench", "--bus", "virtual:bad-input", "--no-rt", "--idle-exit", "0.1"]

ARGUMENTS = [
    (BENCH + ["--rate", "-5"], "--rate", "expected >= 100 Hz, got -5"),
    (BENCH + ["--rate", "nan"], "--rate", "finite"),
    (BENCH + ["--rate", "inf"], "--rate", "finite"),
    (BENCH + ["--rate", "0"], "--rate", "expected >= 100 Hz, got 0"),       # was: the profile's
    (BENCH + ["--rate", "1e9"], "--rate", "expected <= 5000 Hz"),
    (BENCH + ["--watchdog-ms", "nan"], "--watchdog-ms", "finite"),
    (BENCH + ["--watchdog-ms", "1e12"], "--watchdog-ms", "expected <= 1000 ms"),  # was: no watchdog
    (BENCH + ["--watchdog-ms", "0"], "--watchdog-ms", "expected >= 1 ms"),
    (BENCH + ["--watchdog-ms", "50", "--disable-watchdog"], "--disable-watchdog", "not allowed"),
    (["bench", "--bus", "virtual:bad-input", "--no-rt", "--idle-exit", "nan"], "--idle-exit", "finite"),
    (["bench", "--bus", "virtual:bad-input", "--no-rt", "--idle-exit", "-1"], "--idle-exit", "> 0 s"),
    (BENCH + ["--cpu", "-1"], "--cpu", "expected >= 0, got -1"),
    (BENCH + ["--cpu", "1.5"], "--cpu", "expected an integer"),
    (BENCH + ["--cpu", str(10 ** 30)], "--cpu", "expected <= 1023"),
    (["simulate", "--dt", "1e-12"], "--dt", "expected >= 0.001 s"),        # was: a hang
    (["simulate", "--dt", "0.5"], "--dt", "expected <= 0.1 s"),
    (["simulate", "--dt", "nan"], "--dt", "finite"),
    (["sil", "--duration", "0"], "--duration", "expected > 0 s"),
    (["sil", "--duration", "1e300"], "--duration", "expected <= 86400 s"),
    (["sil", "--duration", "abc"], "--duration", "expected a number, got 'abc'"),
    (["demo", "--duration", "-1"], "--duration", "expected > 0 s"),
    (["monitor", "--bus", "virtual:bad-input", "--duration", "inf"], "--duration", "finite"),
    (["run", "--bus", "virtual:bad-input", "--cpu", "-2"], "--cpu", "expected >= 0"),
    (["run", "--bus", "virtual:bad-input", "--busload-limit", "2"], "--busload-limit", "expected <= 1"),
    (["propeller", "--z", "9"], "--z", "expected <= 7, got 9"),
    (["propeller", "--pd", "inf"], "--pd", "finite"),
    (["propeller", "--points", "10000000000"], "--points", "expected <= 10000"),
    (["propeller", "--plot", "x.xyz"], "--plot", "x.xyz", ".png"),           # was: a traceback
    (["resistance", "--step-kt", "1e-12"], "--step-kt", "expected >= 0.001 kt"),
    (["resistance", "--max-kt", "1e-300"], "--max-kt", "expected >= 0.1 kt"),
    (["resistance", "--plot", "fig4.nope"], "--plot", ".svg"),
    (["busload", "--rate", "1e-300"], "--rate", "expected >= 100 Hz"),
    (["busload", "--bitrate", "0"], "--bitrate", "expected >= 5000"),
    (["replay", "play", "t.blf", "--bus", "virtual:bad-input", "--only", "99999999999"],
     "--only", "no CAN frame ID"),                                           # was: sent nothing, exit 0
    (["replay", "play", "t.blf", "--bus", "virtual:bad-input", "--speed", "inf"], "--speed", "finite"),
]


def rows(table, n):
    """Table rows as (the first n items..., the words of the line)."""
    return [(*r[:n], r[n:]) for r in table]


@pytest.mark.parametrize("argv, words", rows(ARGUMENTS, 1),
                         ids=[" ".join(a[0][6:] if a[0][0] == "bench" else a[0]) for a in ARGUMENTS])
def test_bad_numbers_on_the_command_line(fails, argv, words):
    fails(argv, *words)


# --- profiles: (profile, dotted key, value, words) -------------------------------------------

PROFILE_VALUES = [
    ("ship", "propeller.D", 1e308, "propeller.D", "expected <= 15 m"),     # was: OverflowError
    ("ship", "propeller.D", 10 ** 30, "propeller.D", "expected <= 15 m"),
    ("ship", "propulsion.Jt", 1e-300, "propulsion.Jt", "expected >= 0.001"),  # was: IndexError
    ("ship", "ship.mass_kg", 1e-300, "ship.mass_kg", "expected >= 1 kg"),
    ("ship", "hull.length_m", 1e308, "hull.length_m", "expected <= 500 m"),
    ("ship", "propulsion.f", 1000.0, "propulsion", "all the rated torque"),
    ("ship", "hull.cw_curve", [[0.0, 0.0], [0.5, 7.0]], "hull.cw_curve[1][1]", "expected <= 0.1"),
    ("bench", "min_sub_rate_hz", 1e308, "min_sub_rate_hz", "expected <= 1e+06 Hz"),
    ("bench", "pmsm.f", 1e308, "pmsm.f", "expected <= 10"),
    ("bench", "pmsm.j", 1e308, "pmsm.j", "expected <= 10"),
    ("bench", "drive.torque_limit", 1e-300, "drive.torque_limit", "expected >= 0.01"),
    ("bench", "drive.speed_bandwidth_hz", 1e308, "drive.speed_bandwidth_hz", "expected <= 500 Hz"),
    ("bench", "thermal.t_ambient", 1e6, "thermal.t_ambient", "expected <= 60"),
    ("host", "supervisor.arm_s", 60, "supervisor.arm_s", "expected <= 10 s"),
    ("host", "supervisor.settle_s", 6, "supervisor", "shorter than start_timeout_s"),
    ("host", "supervisor.ramp_rpm_s", 1e308, "supervisor.ramp_rpm_s", "expected <= 100000"),
    ("host", "record.flush_interval_s", 1e-300, "record.flush_interval_s", "expected >= 0.001 s"),
]


@pytest.mark.parametrize("name, key, value, words", rows(PROFILE_VALUES, 3),
                         ids=[f"{r[0]} {r[1]}={r[2]!r}" for r in PROFILE_VALUES])
def test_a_profile_value_out_of_its_range(fails, tmp_path, name, key, value, words):
    p = profile(tmp_path, name, key, value)
    fails(sil(tmp_path, f"--{name}", p), p, *words)


def test_a_bench_whose_speed_loop_cannot_beat_its_friction(fails, tmp_path):
    tree = yaml.safe_load((PROFILES / "bench.yaml").read_text())
    tree["drive"]["speed_bandwidth_hz"], tree["drive"]["speed_damping"] = 0.1, 0.1
    tree["pmsm"]["f"] = 10.0          # 2ζωn·Jb = 0.0012 < fb = 10.002 N·m·s/rad
    p = profile(tmp_path, "bench", "", None, yaml.safe_dump(tree))
    fails(sil(tmp_path, "--bench", p), p, "cannot overcome the bench friction")


@pytest.mark.parametrize("text, words", [
    ("D: 0.9\nD: 1.9\n", ("key 'D' given twice (lines 1 and 2)",)),
    ("rate_hz: 1000\nsupervisor:\n  arm_s: 0.05\n  arm_s: 5\n", ("key 'arm_s'", "lines 3 and 4")),
    ("rate_hz: 1" + "0" * 5000 + "\n", ("not valid YAML",)),      # more digits than int() takes
])
def test_duplicate_keys_and_unreadable_numbers(fails, tmp_path, text, words):
    p = profile(tmp_path, "host", "", None, text)
    fails(sil(tmp_path, "--host", p), p, *words)


def test_a_duplicate_key_in_the_ship_is_refused_by_every_command(fails, tmp_path):
    text = (PROFILES / "ship.yaml").read_text().replace("  D: 0.9 ", "  D: 0.9\n  D: 1.9 ")
    p = profile(tmp_path, "ship", "", None, text)
    for argv in (["propeller", "--ship", p], ["simulate", "--ship", p, "--out", tmp_path / "s"]):
        fails(argv, p, "key 'D' given twice")


def test_a_full_scale_model_that_diverges_is_one_line(fails, tmp_path):
    p = profile(tmp_path, "ship", "ship.mass_kg", 1.0)   # a 25 m hull weighing 1 kg
    fails(["simulate", "--ship", p, "--cycle", "maneuver_120s", "--no-figures",
           "--out", tmp_path / "s"], "diverged at t =", "ship of 1 kg")


# --- scenarios and cycles --------------------------------------------------------------------

SCENARIOS = [
    (("{t: 10, open_phases: []}",), "events[0]", "open_phases is empty"),    # was: comm fault None
    (("{t: 10, close_phases: []}",), "events[0]", "close_phases is empty"),
    (("{t: 10, open_phases: [1]}", "{t: 20, open_phases: [1]}"), "events[1].open_phases",
     "phase 1 is already open"),
    (("{t: 10, close_phases: [2]}",), "events[0].close_phases", "phase 2 is not open"),
    (("{t: 10, open_phases: [1, 3]}", "{t: 20, close_phases: [3, 4]}"), "events[1].close_phases",
     "phase 4 is not open"),
    (("{t: 10, open_phases: [2, 2]}",), "events[0]", "lists a phase twice"),
    (("{t: 1.0e+300, reconfigure: true}",), "events[0].t", "expected <= 86400 s"),
    (("{t: 10, comm: drop, value: 100000000000000000000}",), "events[0].value", "expected <= 65535"),
]


@pytest.mark.parametrize("events, words", rows(SCENARIOS, 1), ids=[" ".join(s[0]) for s in SCENARIOS])
def test_a_bad_scenario(fails, tmp_path, events, words):
    p = scenario(tmp_path, *events)
    fails(sil(tmp_path, "--scenario", p), p, *words)


def test_an_empty_phase_list_is_refused_by_demo_and_bench_too(fails, tmp_path):
    p = scenario(tmp_path, "{t: 10, open_phases: []}")
    fails(["demo", "--no-rt", "--scenario", p, "--out", tmp_path / "d"], p, "open_phases is empty")
    fails(BENCH + ["--scenario", p], p, "open_phases is empty")


@pytest.mark.parametrize("points, words", [
    (("[0, 0]", "[1.0e+300, 100]"), ("points[1][0]", "expected <= 86400 s")),  # was: a hang
    (("[0, 0]", "[10, .nan]"), ("points[1][1]", "finite")),
    (("[0, 0]", "[10, 1.0e+308]"), ("points[1][1]", "expected <= 5000 rpm")),
])
def test_a_bad_cycle(fails, tmp_path, points, words):
    p = cycle(tmp_path, *points)
    fails(["simulate", "--cycle", p, "--no-figures", "--out", tmp_path / "s"], p, *words)


# --- a run that never reaches RUN ------------------------------------------------------------

def test_sil_that_ends_before_run_says_where_it_ended(fails, tmp_path):
    # was: TypeError formatting the comparison of no samples
    fails(sil(tmp_path, "--duration", "1e-9"), "nothing in RUN", "ended in SAFE", "cycle complete")
    # the drive goes silent at the start: the host faults before it arms
    p = scenario(tmp_path, "{t: 0, comm: silent, target: drive}")
    fails(sil(tmp_path, "--scenario", p, "--duration", "5"),
          "nothing in RUN", "ended in FAULT", "drive controller lost")


# --- a report of files not of this program's shape --------------------------------------------

@pytest.mark.parametrize("files", [
    {"summary.json": '{"command": "sil"}', "manifest.json": '{"sources": 5}'},   # was: AttributeError
    {"summary.json": '{"peaks": 5}'},
    {"summary.json": '{"host_events": 5}'},
    {"summary.json": '{"wall_time_s": "x"}'},
], ids=lambda f: " ".join(f"{k}={v}" for k, v in f.items()))
def test_a_report_of_json_not_written_by_this_program(fails, tmp_path, files):
    run = tmp_path / "run"
    run.mkdir()
    for name, text in files.items():
        json.loads(text)            # valid JSON: only its shape is wrong
        (run / name).write_text(text)
    fails(["report", run, "--no-reference"], str(run), "not one this program wrote")
