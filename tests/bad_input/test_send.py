"""``hil send``: each mistake is one line naming the frame or signal, exit 2, nothing sent."""

import pytest

ROWS = [
    (["send", "--bus", "virtual:x", "NO_SUCH_FRAME"], ["no frame named NO_SUCH_FRAME"]),
    (["send", "--bus", "virtual:x", "HOST_CMD", "Speed=1"], ["HOST_CMD", "no signal", "Speed"]),
    (["send", "--bus", "virtual:x", "HOST_CMD", "SpeedRef=3000.1"],
     ["HOST_CMD.SpeedRef", "above maximum 3000"]),
    (["send", "--bus", "virtual:x", "HOST_CMD", "LoadTorqueRef=-31"],
     ["HOST_CMD.LoadTorqueRef", "below minimum -30"]),
    (["send", "--bus", "virtual:x", "HOST_CMD", "Tick=ten"], ["HOST_CMD.Tick", "not a number"]),
    (["send", "--bus", "virtual:x", "HOST_CMD", "Tick=nan"], ["HOST_CMD.Tick", "not a finite"]),
    (["send", "--bus", "virtual:x", "HOST_CMD", "Tick"], ["HOST_CMD", "expected Signal=value"]),
    (["send", "--bus", "virtual:x", "HOST_CMD", "CRC=3"], ["HOST_CMD.CRC", "filled by the codec"]),
    (["send", "--bus", "virtual:x", "BENCH_CTRL", "CommFault=LOUD"],
     ["BENCH_CTRL.CommFault", "not a number", "SILENT"]),
    (["send", "--bus", "virtual:x", "HOST_CMD", "--count", "0"], ["--count"]),
    (["send", "--bus", "nosuch:x", "HOST_CMD"], ["unknown CAN interface 'nosuch'"]),
]


@pytest.mark.parametrize("argv, words", ROWS, ids=[" ".join(r[0][3:]) for r in ROWS])
def test_send_refuses(fails, argv, words):
    fails(argv, *words)
