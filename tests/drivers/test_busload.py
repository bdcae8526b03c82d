"""Worst-case bus load: Davis et al. 2007 frame length, the schedule of
docs/design/protocol.md, the hil command."""

import pytest

from hil.cli import main
from hil.errors import ConfigError

from enps_drivers.busload import bus_load, check_bus_load, frame_bits


def test_frame_length_worst_case():
    # Davis et al. 2007 (Real-Time Systems 35:239-272): an 8-byte frame with an 11-bit
    # identifier is at most 135 bits long including the 3-bit interframe space
    assert frame_bits(8) == 135


def test_design_schedule_load():
    # the bench DBC's schedule: four 8-byte frames per tick (HOST_CMD, HOST_RECEIPT, DRIVE_FB,
    # LOAD_FB) plus DRIVE_FB2 every 10th tick, 135 bits each (docs/design/protocol.md; Davis et al., above)
    expected = (4 + 1 / 10) * 135 * 1000 / 1_000_000
    assert bus_load(1000, 1_000_000).load == pytest.approx(expected)
    assert bus_load(500, 500_000).load == pytest.approx(expected)   # 500 kbit/s at 500 Hz


def test_refuses_overload():
    with pytest.raises(ConfigError, match="above the 70 % limit"):
        check_bus_load(2000, 500_000, 0.7)


def test_cli(capsys):
    assert main(["busload", "--rate", "1000", "--bitrate", "1000000"]) == 0
    assert "55.4 %" in capsys.readouterr().out         # 553.5 bits per tick, as above
    assert main(["busload", "--rate", "2000", "--bitrate", "500000", "--limit", "0.7"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hil: ") and err.count("\n") == 1
