"""Bad arguments to ``hil lab``: an unknown module, none at all, and a bad argument of the module
itself (passed on to it, so its own parser says what is wrong)."""

import pytest

ROWS = [
    (["lab", "no_such_study"], ("no_such_study", "invalid choice")),
    (["lab"], ("NAME", "required")),
    (["lab", "dbc_doc", "--no-such-option"], ("unrecognized arguments", "--no-such-option")),
]


@pytest.mark.parametrize("argv, words", ROWS, ids=[" ".join(r[0]) for r in ROWS])
def test_one_line_and_exit_2(fails, argv, words):
    fails(argv, *words)
