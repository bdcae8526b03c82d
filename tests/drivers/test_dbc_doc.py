"""drivers/README.md is generated from the DBC: regenerating it must give the committed file."""

from hil.lab import dbc_doc


def test_readme_is_up_to_date(capsys):
    assert dbc_doc.main(["--check"]) == 0, capsys.readouterr().err
