"""docs/design/architecture.md, purity rules: the CAN side (drivers) imports nothing of the
runtime (hil): physics, host and commands build on drivers, never the other way round."""

import ast
from pathlib import Path

import enps_drivers



def test_drivers_import_nothing_of_hil():
    for path in Path(enps_drivers.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            for name in names:
                assert name != "hil" and not name.startswith("hil."), f"{path.name} imports {name}"
