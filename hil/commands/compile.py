"""``hil compile``: the Cython-compiled copies of the per-tick modules (hil.compiled)."""

from __future__ import annotations

from hil.cli import number
from hil.errors import HilError


def add_parser(sub) -> None:
    p = sub.add_parser(
        "compile", help="compile the per-tick Python with Cython (optional; faster sil runs)",
        description="Compile the modules every lockstep tick runs through (hil.compiled.MODULES) "
                    "with Cython into their __pycache__; a module edited since runs from its "
                    "source until compiled again. Needs Cython and a C compiler "
                    "(pip install 'enps-hil[compiled]'). HIL_COMPILED_MODULES=off ignores the "
                    "copies.",
        epilog="example: hil compile && hil sil --cycle danish_seine --scenario paper_phase_1")
    p.add_argument("--status", action="store_true",
                   help="only list each module and whether its compiled copy is current")
    p.add_argument("--jobs", type=number(int, ge=1, le=64), default=None,
                   help="modules compiled at once (default: one per core)")
    p.set_defaults(func=run)


def run(args) -> int:
    from hil import compiled

    if args.status:
        for name, current in compiled.status().items():
            print(f"{'compiled' if current else 'source  '}  {name}")
        return 0
    try:
        compiled.build(jobs=args.jobs)
    except (ImportError, RuntimeError) as exc:
        raise HilError(f"compile: {exc}") from None
    print(f"{len(compiled.MODULES)} modules and the bench DBC's generated functions compiled "
          "and current"
          + ("" if compiled.enabled() else f" ({compiled.OFF_VARIABLE}=off: not loaded)"))
    return 0
