"""Reading a YAML file safely, with one-line errors naming the file and line and a key given
twice in one mapping refused (the profiles, scenarios and bus mappings all come this way)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from enps_drivers.errors import ConfigError


class _DuplicateKey(yaml.YAMLError):
    pass


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader refusing a key given twice in one mapping: YAML says keys are unique, and
    PyYAML would keep the last one without a word."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # '<<: *base' is meant to be overridden
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.setdefault(key, key_node)
                except TypeError:
                    continue  # unhashable: SafeLoader refuses it itself
                if first is not key_node:
                    raise _DuplicateKey(f"key {key!r} given twice (lines {first.start_mark.line + 1} "
                                        f"and {key_node.start_mark.line + 1})")
        return super().construct_mapping(node, deep)


def load_yaml(path: str | Path) -> Any:
    """Read a YAML file safely (no Python object tags); errors name the file and line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(path, None, "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(path, None, f"cannot read: {exc}") from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader)
    except _DuplicateKey as exc:
        raise ConfigError(path, None, str(exc)) from None
    except ValueError as exc:  # an integer of more digits than Python converts
        raise ConfigError(path, None, f"not valid YAML: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(path, None, f"not valid YAML: {where}{problem}") from None
