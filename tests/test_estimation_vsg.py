"""The Ch 6 estimation scheme on VSG-simulated data (§8.3.1)."""

import numpy as np
import pytest

from bench.estimation import simulate_vsg_grasp
from grasp import taxonomy, vsg
from grasp.estimate import (EstimationConfig, build_observations, c2_whitening,
                            estimate_parameters, fingertip_derivatives, fuse, subset_indices)


def test_observation_model_is_grasp_core_vsg():
    """X k - 2 V sqrt(k) + known reproduces vsg_acceleration for arbitrary constants."""
    p = taxonomy.reference_parameters("tripod")
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, p.t_end, 30)
    x = p.contacts + rng.normal(0, 0.02, (30, 5, 3))
    v = rng.normal(0, 0.1, (30, 5, 3))
    obs = build_observations(t, x, v, np.zeros((30, 5, 3)), p)
    k = rng.uniform(0.5, 80.0, 11)
    q = p.replace(stiffness=k)
    expected = np.stack([vsg.vsg_acceleration(x[i], v[i], t[i], q) for i in range(30)])
    np.testing.assert_allclose(-obs.residual(k), expected.reshape(30, 15), atol=1e-10)


@pytest.mark.parametrize("grasp_type", ["spherical_power", "tripod"])
def test_noise_free_vsg_data_recovers_parameters(grasp_type):
    p, t, x, fe = simulate_vsg_grasp(grasp_type)
    xs, v, a, kappa = fingertip_derivatives(t, x, breaks=(p.t_pre,), window_s=0.0)
    obs = build_observations(t, xs, v, a, p, external=fe, kappa=kappa)
    res = estimate_parameters(obs, EstimationConfig())
    assert np.all(res.k >= 0.0)
    np.testing.assert_allclose(res.k, p.stiffness, rtol=0.02)
    assert res.feasible_fraction == 1.0
    d = res.diagnostics()
    assert d["n_subsets"] == len(d["subsets"]) >= 2 and d["runtime_s"] > 0


def test_estimates_are_never_negative_on_noisy_data():
    p, t, x, fe = simulate_vsg_grasp("pinch")
    rng = np.random.default_rng(1)
    noisy = x + rng.normal(0.0, 0.002, x.shape)
    xs, v, a, kappa = fingertip_derivatives(t, noisy, breaks=(p.t_pre,), window_s=0.3)
    obs = build_observations(t, xs, v, a, p, external=fe, kappa=kappa)
    res = estimate_parameters(obs, EstimationConfig(max_outer=1, max_sweeps=3))
    assert np.all(res.k >= 0.0)
    assert all(np.all(s.k >= 0.0) for s in res.subsets)


def test_fusion_discards_null_and_outlying_solutions():
    good = np.array([[10.0, 20.0], [10.5, 19.5], [9.6, 20.4]])
    S = np.vstack([good, [[0.0, 0.01]], [[30.0, 5.0]]])
    fused, keep = fuse(S, tolerance=0.2, null_fraction=0.05)
    assert keep.tolist() == [True, True, True, False, False]
    np.testing.assert_allclose(fused, good.mean(axis=0))


def test_subsets_cover_all_frames_once():
    for interleaved in (True, False):
        subsets = subset_indices(83, 20, interleaved)
        assert len(subsets) == 4
        np.testing.assert_array_equal(np.sort(np.concatenate(subsets)), np.arange(83))


def test_c2_whitening_inverts_tridiagonal_covariance():
    rng = np.random.default_rng(0)
    e = rng.normal(size=(20, 15))
    e[1:] += 0.4 * e[:-1]
    A = c2_whitening(e)
    W = A.T @ A
    assert np.all(np.linalg.eigvalsh(W) > 0)
    assert np.allclose(np.triu(np.linalg.inv(W), 2), 0.0, atol=1e-9)
