"""The distribution (pyproject.toml) carries every package of the tree, the drivers/ folder
under the name enps_drivers, and every data file a run needs: a package or a file forgotten
there works in a checkout and fails only once installed from a wheel."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _tree_packages() -> set[str]:
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "hil").rglob("__init__.py")}
    return found | {"enps_drivers", "hil._profiles"}


def test_every_package_of_the_tree_is_listed_and_drivers_is_not_a_top_level_name():
    assert set(CONFIG["packages"]) == _tree_packages()
    assert CONFIG["package-dir"] == {"enps_drivers": "drivers", "hil._profiles": "profiles"}
    assert "drivers" not in CONFIG["packages"]


def test_every_data_file_is_matched_by_a_package_data_pattern():
    data = CONFIG["package-data"]
    for package, folder in (("enps_drivers", "drivers"), ("hil._profiles", "profiles"),
                            ("hil.console", "hil/console")):
        base = ROOT / folder
        files = [f for f in base.rglob("*") if f.is_file() and f.suffix not in (".py", ".pyc")
                 and "__pycache__" not in f.parts]
        assert files, folder
        for f in files:
            rel = f.relative_to(base)
            assert any(rel.match(pattern) and len(rel.parts) == len(Path(pattern).parts)
                       for pattern in data[package]), f"{f.relative_to(ROOT)} is in no wheel"
