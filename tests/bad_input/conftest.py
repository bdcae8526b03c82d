"""The bad-input suite: every user mistake ends in exit status 2 and one line naming what is
wrong, never a traceback. Each test module here holds a table of (arguments, words the line must
contain) for one area and runs it through :func:`hil_fails`.

The command runs in-process (``hil.cli.main``): an exception that escapes it is a traceback a
user would have seen, and fails the row.
"""

from __future__ import annotations

import pytest

from hil.cli import main


def hil_fails(capsys, argv: list[str], *words: str) -> str:
    """Run ``hil ARGV``; assert exit 2 and one line ``hil: …`` on stderr containing every one of
    ``words`` (case-insensitive); return that line."""
    capsys.readouterr()
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:          # argparse's own errors exit 2 with a usage line
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2, f"hil {' '.join(map(str, argv))}: exit {code}, stderr {err!r}"
    lines = err.splitlines()
    last = lines[-1] if lines else ""
    # argparse prints "usage: …" then "hil …: error: …"; ours prints exactly one line
    assert last.startswith("hil"), f"no error line: {err!r}"
    assert "Traceback" not in err
    if ": error: " not in last:
        assert len(lines) == 1, f"more than one line: {err!r}"
    low = last.lower()
    for w in words:
        assert w.lower() in low, f"{w!r} not in {last!r}"
    return last


@pytest.fixture
def fails(capsys):
    """``fails(argv, *words)``: see :func:`hil_fails`."""
    return lambda argv, *words: hil_fails(capsys, argv, *words)
