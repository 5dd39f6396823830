"""Fits shared by several test modules of the fitting layer (compilation dominates: one fit
per configuration, reused)."""

import pytest

import antherjax as aj

L0 = 2000.0


@pytest.fixture(scope="session")
def noiseless_fit(lily, lily_transitions):
    """A noiseless case II outline (λ0⁺ = 1.6) fitted in cases II and III."""
    out, eq = aj.synthetic_outline(lily, 1.6, L0, n=50, rotation=0.9, translation_um=(300, -40),
                                   transitions=lily_transitions)
    assert eq.case == "II"
    return aj.fit_outline(out, L0, lily, cases=("II", "III"))
