"""The scheme's compiled group solver (grasp.estimate): exact reduction, LM, closed form."""

import numpy as np
from scipy.optimize import least_squares

from bench.estimation import simulate_vsg_grasp
from grasp.estimate import (_reduced_factor, build_observations, c2_whitening,
                            fingertip_derivatives, levenberg_marquardt, single_constant_minimum)


def _subset():
    p, t, x, fe = simulate_vsg_grasp("tripod")
    rng = np.random.default_rng(3)
    xs, v, a, kappa = fingertip_derivatives(t, x + rng.normal(0.0, 5e-4, x.shape),
                                            breaks=(p.t_pre,), window_s=0.3)
    obs = build_observations(t, xs, v, a, p, external=fe, kappa=kappa).subset(np.arange(10, 30))
    return obs, rng.normal(size=(20, 15))


def test_reduced_rows_give_the_weighted_error_of_all_rows_exactly():
    """|M c| = |R c|: g_E of any constants on the 23-row factor, whitened by the C2 of some
    residuals, equals the mean squared residual over every row of the subset weighted by the
    whitening matrix of the same C2 (c2_whitening)."""
    obs, e = _subset()
    A = c2_whitening(e)
    R = _reduced_factor(obs.columns.reshape(20, -1), e, True)
    assert R.shape == (23, 23)
    rng = np.random.default_rng(0)
    for _ in range(5):
        k = rng.uniform(0.0, 60.0, 11)
        c = np.concatenate([-k, 2.0 * np.sqrt(k), [1.0]])
        full = A @ obs.residual(k)
        np.testing.assert_allclose(np.sum((R @ c) ** 2), np.mean(full ** 2), rtol=1e-9)


def _problem(p, seed):
    rng = np.random.default_rng(seed)
    X, V = rng.normal(size=(23, p)), 0.3 * rng.normal(size=(23, p))
    k_true = rng.uniform(1.0, 40.0, p)
    y = X @ k_true - 2.0 * V @ np.sqrt(k_true) + 0.5 * rng.normal(size=23)
    return X, V, y


def _g(X, V, y, k):
    r = X @ k - 2.0 * V @ np.sqrt(np.maximum(k, 0.0)) - y
    return float(r @ r)


def test_levenberg_marquardt_reaches_the_least_squares_minimum():
    """Same minimum as scipy's trust-region least squares on the same residual (large residual:
    the exact-Hessian steps must not stop early)."""
    for seed in range(5):
        X, V, y = _problem(4, seed)
        k, evaluations = levenberg_marquardt(X, V, y, np.full(4, 10.0), 0.0, 1e-10, 500)
        ref = least_squares(lambda th: X @ th ** 2 - 2.0 * V @ th - y, np.full(4, np.sqrt(10.0)),
                            xtol=1e-14, ftol=1e-14, gtol=1e-14)
        assert 1 < evaluations < 500
        assert _g(X, V, y, np.abs(k)) <= 2.0 * ref.cost * (1.0 + 1e-8)


def test_single_constant_minimum_is_the_global_minimum_over_k_nonnegative():
    grid = np.linspace(0.0, 100.0, 200001)
    for seed in range(20):
        X, V, y = _problem(1, seed)
        if seed % 4 == 0:
            y = -y  # minimum at k = 0
        k = single_constant_minimum(X[:, 0], V[:, 0], y, 0.0)
        costs = [_g(X, V, y, np.array([g])) for g in grid[::100]]
        assert k >= 0.0
        assert _g(X, V, y, np.array([k])) <= min(costs) + 1e-12


def test_estimation_runs_on_one_blas_thread_and_restores_the_pools():
    """grasp.estimate.single_blas_thread: every BLAS pool runs one thread inside, the earlier
    sizes come back after, and the controller (the scan of the loaded libraries) is made once."""
    from threadpoolctl import threadpool_info
    from grasp.estimate import _blas_controller, single_blas_thread
    before = {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}
    with single_blas_thread():
        inside = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    after = {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}
    assert inside and all(n == 1 for n in inside)
    assert after == before
    assert _blas_controller() is _blas_controller()


def test_cubic_real_roots_match_the_companion_matrix_eigenvalues():
    """grasp.estimate._cubic_real_roots (closed form, deflation, Newton polish) finds the real
    roots np.roots finds, also for roots ten orders of magnitude apart."""
    from grasp.estimate import _cubic_real_roots
    rng = np.random.default_rng(1)
    for _ in range(3000):
        c = rng.normal(size=4) * 10.0 ** rng.uniform(-3, 3, 4)
        ref = np.roots(c)
        ref = np.sort(ref[np.abs(ref.imag) <= 1e-7 * (1.0 + np.abs(ref.real))].real)
        roots = np.sort(_cubic_real_roots(*c))
        assert roots.shape == ref.shape, (c, roots, ref)
        np.testing.assert_allclose(roots, ref, rtol=1e-9, atol=1e-12)
