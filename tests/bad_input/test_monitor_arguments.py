"""``hil monitor``: a filter it cannot read, or a recording it cannot write, is one line naming
it, exit 2."""

import pytest

ROWS = [
    (["monitor", "--bus", "virtual:m", "--filter", "zz:qq"], ["--filter", "'zz:qq'", "ID:MASK"]),
    (["monitor", "--bus", "virtual:m", "--filter", "NO_SUCH_FRAME"], ["--filter", "NO_SUCH_FRAME"]),
    (["monitor", "--bus", "virtual:m", "--log-file", "/no/such/folder/x.log"],
     ["/no/such/folder/x.log", "cannot write"]),
]


@pytest.mark.parametrize("argv, words", ROWS, ids=[" ".join(r[0][3:]) for r in ROWS])
def test_monitor_refuses(fails, argv, words):
    fails(argv, *words)
