"""Figs S4 (stresses/strains of the Fig. 2 configurations) and S5 (opening against L0*)."""

import warnings

import numpy as np
from matplotlib.figure import Figure

import antherjax as aj
from antherjax.plots import supplementary as sup

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_figure_s4(tmp_path, monkeypatch, lily_transitions):
    calls = []

    def counting(params, **kw):
        calls.append(params)
        return aj.transitions(params, **kw)

    monkeypatch.setattr(sup, "transitions", counting)
    out = tmp_path / "figS4.png"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = sup.figure_s4(out=out)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 3
    assert len(calls) == 1
    assert out.read_bytes()[:8] == PNG_MAGIC
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert len(labels) == len(sup.FIG_S4_LAMBDAS)
    assert {lab.split("case ")[1].rstrip(")") for lab in labels} == {"I", "II", "III"}


def test_figure_s5(tmp_path):
    out = tmp_path / "figS5.png"
    fig = sup.figure_s5([1.5e-3, 2e-3, 3e-3], out=out)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 2
    assert out.read_bytes()[:8] == PNG_MAGIC
    line = fig.axes[0].get_lines()[0]
    np.testing.assert_allclose(line.get_xdata(), [1.5, 2.0, 3.0])
    assert np.all(np.diff(line.get_ydata()) < 0)
