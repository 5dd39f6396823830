"""The fitted wall of a forced case is the equilibrium's wall (one construction for both:
antherjax.solvers.shooting.wall)."""

import numpy as np
import pytest

import antherjax as aj
from antherjax.fit.curve import WallSpec, wall_at
from antherjax.model.constants import CASE_CODES
from antherjax.solvers.numerics import DEFAULT


@pytest.mark.parametrize("lam, case", [(1.8, "I"), (1.6, "II"), (1.2, "III")])
def test_fitted_wall_agrees_with_equilibrium_shape(lily, lily_transitions, lam, case):
    eq = aj.equilibrium(lily, lam, transitions=lily_transitions)
    assert eq.case == case
    code = CASE_CODES[case]
    u = np.array([float(eq.moment_base), float(eq.contact_force), float(eq.contact_s)])
    u = u[:2] if code == 2 else np.zeros(3) if code == 3 else u
    spec = WallSpec(code, lily.formulation, DEFAULT, 161)
    x, y, state, ok = wall_at(lily.to_vector(lam), u, spec)
    shape = eq.shape(161)
    assert bool(ok)
    np.testing.assert_allclose(np.asarray(x), np.asarray(shape.x), atol=1e-9)
    np.testing.assert_allclose(np.asarray(y), np.asarray(shape.y), atol=1e-9)
    assert float(state.tip_angle) == pytest.approx(float(eq.tip[2]), abs=1e-9)
    # The smallest x: analytic on free arcs, so at most the sampled minimum.
    assert float(np.min(shape.x)) - 1e-3 < float(state.min_x) <= float(np.min(shape.x)) + 1e-9
    if code != 3:
        assert float(state.contact_force) == pytest.approx(float(eq.contact_force), abs=1e-9)
