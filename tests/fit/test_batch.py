"""Batches of outline files (`aj.fit_files`, `antherjax fit A.csv B.csv … --out`): one row per
file in order, a bad file costs the others nothing, rows are kept as they come.

The outlines are fitted in cases II and III (the configuration of tests/fit/test_single.py,
so the compiled programs are shared)."""

import csv
import json

import pytest

import antherjax as aj
from antherjax.cli import main
from antherjax.fit.batch import CsvRows, columns

L0 = 2000.0
CASES = "II,III"


@pytest.fixture(scope="module")
def folder(tmp_path_factory, lily, lily_transitions):
    """Two good walls (case II with its L0 in the file, case III without) and three bad
    files: missing, malformed, too few points."""
    root = tmp_path_factory.mktemp("batch")
    wall_ii, _ = aj.synthetic_outline(lily, 1.55, L0, n=60, noise_um=3.0, seed=1,
                                      transitions=lily_transitions)
    wall_iii, _ = aj.synthetic_outline(lily, 1.25, L0, n=50, noise_um=3.0, rotation=0.3,
                                       seed=2, transitions=lily_transitions)
    wall_ii.to_csv(root / "a_case_ii.csv", metadata={"L0_um": L0})
    aj.Outline(wall_iii.xy).to_csv(root / "b_case_iii.csv")  # no metadata: no L0_um line
    (root / "c_malformed.csv").write_text("x,y\n1,2\n3,oops\n")
    (root / "d_few.csv").write_text("x,y\n0,0\n1,1\n")
    files = [root / "a_case_ii.csv", root / "missing.csv", root / "b_case_iii.csv",
             root / "c_malformed.csv", root / "d_few.csv"]
    return root, [str(f) for f in files]


def test_fit_files_one_row_per_file_in_order(folder, lily):
    _, files = folder
    seen = []
    rows = aj.fit_files(files, L0, lily, cases=CASES.split(","), progress=False,
                        on_row=lambda row, res: seen.append((row["file"], res is None)))
    assert [r["file"] for r in rows] == files
    assert seen == [(f, bad) for f, bad in zip(files, (False, True, False, True, True))]
    good = {r["file"]: r for r in rows if not r["error"]}
    ii, iii = good[files[0]], good[files[2]]
    assert ii["case"] == "II" and iii["case"] == "III"
    assert abs(ii["lambda_plus"] - 1.55) < 3 * ii["lambda_plus_stderr"]
    assert abs(iii["lambda_plus"] - 1.25) < 3 * iii["lambda_plus_stderr"]
    assert ii["converged"] and ii["adequate"] and iii["converged"]
    errors = {r["file"]: r["error"] for r in rows if r["error"]}
    assert "not found" in errors[files[1]]
    assert "non-numeric" in errors[files[3]]
    assert "at least 10 points" in errors[files[4]]
    assert all("\n" not in e for e in errors.values())


def test_fit_files_lengths_from_each_file(folder, lily):
    # No L0 given: the case II file's own '# L0_um:' line; the case III file has none.
    _, files = folder
    rows = aj.fit_files([files[0], files[2]], None, lily, cases=CASES.split(","),
                        progress=False)
    assert rows[0]["error"] == "" and rows[0]["L0_um"] == L0
    assert "no wall length" in rows[1]["error"]


def test_shared_arguments_fail_before_any_file(folder, lily):
    _, files = folder
    with pytest.raises(aj.ParameterError, match="cannot fit 'gamma'"):
        aj.fit_files(files, L0, lily, free="lambda_plus,gamma")
    with pytest.raises(aj.ParameterError, match="unknown case"):
        aj.fit_files(files[:1], L0, lily, cases=("IV",), progress=False)


def test_interrupted_batch_keeps_finished_rows(folder, lily, tmp_path):
    _, files = folder
    out = tmp_path / "rows.csv"

    def stop_after_first(row, res):
        sink.write(row)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        with CsvRows(out, "lambda_plus") as sink:
            aj.fit_files(files, L0, lily, cases=CASES.split(","), progress=False,
                         on_row=stop_after_first)
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 1 and rows[0]["file"] == files[0] and rows[0]["case"] == "II"


def test_cli_batch_rows_exit_status_and_json(folder, capsys, tmp_path):
    _, files = folder
    out = tmp_path / "results.csv"
    code = main(["fit", *files, "--L0", "2000", "--cases", CASES, "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2  # some files failed; all rows are still written
    with out.open() as fh:
        reader = csv.DictReader(fh)
        assert reader.fieldnames == columns("lambda_plus")
        rows = list(reader)
    assert [r["file"] for r in rows] == files
    assert [bool(r["error"]) for r in rows] == [False, True, False, True, True]
    assert rows[0]["case"] == "II" and float(rows[0]["lambda_plus_stderr"]) > 0
    assert "5 files" in captured.err and "3 failed" in captured.err
    assert f"{files[1]}: error: outline file not found" in captured.err

    code = main(["fit", files[0], files[2], "--L0", "2000", "--cases", CASES, "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and [d["file"] for d in data] == [files[0], files[2]]
    assert data[0]["case"] == "II" and "lambda_plus" in data[0]["params"]

    code = main(["fit", files[1], files[3], "--L0", "2000", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 2 and [set(d) for d in data] == [{"file", "error"}] * 2


def test_cli_batch_ctrl_c_reports_the_finished_rows(folder, capsys, tmp_path, monkeypatch):
    from antherjax.fit import batch

    _, files = folder
    real = batch.fit_files

    def fit_then_ctrl_c(paths, *args, on_row=None, **kw):
        def row_then_stop(row, res):
            on_row(row, res)
            raise KeyboardInterrupt  # Ctrl-C after the first file

        return real(paths, *args, on_row=row_then_stop, **kw)

    monkeypatch.setattr(batch, "fit_files", fit_then_ctrl_c)
    out = tmp_path / "rows.csv"
    code = main(["fit", files[0], files[2], "--L0", "2000", "--cases", CASES, "--json",
                 "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 130
    assert "interrupted after 1 of 2 files" in captured.err
    data = json.loads(captured.out)
    assert [d["file"] for d in data] == [files[0]] and data[0]["case"] == "II"
    assert [r["file"] for r in csv.DictReader(out.open())] == [files[0]]


def test_cli_batch_plots_one_png_per_file(folder, capsys, tmp_path):
    _, files = folder
    code = main(["fit", files[0], files[3], "--L0", "2000", "--cases", CASES,
                 "--plot", str(tmp_path / "plots")])
    capsys.readouterr()
    assert code == 2
    pngs = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert pngs == ["a_case_ii.png"] and (tmp_path / "plots" / pngs[0]).stat().st_size > 1000
