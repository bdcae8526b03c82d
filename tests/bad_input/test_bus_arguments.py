"""Bus options: two options giving the same thing, a malformed one, a bus nobody names, or a
python-can configuration python-can refuses: one line naming it, exit 2, on every command that
opens a bus (before anything is loaded or sent)."""

import pytest

#: every command that opens a bus, with the arguments it needs besides the bus
COMMANDS = {
    "run": ["run", "--duration", "1"],
    "bench": ["bench"],
    "demo": ["demo", "--duration", "1"],
    "check": ["check"],
    "send": ["send", "HOST_CMD"],
    "monitor": ["monitor", "--duration", "1"],
    "replay play": ["replay", "play", "no-such-trace.blf"],
    "replay live": ["replay", "live", "no-such-trace.blf"],
}

ROWS = [
    (["--bus", "virtual:x", "-i", "virtual"], ["--bus virtual:x", "-i/--interface", "interface"]),
    (["--bus", "virtual:x", "-c", "y"], ["--bus virtual:x", "-c/--channel", "channel"]),
    (["--bus", "virtual:x@500000", "-b", "250000"], ["--bus virtual:x@500000", "-b/--bitrate", "bit rate"]),
    (["-i", "virtual", "-c", "x", "--bus-kwargs", "bitrate=500000"], ["--bus-kwargs bitrate", "-b/--bitrate"]),
    (["-i", "virtual", "-c", "x", "--bus-kwargs", "can_filters=1"], ["--bus-kwargs can_filters", "filters"]),
    (["-i", "virtual", "-c", "x", "--bus-kwargs", "x"], ["--bus-kwargs", "expected KEY=VALUE", "'x'"]),
    (["--bus", "slcan:/dev/ttyACM0@115200", "--bus-kwargs", "tty_baudrate=9600"],
     ["--bus slcan:/dev/ttyACM0@115200", "tty_baudrate"]),
    (["-i", "virtual", "-c", "x", "-b", "fast"], ["-b/--bitrate", "expected an integer"]),
    (["-i", "virtual", "-c", "x", "-b", "2000000"], ["-b/--bitrate", "expected <= 1e+06"]),
    (["-i", "virtual", "-c", "x", "--data-bitrate", "2000000"], ["data bit rate", "--fd"]),
    (["-i", "warpdrive", "-c", "0"], ["unknown CAN interface 'warpdrive'"]),
    (["--bus", "vcan0"], ["expected INTERFACE:CHANNEL"]),
]


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("bus, words", ROWS, ids=[" ".join(r[0]) for r in ROWS])
def test_bus_options_refused(fails, home, command, bus, words):
    # --bus-kwargs takes every word after it (as python-can's does): the bus options go last
    fails(COMMANDS[command] + bus, *words)


@pytest.mark.parametrize("command", [c for c in COMMANDS if c not in ("demo", "replay live")])
def test_no_bus_named_anywhere(fails, home, command):
    fails(COMMANDS[command], "no bus given", "python-can's configuration names none")


@pytest.mark.parametrize("command", [c for c in COMMANDS if c not in ("demo", "replay live")])
def test_a_configuration_python_can_refuses(fails, home, command):
    (home / ".canrc").write_text("[default]\ninterface = warpdrive\nchannel = 0\n")
    fails(COMMANDS[command], "python-can's configuration", "warpdrive")
