"""Bad input of the operator console's commands."""


def test_attach_to_a_directory_that_is_no_run(fails, tmp_path):
    fails(["console", "--attach", tmp_path], "console.json", str(tmp_path))


def test_attach_to_an_unreadable_console_json(fails, tmp_path):
    (tmp_path / "console.json").write_text("{not json")
    fails(["console", "--attach", tmp_path], "console.json", "unreadable")
