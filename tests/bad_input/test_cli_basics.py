"""Bad command-line values common to every command (the suite's first rows)."""

import pytest

ROWS = [
    (["simulate", "--cycle", "no_such_cycle"], "no_such_cycle"),
    (["sil", "--scenario", "no_such_scenario"], "no_such_scenario"),
]


@pytest.mark.parametrize("argv, word", ROWS, ids=[" ".join(r[0]) for r in ROWS])
def test_one_line_and_exit_2(fails, argv, word):
    fails(argv, word)
