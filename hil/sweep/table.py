"""A study's results as one table (a row per point: its axis values, key, figures of merit or
error), written as CSV (and Parquet where pyarrow is installed), with plots across the axes and
a report page. The table holds nothing of how it was computed (no wall times, no worker), so
the same study gives the same bytes on one process or a cluster."""

from __future__ import annotations

import csv
import hashlib
import io
import math
from pathlib import Path

from hil.sweep.point import FIGURES
from hil.sweep.study import Study


def rows(study: Study, results: dict) -> list[dict]:
    out = []
    for p in study.points:
        r = results.get(p.index, {"error": "not run"})
        row = {"point": p.index, **{a: p.values[a] for a in study.axes}, "key": p.key}
        row.update({f: r.get(f) for f in FIGURES})
        row["error"] = r.get("error", "")
        out.append(row)
    return out


def csv_text(table: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(table[0]), lineterminator="\n")
    w.writeheader()
    for row in table:
        w.writerow({k: _cell(v) for k, v in row.items()})
    return buf.getvalue()


def digest(table: list[dict]) -> str:
    return hashlib.sha256(csv_text(table).encode()).hexdigest()[:16]


def write_table(table: list[dict], out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "table.csv"]
    written[0].write_text(csv_text(table), encoding="utf-8")
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    cols = {k: [_cell(r[k]) if isinstance(r[k], (list, dict)) else r[k] for r in table] for k in table[0]}
    pq.write_table(pa.table(cols), out / "table.parquet")
    return written + [out / "table.parquet"]


def write_plots(study: Study, table: list[dict], out: Path,
                figure: str = "speed_max_pct") -> list[Path]:
    """One figure per axis: ``figure`` against the axis's values, a dot per point, coloured by
    verdict (the other axes spread the dots at each value)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"stable": "tab:green", "marginal": "tab:orange", "unstable": "tab:red"}
    ok = [r for r in table if not r["error"] and isinstance(r[figure], (int, float))]
    paths = []
    for axis in study.axes:
        values = [r[axis] for r in ok]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        labels = sorted({_cell(v) for v in values}) if not numeric else None
        fig, ax = plt.subplots(figsize=(6, 3.5))
        for verdict, colour in colours.items():
            pts = [r for r in ok if r["verdict"] == verdict]
            xs = [r[axis] if numeric else labels.index(_cell(r[axis])) for r in pts]
            ax.scatter(xs, [r[figure] for r in pts], s=18, c=colour, label=verdict)
        if labels is not None:
            ax.set_xticks(range(len(labels)), labels)
        ax.set_xlabel(axis)
        ax.set_ylabel(figure)
        ax.set_title(f"{study.name}: {figure} across {axis}")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        p = out / f"{_safe(axis)}.png"
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths


def write_page(study: Study, table: list[dict], out: Path, plots: list[Path], stats: dict) -> Path:
    """report.md: what was swept, how many points were computed, cached and failed, the
    verdicts, the plots and the table."""
    verdicts: dict = {}
    for r in table:
        v = "failed" if r["error"] else r["verdict"]
        verdicts[v] = verdicts.get(v, 0) + 1
    lines = [f"# Study {study.name}", "", study.description, "",
             f"- study file: `{study.path}`",
             f"- axes: {', '.join(f'`{a}`' for a in study.axes)}; {len(table)} points",
             f"- this run: {stats['computed']} computed, {stats['cached']} from the cache",
             f"- verdicts: {', '.join(f'{k} {n}' for k, n in sorted(verdicts.items()))}",
             f"- table: `table.csv` (digest {digest(table)})", ""]
    lines += [f"![{p.stem}]({p.name})" for p in plots] + [""]
    head = [k for k in table[0] if k != "key"]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + " --- |" * len(head))
    for r in table:
        lines.append("| " + " | ".join(_short(r[k]) for k in head) + " |")
    page = out / "report.md"
    page.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return page


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def _short(v) -> str:
    if isinstance(v, float) and not math.isnan(v):
        return f"{v:.4g}"
    return _cell(v).replace("|", "/")


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)
