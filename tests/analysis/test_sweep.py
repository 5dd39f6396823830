import json
import os
import subprocess
import sys

import numpy as np
import pytest

import antherjax as aj
from antherjax.analysis.sweep import sweep


@pytest.fixture(scope="module")
def batch():
    rng = np.random.default_rng(1)
    return aj.AntherParams(beta=rng.uniform(0.1, 0.4, 6), phi=rng.uniform(3, 12, 6))


def test_opening_sweep_matches_transitions(batch):
    out = sweep(batch, quantity="opening")
    assert out["opening"].shape == (6,) and out["ok"].all()
    for i in (0, 3):
        tr = aj.transitions(aj.AntherParams(beta=float(batch.beta[i]), phi=float(batch.phi[i])))
        assert out["opening"][i] == pytest.approx(float(tr.opening), abs=1e-12)


def test_vmap_and_map_agree(batch):
    a = sweep(batch, quantity="opening", method="vmap")
    b = sweep(batch, quantity="opening", method="map", batch_size=4)
    np.testing.assert_allclose(a["opening"], b["opening"], rtol=0, atol=1e-13)


@pytest.mark.slow
def test_equilibrium_sweep_matches_single_solves():
    params = aj.AntherParams(phi=np.array([4.5, 5.0, 5.5]))
    out = sweep(params, quantity="equilibrium", lambda_plus=1.6, method="map", batch_size=2)
    assert out["ok"].all()
    eq = aj.equilibrium(aj.AntherParams.lily(), 1.6)
    assert out["contact_force"][1] == pytest.approx(float(eq.contact_force), rel=1e-10)
    assert list(out["case"]) == [2, 2, 2]


def test_bad_quantity(batch):
    with pytest.raises(aj.ParameterError, match="quantity"):
        sweep(batch, quantity="everything")


def test_sharded_over_two_cpu_devices_gives_the_same_answer(batch):
    code = (
        "import json, numpy as np, jax, antherjax as aj\n"
        "from antherjax.analysis.sweep import sweep\n"
        "assert len(jax.devices()) == 2\n"
        "p = aj.AntherParams(beta=np.array(%s), phi=np.array(%s))\n"
        "print(json.dumps(sweep(p, quantity='opening')['opening'].tolist()))\n"
    ) % (list(map(float, batch.beta)), list(map(float, batch.phi)))
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    sharded = np.array(json.loads(run.stdout.strip().splitlines()[-1]))
    np.testing.assert_allclose(sharded, sweep(batch, quantity="opening")["opening"], atol=1e-13)


def test_transitions_sweep_matches_single_calls():
    # Hysteresis, none (θ0 = 5π/6), and a wide locule whose release comes first (x0 = 0.6).
    params = aj.AntherParams(theta0=np.array([2 * np.pi / 3, 5 * np.pi / 6, 2 * np.pi / 3]),
                             x0=np.array([1 / 3, 1 / 3, 0.6]))
    out = sweep(params, quantity="transitions")
    assert out["ok"].all()
    for i in range(3):
        tr = aj.transitions(aj.AntherParams(theta0=float(params.theta0[i]), x0=float(params.x0[i])))
        for key in ("opening", "snap_through", "fold", "release"):
            a, b = float(out[key][i]), float(getattr(tr, key))
            assert (np.isnan(a) and np.isnan(b)) or a == pytest.approx(b, abs=1e-10), (i, key)
    assert np.isnan(out["snap_through"][2]) and out["fold"][1] == out["snap_through"][1]
