"""The shared constants: one set of lily SI values (Table 1) that every default takes."""

import inspect

import pytest

import antherjax as aj
from antherjax.analysis import stiffness, stresses
from antherjax.cli import build_parser
from antherjax.model import constants
from antherjax.model.cellscale import CellScale


def test_lily_values_recover_the_fig_2_groups():
    assert constants.LILY_K_MINUS == pytest.approx(500.0)
    assert constants.LILY_K_PLUS == pytest.approx(100.0)
    p = aj.AntherParams.from_physical(L0=constants.LILY_L0, x0=constants.LILY_L0 / 3,
                                      h=constants.LILY_H, D=constants.LILY_D,
                                      k_plus=constants.LILY_K_PLUS,
                                      k_minus=constants.LILY_K_MINUS)
    lily = aj.AntherParams.lily()
    for name in ("alpha", "beta", "phi", "x0"):
        assert float(getattr(p, name)) == pytest.approx(float(getattr(lily, name)), rel=1e-12)


def test_every_default_takes_the_shared_values():
    cell = CellScale.lily()
    assert float(cell.L0) == constants.LILY_L0 and float(cell.h) == constants.LILY_H
    assert float(cell.x0) == constants.LILY_L0 / 3.0
    defaults = inspect.signature(stiffness.stiffness_from_load).parameters
    assert defaults["L0_m"].default == constants.LILY_L0
    assert defaults["h_m"].default == constants.LILY_H
    defaults = inspect.signature(stresses.opening_vs_length).parameters
    assert defaults["x0_m"].default == constants.LILY_X0
    assert defaults["h_m"].default == constants.LILY_H
    assert defaults["D"].default == constants.LILY_D
    assert defaults["k_plus"].default == constants.LILY_K_PLUS
    assert defaults["k_minus"].default == constants.LILY_K_MINUS
    args = build_parser().parse_args(["stiffness", "--load", "0.01"])
    assert (args.L0, args.h) == (constants.LILY_L0, constants.LILY_H)
    args = build_parser().parse_args(["phenotype"])
    assert tuple(args.normal_range) == constants.NORMAL_RANGE
