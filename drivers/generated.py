"""Functions written out as Python source, once per frame, from the DBC and the mapping: the
per-tick path's packers, checks, senders and ingests, with their constants folded in. The
source is always this package's own, never text from a file or a bus."""

from __future__ import annotations


def define(source: str, label: str, namespace: dict | None = None) -> dict:
    """Run ``source`` in ``namespace`` (the names it uses) and return that namespace, now with
    the functions it defines; ``label`` names them in tracebacks and profiles."""
    ns = {} if namespace is None else namespace
    exec(compile(source, label, "exec"), ns)  # noqa: S102 (own source, see the module docstring)
    return ns
