"""docs/design/architecture.md, purity rules: drivers never import physics."""

import ast
from pathlib import Path

import drivers

PHYSICS = ("hil.ship", "hil.machines", "hil.bench", "hil.emulation")


def test_drivers_import_no_physics():
    for path in Path(drivers.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            for name in names:
                assert not name.startswith(PHYSICS), f"{path.name} imports {name}"
