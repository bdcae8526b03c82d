"""profiles/ship.yaml, hil.ship.profile.load_ship, and the propeller/resistance commands."""

import copy

import pytest
import yaml

from hil.cli import main
from hil.errors import ConfigError
from hil.ship.profile import default_ship_path, load_ship


def test_default_profile_holds_table_i():
    """Nounou et al. 2018, Appendix A, Table I."""
    sp = load_ship()
    assert (sp.ship.length_m, sp.ship.breadth_m, sp.ship.mass_kg) == (25.0, 6.0, 351e3)
    p = sp.propeller
    assert (p.D, p.Z, p.pd, p.ae_a0, p.rho) == (0.9, 4, 0.9, 0.8, 1025.0)
    assert load_ship("ship") == load_ship(default_ship_path()) == sp


@pytest.fixture()
def write_variant(tmp_path):
    base = yaml.safe_load(default_ship_path().read_text())

    def write(edit):
        data = copy.deepcopy(base)
        edit(data)
        path = tmp_path / "bad.yaml"
        path.write_text(yaml.safe_dump(data))
        return path
    return write


def _set(section, key, value):
    def edit(data):
        data[section][key] = value
    return edit


def _drop(section, key):
    def edit(data):
        del data[section][key]
    return edit


CASES = [
    (_drop("hull", "wetted_area_m2"), "hull.wetted_area_m2: missing"),
    (_set("ship", "mass_kg", "heavy"), "ship.mass_kg: expected a number in kg, got str 'heavy'"),
    (_set("ship", "mass_kg", -351000), "ship.mass_kg: expected >= 1 kg, got -351000"),
    (_set("propeller", "pd", 1.6), "propeller.pd: expected <= 1.4, got 1.6"),
    (_set("propeller", "Z", 4.5), "propeller.Z: expected an integer, got float 4.5"),
    (_set("ship", "tt", 0.1), "ship.tt: unknown key"),
    (_set("propulsion", "torque_max_Nm", 1000.0), "propulsion: torque_max_Nm 1000 is below"),
]


@pytest.mark.parametrize("edit, message", CASES)
def test_profile_errors_name_file_and_key(write_variant, edit, message):
    path = write_variant(edit)
    with pytest.raises(ConfigError) as err:
        load_ship(path)
    assert str(err.value).startswith(f"{path}: {message}")
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("command", ["propeller", "resistance"])
@pytest.mark.parametrize("edit, message", CASES[:4])
def test_commands_report_a_bad_profile_in_one_line_and_exit_2(write_variant, capsys, command,
                                                              edit, message):
    path = write_variant(edit)
    assert main([command, "--ship", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith(f"hil: {path}: {message}")
    assert err.endswith("\n") and err.count("\n") == 1


def test_propeller_command_prints_fig_3_from_zero_to_zero_thrust(capsys, tmp_path):
    plot = tmp_path / "fig3.png"
    assert main(["propeller", "--points", "11", "--plot", str(plot)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "J,KT,KQ,eta0" and len(lines) == 12
    first, last = (list(map(float, line.split(","))) for line in (lines[1], lines[-1]))
    assert first[0] == 0.0 and first[3] == 0.0
    assert abs(last[1]) < 5e-7  # KT = 0 at the last J
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_propeller_command_overrides_are_range_checked(capsys):
    assert main(["propeller", "--pd", "1.6"]) == 2
    assert capsys.readouterr().err == ("hil propeller: argument --pd: expected <= 1.4, got 1.6 "
                                       "(see hil propeller --help)\n")
    assert main(["propeller", "--z", "3", "--pd", "1.2", "--ae", "0.5", "--points", "3"]) == 0
    assert capsys.readouterr().out.startswith("J,KT,KQ,eta0\n0.0000,")


def test_resistance_command_prints_fig_4(capsys):
    assert main(["resistance", "--max-kt", "12", "--step-kt", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "speed_kt,rt_N,pe_W" and len(lines) == 14
    kt, rt, pe = map(float, lines[11].split(","))
    assert kt == 10.0 and 2.5e4 <= rt <= 3e4  # Fig. 4: about 2.5-3·10⁴ N at 10 kt
    assert pe == pytest.approx(rt * 10 * 1852 / 3600, rel=1e-3)
    assert main(["resistance", "--max-kt", "-1"]) == 2
