"""Cython-compiled copies of the modules every lockstep tick runs through (optional).

After the bench model went into a compiled kernel (hil.bench.kernel), what is left of a tick is
some 150 calls of plain Python spread over the host tick, the CAN nodes and the codec, no one of
them dominant. Cython compiles those modules as they are written, without a line changed; the
compiled copy does what the source does, faster (docs/kernel.md; the figures are in
docs/measurements/tick-cost.md).

``hil compile`` (:func:`build`) compiles each module of :data:`MODULES` into its package's
``__pycache__``, named by a hash of the source it was built from. At import, :func:`install`'s
finder loads a compiled copy only when one was built from the source as it is now, so an
edited module runs as written until it is compiled again. ``HIL_COMPILED_MODULES=off`` imports
the sources, compiled copies or not; ``HIL_COMPILED_DIR`` keeps the copies in a folder of its
own. Nothing is compiled without ``hil compile``, and without Cython or a C compiler everything
runs from source, as fast as before.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import os
import sys
from pathlib import Path

from enps_drivers.generated import DIR_VARIABLE, OFF_VARIABLE, enabled

__all__ = ["MODULES", "DIR_VARIABLE", "OFF_VARIABLE", "enabled", "install", "build", "status",
           "loaded", "is_function", "source_of", "compiled_path", "bench_sources"]

#: the modules of the lockstep tick's path, in the order a tick meets them
MODULES = (
    "hil.session.lockstep", "hil.host.tick", "hil.host.supervisor", "hil.emulation",
    "hil.ship.plant", "hil.ship.hull", "hil.ship.propeller", "hil.ship.motion", "hil.cycles",
    "hil.units", "hil.results", "hil.bench.emulator", "hil.bench.model",
    "hil.machines.open_phase", "enps_drivers.host", "enps_drivers.bench_node",
    "enps_drivers.node", "enps_drivers.receiver", "enps_drivers.plausibility",
    "enps_drivers.faults",
)
# Python semantics kept exactly: annotations are not taken as C types (an ``x: float``
# would refuse None and turn an int into a double)
DIRECTIVES = {"language_level": 3, "binding": True, "annotation_typing": False}
_FORMAT = "1"     # bump when DIRECTIVES change: older copies are then not loaded


def source_of(name: str) -> Path:
    """The .py file of module ``name``, found as Python finds it (never a compiled copy)."""
    package = name.rpartition(".")[0]
    spec = importlib.machinery.PathFinder.find_spec(
        name, importlib.util.find_spec(package).submodule_search_locations)
    if spec is None or not spec.origin.endswith(".py"):
        raise ImportError(f"{name}: no Python source found")
    return Path(spec.origin)


def compiled_path(source: Path) -> Path:
    """Where the compiled copy of ``source`` as it is now lives (it may not exist): beside
    its bytecode, or in ``$HIL_COMPILED_DIR``."""
    digest = hashlib.sha256(source.read_bytes() + _FORMAT.encode()).hexdigest()[:16]
    root = os.environ.get(DIR_VARIABLE)
    folder = Path(root) if root else source.parent / "__pycache__"
    return folder / f"{source.stem}.compiled-{digest}{importlib.machinery.EXTENSION_SUFFIXES[0]}"


class _Finder(importlib.abc.MetaPathFinder):
    """Finds the compiled copy of a module of MODULES built from its current source."""

    def find_spec(self, name, path=None, target=None):
        if name not in MODULES or path is None:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or not (spec.origin or "").endswith(".py"):
            return None
        copy = compiled_path(Path(spec.origin))
        if not copy.exists():
            return None
        return importlib.util.spec_from_file_location(name, copy)


def is_function(obj) -> bool:
    """Whether ``obj`` is a function of a compiled copy (Cython's own type, which is no
    types.FunctionType): a function like any other to what walks objects (hil.host.state)."""
    return type(obj).__name__ == "cython_function_or_method"


def install() -> None:
    """Put the finder first on the import path (once; not when switched off)."""
    if enabled() and not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())


def loaded() -> dict[str, bool]:
    """Which modules of MODULES are imported, and whether from a compiled copy."""
    return {n: not sys.modules[n].__file__.endswith(".py") for n in MODULES if n in sys.modules}


def status() -> dict[str, bool]:
    """Whether each module of MODULES, and the bench's generated functions, have a compiled
    copy of their current source."""
    from enps_drivers import generated

    out = {n: compiled_path(source_of(n)).exists() for n in MODULES}
    out["generated functions of the bench DBC"] = all(
        generated.compiled_path(d).exists() for d in bench_sources())
    return out


def build(names: tuple[str, ...] = MODULES, jobs: int | None = None, echo=print,
          generated: bool | set[str] = True) -> int:
    """Compile the modules ``names`` and the generated functions (all of the bench's,
    :func:`bench_sources`, or the digests given), those without a current copy, ``jobs`` at a
    time; returns how many were compiled. Raises ImportError without Cython, RuntimeError
    when one does not compile."""
    try:
        import Cython  # noqa: F401
    except ImportError:
        raise ImportError("Cython is not installed (pip install 'enps-hil[compiled]')") from None
    from enps_drivers import generated as gen

    todo = [(n, src, compiled_path(src)) for n, src in ((n, source_of(n)) for n in names)]
    if generated:
        texts = bench_sources()
        texts = texts if generated is True else {d: texts[d] for d in generated}
        todo += [(gen.module_name(d), text, gen.compiled_path(d)) for d, text in texts.items()]
    todo = [item for item in todo if not item[2].exists()]
    if not todo:
        return 0
    from concurrent.futures import ProcessPoolExecutor
    with ProcessPoolExecutor(jobs or min(len(todo), os.cpu_count() or 1)) as pool:
        for (name, _, _), copy in zip(todo, pool.map(_compile, todo)):
            echo(f"compiled {name} -> {copy}")
    return len(todo)


def bench_sources() -> dict[str, str]:
    """digest -> factory of every function generated for a lockstep session on the bench's
    own DBC and mapping (the host's and the emulator's nodes and codecs)."""
    from enps_drivers import generated as gen
    from hil.bench.emulator import Emulator
    from hil.host.tick import HostTick
    from hil.session.config import open_session

    session = open_session()
    HostTick(session.settings, session.plant, session.cycle, session.scenario)
    Emulator(session.bench, session.settings.dt, accept_bench_ctrl=True)
    return dict(gen.sources)


@contextlib.contextmanager
def _output_to(path: Path):
    """This process's stdout and stderr (the file descriptors, which the compiler it starts
    inherits) into ``path``."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(path, "wb") as f:
        os.dup2(f.fileno(), 1)
        os.dup2(f.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def _compile(item: tuple[str, Path | str, Path]) -> Path:
    """One module (a source file, or generated text) through Cython and the C compiler, in a
    scratch folder; the copy is moved into place last, so an interrupted build leaves nothing
    half-written to be loaded."""
    import logging
    import tempfile

    from Cython.Build import cythonize
    from setuptools import Distribution, Extension

    logging.getLogger("Cython").setLevel(logging.WARNING)
    name, source, target = item
    with tempfile.TemporaryDirectory() as tmp:
        if isinstance(source, str):          # generated text: written out to compile
            text, source = source, Path(tmp) / f"{name.rpartition('.')[2]}.py"
            source.write_text(text)
        ext = Extension(name, [str(source)])
        log = Path(tmp) / "compiler.log"
        try:
            with _output_to(log):   # the C compiler's warnings on Cython's code: not the user's
                (ext,) = cythonize([ext], compiler_directives=DIRECTIVES, quiet=True,
                                   build_dir=str(Path(tmp) / "c"), force=True)
                dist = Distribution({"ext_modules": [ext]})
                cmd = dist.get_command_obj("build_ext")
                cmd.build_lib, cmd.build_temp = str(Path(tmp) / "lib"), str(Path(tmp) / "obj")
                cmd.ensure_finalized()
                cmd.run()
        except (Exception, SystemExit) as exc:   # distutils ends a failed compile with SystemExit
            errors = [line for line in log.read_text(errors="replace").splitlines()
                      if "error" in line.lower()]
            why = (errors or str(exc).strip().splitlines() or [type(exc).__name__])[-1]
            raise RuntimeError(f"{name}: did not compile ({why})") from None
        built = Path(cmd.get_ext_fullpath(name))
        partial = target.with_name(target.name + ".part")
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            partial.write_bytes(built.read_bytes())
            os.replace(partial, target)
        except OSError as exc:
            raise RuntimeError(f"{name}: cannot write {target.parent} ({exc.strerror}); set "
                               f"{DIR_VARIABLE} to a folder of your own") from None
    if not isinstance(item[1], str):        # a module's copies of its older sources: gone
        stem = target.name.partition(".compiled-")[0]
        for old in target.parent.glob(f"{stem}.compiled-*"):
            if old != target:
                old.unlink(missing_ok=True)
    return target
