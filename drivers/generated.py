"""Functions written out as Python source, once per frame, from the DBC and the mapping: the
per-tick path's packers, checks, senders and ingests, with their constants folded in. The
source is always this package's own, never text from a file or a bus.

Each source is also kept (:data:`sources`) as a *factory*: the same text inside a function
whose parameters are the names it uses, returning what it defines. ``hil compile``
(hil.compiled) compiles the factories of the bench's own frames with Cython; :func:`define`
then calls a compiled factory with the namespace instead of running the text, where one was
built from exactly this text. ``HIL_COMPILED_MODULES=off`` runs the text, compiled or not.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.machinery
import importlib.util
import os
import sys
import textwrap
from pathlib import Path

OFF_VARIABLE = "HIL_COMPILED_MODULES"
DIR_VARIABLE = "HIL_COMPILED_DIR"     # where the copies live instead of the __pycache__s
#: digest -> factory source of every text defined in this process (what hil compile builds)
sources: dict[str, str] = {}


def define(source: str, label: str, namespace: dict | None = None) -> dict:
    """Run ``source`` in ``namespace`` (the names it uses) and return that namespace, now with
    the functions it defines; ``label`` names them in tracebacks and profiles."""
    ns = {} if namespace is None else namespace
    digest, factory = _factory(source, ns)
    sources[digest] = factory
    built = _load(digest) if enabled() else None
    if built is not None:
        ns.update(built(**ns))
        return ns
    exec(compile(source, label, "exec"), ns)  # noqa: S102 (own source, see the module docstring)
    return ns


def module_name(digest: str) -> str:
    return f"{__package__}._generated_{digest}"


def compiled_path(digest: str) -> Path:
    """Where a compiled factory lives: this package's __pycache__ (or $HIL_COMPILED_DIR),
    named by its text's hash."""
    root = os.environ.get(DIR_VARIABLE)
    folder = Path(root) if root else Path(__file__).parent / "__pycache__"
    return folder / "generated" / f"_generated_{digest}{importlib.machinery.EXTENSION_SUFFIXES[0]}"


def enabled() -> bool:
    """Compiled copies are used (not switched off by ``HIL_COMPILED_MODULES=off``)."""
    return os.environ.get(OFF_VARIABLE, "").lower() not in ("off", "0", "no")


def _factory(source: str, ns: dict) -> tuple[str, str]:
    """(digest, text) of ``source`` as a factory: ``factory(**ns)`` returns its definitions,
    the names it took from ``ns`` now its parameters (closed over, as globals were)."""
    source = source if source.endswith("\n") else source + "\n"
    tree = ast.parse(source)
    defined = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    defined += [t.id for n in tree.body if isinstance(n, ast.Assign)
                for t in n.targets if isinstance(t, ast.Name)]
    returned = ", ".join(f"{n!r}: {n}" for n in defined)
    text = (f"def factory({', '.join(sorted(ns))}):\n{textwrap.indent(source, '    ')}"
            f"    return {{{returned}}}\n")
    return hashlib.sha256(text.encode()).hexdigest()[:20], text


def _load(digest: str):
    """The compiled factory of ``digest``, or None where none was built."""
    name = module_name(digest)
    module = sys.modules.get(name)
    if module is None:
        path = compiled_path(digest)
        if not path.exists():
            return None
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        sys.modules[name] = module
    return module.factory
