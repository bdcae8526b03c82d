"""The reference simulation against independent results: the equilibrium a root finder gives
(hil.ship.motion.steady_state, brentq on Tp(1−t) = Rt — the relation of the paper's Fig. 14)
and the speed loop's tracking."""

import math

import numpy as np
import pytest

from hil.cli import main
from hil.cycles import load_cycle
from hil.ship.plant import load_plant
from hil.results import read_csv
from hil.ship.motion import steady_state
from hil.simulate import SimOptions, simulate, speed_gains
from hil.units import kt_to_m_s, rpm_to_rad_s


@pytest.fixture(scope="module")
def settled(tmp_path_factory):
    p = tmp_path_factory.mktemp("c") / "hold.yaml"
    p.write_text("description: hold\npoints: [[0, 0], [20, 850], [900, 850]]\n")
    plant = load_plant()
    return plant, simulate(plant, load_cycle(p), SimOptions(dt=0.02, record_dt=1.0))


def test_settles_at_the_root_finder_equilibrium(settled):
    plant, table = settled
    eq = steady_state(plant.profile, rpm_to_rad_s(850.0))
    vs_end = kt_to_m_s(table["vs_kt"][-1])
    assert vs_end == pytest.approx(eq.vs, rel=1e-4)
    assert table["qp_Nm"][-1] == pytest.approx(eq.qp, rel=1e-4)
    # Fig. 14's steady relation with thrust deduction: Tp·(1 − t) = Rt
    t = plant.profile.ship.t
    assert table["tp_N"][-1] * (1 - t) == pytest.approx(table["rt_N"][-1], rel=1e-4)


def test_shaft_tracking_error_is_the_pi_disturbance_response(settled):
    # A PI speed loop on an inertia rejects a slowly varying load torque Qp(t) with the
    # quasi-steady error e = (dQp/dt)/ki (final-value theorem on the disturbance-to-error
    # transfer s/(Jt·s² + kp·s + ki) for a ramp): the shaft's lag behind its reference while the
    # ship gathers way must be exactly that, and vanish as the ship settles.
    plant, table = settled
    ki = speed_gains(plant.propulsion.Jt, plant.propulsion.torque_max_Nm, SimOptions.speed_bandwidth).ki
    t = table["t_s"]
    err = (table["omega_ref_rpm"] - table["omega_rpm"]) * math.pi / 30
    dqp_dt = np.gradient(table["qp_Nm"], t)
    hold = (t >= 40) & (t <= 150)
    assert err[hold] == pytest.approx(dqp_dt[hold] / ki, rel=0.1, abs=1e-7)
    assert abs(err[-1]) < 1e-9


def test_first_order_torque_loop_settles_to_the_same_point(settled, tmp_path):
    plant, ideal = settled
    p = tmp_path / "hold.yaml"
    p.write_text("description: hold\npoints: [[0, 0], [20, 850], [900, 850]]\n")
    lagged = simulate(plant, load_cycle(p), SimOptions(dt=0.02, record_dt=1.0, torque_loop="first_order"))
    assert lagged["vs_kt"][-1] == pytest.approx(ideal["vs_kt"][-1], rel=1e-6)


def test_cli_writes_the_run_directory(tmp_path, capsys):
    assert main(["simulate", "--cycle", "maneuver_120s", "--out", str(tmp_path), "--no-figures"]) == 0
    cols = read_csv(tmp_path / "signals.csv")
    for name in ("t_s", "omega_ref_rpm", "omega_rpm", "torque_ref_Nm", "torque_Nm", "vs_kt",
                 "qp_Nm", "tp_N", "rt_N", "pe_W", "pa_W", "J"):
        assert name in cols and all(map(math.isfinite, cols[name]))
    assert cols["t_s"][-1] == pytest.approx(120.0)
    assert (tmp_path / "summary.json").is_file()


@pytest.mark.parametrize("edit, key", [
    (("mass_kg: 351000", "mass_kg: -351000"), "ship.mass_kg"),
    (("pd: 0.9", "pd: 1.6"), "propeller.pd"),
    (("mass_kg: 351000", "mass_kg: heavy"), "ship.mass_kg"),
])
def test_bad_profile_exits_2_with_one_line(tmp_path, capsys, edit, key):
    from hil.profiles import resolve
    text = resolve("ship", "").read_text()
    assert edit[0] in text
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace(edit[0], edit[1], 1))
    assert main(["simulate", "--ship", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"hil: {bad}: {key}: ") and "\n" not in err
