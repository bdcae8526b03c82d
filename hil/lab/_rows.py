"""One benchmark figure beside the anchor it is read against, and the table they make (shared by
hil.lab.benchmarks and hil.lab.bench_lockstep; a module of its own so that both see one Row
class whichever of them runs as ``__main__``)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Row:
    what: str                  # what was measured (target in brackets when there is one)
    figure: float
    unit: str
    anchor: str                # what the figure is set against, measured in the same run
    anchor_figure: float
    ratio: float | None = None     # figure / anchor_figure unless given
    source: str = ""           # the script or module that measured it

    def ratio_value(self) -> float:
        if self.ratio is not None:
            return self.ratio
        return self.figure / self.anchor_figure if self.anchor_figure else math.nan

    def as_dict(self) -> dict:
        return asdict(self) | {"ratio": self.ratio_value()}


@dataclass(frozen=True)
class Skipped:
    what: str
    why: str


def num(x: float, unit: str = "") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if abs(x) >= 1000:
        s = f"{x:,.0f}"
    elif abs(x) >= 100:
        s = f"{x:.0f}"
    elif abs(x) >= 10:
        s = f"{x:.1f}"
    elif abs(x) >= 0.1 or x == 0:
        s = f"{x:.2f}"
    else:
        s = f"{x:.3g}"
    return f"{s} {unit}".rstrip() if unit not in ("×", "%") else f"{s}{unit}"


def cells(r: Row) -> tuple[str, str, str, str]:
    return (r.what, num(r.figure, r.unit), f"{r.anchor} {num(r.anchor_figure, r.unit)}",
            num(r.ratio_value()))


def text_table(rows: list[Row]) -> str:
    head = ("what", "figure", "anchor figure", "ratio")
    body = [cells(r) for r in rows]
    widths = [max(len(x[i]) for x in [head, *body]) for i in range(4)]
    line = lambda c: "  ".join(  # noqa: E731
        (c[i].ljust(widths[i]) if i in (0, 2) else c[i].rjust(widths[i])) for i in range(4))
    return "\n".join([line(head), "  ".join("-" * w for w in widths), *map(line, body)])


def markdown_table(rows: list[Row]) -> str:
    out = ["| what | figure | anchor figure | ratio |", "| --- | ---: | --- | ---: |"]
    out += ["| " + " | ".join(c.replace("|", "\\|") for c in cells(r)) + " |" for r in rows]
    return "\n".join(out)
