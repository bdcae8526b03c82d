"""``hil sweep``: the table, the page and the plots; a rerun computes nothing."""

import csv

from hil.cli import main


def test_sweep_writes_table_page_plots_and_reruns_from_the_cache(tmp_path, capsys):
    study = tmp_path / "tiny.yaml"
    study.write_text("base: {command: sil, mechanical: true, duration: 1}\n"
                     "axes: {estimator: [model, derivative]}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--workers", "0", "--out", str(out)]) == 0
    assert "(2 computed, 0 cached, 0 failed)" in capsys.readouterr().out
    table = list(csv.DictReader((out / "table.csv").open()))
    assert [r["estimator"] for r in table] == ["model", "derivative"]
    assert all(r["verdict"] and not r["error"] for r in table)
    assert (out / "estimator.png").stat().st_size > 0
    assert "2 points" in (out / "report.md").read_text()
    assert main(["sweep", str(study), "--workers", "0", "--out", str(out)]) == 0
    assert "(0 computed, 2 cached, 0 failed)" in capsys.readouterr().out
