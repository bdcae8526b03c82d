"""Start-up time of ``hil --help`` and of a few commands' ``--help``: this tree and a baseline
commit side by side in one run (median of N runs each, alternating trees).

The baseline tree is ``git archive <rev>`` in a temporary directory, put first on PYTHONPATH
(``python -P -m hil``), as hil.lab.bench_host_tick does.

    .venv/bin/python -m hil.lab.bench_cli --baseline main
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hil.lab.bench_host_tick import ROOT, export_tree

COMMANDS = ([], ["sil"], ["run"], ["replay"])


def seconds(tree: Path, argv: list[str]) -> float:
    """Wall time of one ``python -m hil ARGV --help`` with ``tree``'s hil."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-P", "-m", "hil", *argv, "--help"], env=env, check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="HEAD", help="git revision to compare with (default HEAD)")
    ap.add_argument("--repeat", type=int, default=5, help="runs per command and tree (default 5)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"baseline": export_tree(args.baseline, Path(tmp)), "this tree": ROOT}
        print(f"{'command':<22}{'baseline s':>12}{'this tree s':>13}{'ratio':>8}")
        for command in COMMANDS:
            times = {name: [] for name in trees}
            for _ in range(args.repeat):
                for name, tree in trees.items():   # alternate, so a load change hits both
                    times[name].append(seconds(tree, command))
            base, this = (statistics.median(times[n]) for n in trees)
            label = " ".join(["hil", *command, "--help"])
            print(f"{label:<22}{base:>12.3f}{this:>13.3f}{this / base:>8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
