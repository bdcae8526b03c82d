"""``hil check``: a malformed argument is one line and exit 2 (an adapter that does not open is
a failed check, exit 1: tests/bringup)."""

import pytest

ROWS = [
    (["check", "--bus", "vcan0"], ["expected INTERFACE:CHANNEL"]),
    (["check", "--bus", "socketcan:can0@fast"], ["bit rate 'fast' is not an integer"]),
    (["check", "--bus", "virtual:x", "--commands", "0"], ["--commands"]),
    (["check", "--bus", "virtual:x", "--rate", "1e9"], ["--rate"]),
]


@pytest.mark.parametrize("argv, words", ROWS, ids=[" ".join(r[0][1:]) for r in ROWS])
def test_check_refuses(fails, argv, words):
    fails(argv, *words)
