import numpy as np
import pytest

import antherjax as aj
from antherjax.analysis import sweep as sweep_module
from antherjax.analysis.design import packed_rows, parse_ranges, sample_design
from antherjax.analysis.sweep import sweep_chunks
from antherjax.analysis.sweepfile import (
    header, part_path, read_done, read_sweep, sweep_to_csv, write_rows,
)

RANGES = parse_ranges("phi=2:10,beta=0.1:0.4")
#: One chunk size everywhere: one compilation for the whole module.
CHUNK = 8
WIDE = parse_ranges("phi=2:10,x0=0.2:0.96")
BASE = aj.AntherParams.lily()


@pytest.fixture(scope="module")
def design():
    x = sample_design(RANGES, 40, "sobol", seed=1)
    return x, packed_rows(BASE, RANGES, x)


def test_aj_sweep_is_public():
    assert aj.sweep is sweep_module.sweep and "sweep" in aj.__all__


def test_rows_stream_to_csv_and_read_back_exactly(tmp_path, design):
    x, pmat = design
    out = str(tmp_path / "s.csv")
    info = sweep_to_csv(out, pmat, x, ranges=RANGES, quantity="opening", chunk=CHUNK,
                        progress=False)
    assert info == {"rows": 40, "computed": 40, "failed": 0, "total": 40, "merged": 0}
    data = read_sweep(out)
    assert list(data) == header(RANGES, "opening") == ["phi", "beta", "opening", "ok", "error"]
    np.testing.assert_array_equal(np.stack([data["phi"], data["beta"]], 1), x)
    ref = aj.sweep(aj.AntherParams(phi=x[:8, 0], beta=x[:8, 1]), quantity="opening",
                   batch_size=CHUNK)
    np.testing.assert_array_equal(data["opening"][:8], ref["opening"])
    assert data["ok"].all() and data["error"] == [""] * 40


def test_an_interrupted_sweep_resumes_where_it_stopped(tmp_path, design):
    x, pmat = design
    full, cut = str(tmp_path / "full.csv"), str(tmp_path / "cut.csv")
    sweep_to_csv(full, pmat, x, ranges=RANGES, quantity="opening", chunk=CHUNK, progress=False)
    lines = open(full).read().splitlines(keepends=True)
    with open(cut, "w") as f:  # 17 complete rows and a line cut short by the interruption
        f.writelines(lines[:18])
        f.write(lines[18][:10])
    assert read_done(cut, header(RANGES, "opening"), x) == 17
    info = sweep_to_csv(cut, pmat, x, ranges=RANGES, quantity="opening", chunk=CHUNK,
                        progress=False)
    assert info["computed"] == 23
    assert open(cut).read() == open(full).read()
    assert sweep_to_csv(cut, pmat, x, ranges=RANGES, quantity="opening", chunk=CHUNK,
                        progress=False)["computed"] == 0


def test_a_file_of_another_sweep_is_refused_before_any_work(tmp_path, design):
    x, pmat = design
    out = str(tmp_path / "s.csv")
    sweep_to_csv(out, pmat[:5], x[:5], ranges=RANGES, quantity="opening", chunk=CHUNK,
                 progress=False)
    with pytest.raises(aj.InputError, match="has columns phi,beta,opening,ok,error"):
        read_done(out, header(RANGES, "transitions"), x)
    other = sample_design(RANGES, 40, "sobol", seed=2)
    with pytest.raises(aj.InputError, match="row 1 of .* is not row 1 of this design"):
        read_done(out, header(RANGES, "opening"), other)
    with pytest.raises(aj.InputError, match="more rows than this design"):
        read_done(out, header(RANGES, "opening"), x[:3])


def test_part_files_merge_back_into_design_order(tmp_path, design):
    x, pmat = design
    single, multi = str(tmp_path / "one.csv"), str(tmp_path / "three.csv")
    sweep_to_csv(single, pmat, x, ranges=RANGES, quantity="opening", chunk=CHUNK,
                 progress=False)
    # Three "processes" in turn; the barrier is a no-op, so process 0 goes last and merges.
    for i in (2, 1, 0):
        info = sweep_to_csv(multi, pmat, x, ranges=RANGES, quantity="opening", chunk=CHUNK,
                            progress=False, process_id=i, num_processes=3,
                            barrier=lambda name: None)
        assert info["rows"] == len(range(i, 40, 3))
    assert info["merged"] == 40
    assert open(multi).read() == open(single).read()
    assert not any((tmp_path / f"three.csv.part-{i}-of-3.csv").exists() for i in range(3))
    assert part_path("a.csv", 1, 4) == "a.csv.part-1-of-4.csv"


def test_failed_sets_get_nan_and_their_reason_and_never_stop_the_sweep(monkeypatch):
    # x0 = 0.95 never closes the wall: no opening. A chunk that raises is bisected.
    x = np.array([[5.0, 0.3], [5.0, 0.95], [7.0, 0.3], [6.0, 0.35]])
    pmat = packed_rows(BASE, WIDE, x)
    real = sweep_module.sweep_matrix

    def flaky(rows, **kwargs):
        if np.any(rows[:, 2] == 7.0):
            raise RuntimeError("XLA ran out of luck\nsecond line")
        return real(rows, **kwargs)

    monkeypatch.setattr(sweep_module, "sweep_matrix", flaky)
    chunks = list(sweep_chunks(pmat, quantity="opening", chunk=CHUNK))
    assert len(chunks) == 1
    _, out = chunks[0]
    assert out["ok"].tolist() == [True, False, False, True]
    assert np.isnan(out["opening"][[1, 2]]).all() and np.isfinite(out["opening"][[0, 3]]).all()
    assert "never reaches the symmetry line" in out["error"][1]
    assert out["error"][2] == "RuntimeError: XLA ran out of luck"


def test_failures_are_written_as_rows(tmp_path):
    x = np.array([[5.0, 0.3], [5.0, 0.95]])
    out = str(tmp_path / "f.csv")
    info = write_rows(out, packed_rows(BASE, WIDE, x), x, [0, 1], ranges=WIDE,
                      quantity="opening", chunk=CHUNK, progress=False)
    assert info["failed"] == 1
    data = read_sweep(out)
    assert data["ok"].tolist() == [True, False] and np.isnan(data["opening"][1])
    assert "never reaches" in data["error"][1]


@pytest.mark.slow
def test_transitions_sweep_matches_aj_transitions(tmp_path):
    x = np.array([[4.0, 0.2], [8.0, 0.35]])
    _, out = next(sweep_chunks(packed_rows(BASE, RANGES, x), quantity="transitions", chunk=2))
    for i in range(2):
        tr = aj.transitions(aj.AntherParams(phi=x[i, 0], beta=x[i, 1]))
        for name in ("opening", "snap_through", "fold", "release"):
            assert out[name][i] == pytest.approx(float(getattr(tr, name)), abs=1e-8)
