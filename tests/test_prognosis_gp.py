"""The batched GP: its marginal-likelihood fit agrees with scikit-learn on the same kernel."""

from __future__ import annotations

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor

from reasoning.prognosis.gp import GPBatch
from reasoning.prognosis.reference import reference_kernel


def history(seed: int = 0, q: int = 6, k: int = 60):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 600, 1200)
    y = 40 + 60 * (1 - np.exp(-t / 1000)) + rng.normal(0, 0.5, t.size)  # a heating housing
    idx = np.sort(np.array([rng.choice(t.size, k, replace=False) for _ in range(q)]), axis=1)
    return (t[idx] - t[0]) / (t[-1] - t[0]), y[idx]


def test_fit_matches_sklearn_marginal_likelihood_and_mean() -> None:
    x, y = history()
    single = GPBatch(iterations=40).fit(x[:1], y[:1])
    batch = GPBatch(start=single.theta_[0], iterations=40, tol=1e-9).fit(x, y)
    kernel = reference_kernel()
    xs = np.linspace(0.0, 1.5, 40)
    mean, std = batch.predict(xs)
    for b in range(x.shape[0]):
        gp = GaussianProcessRegressor(kernel, normalize_y=True, n_restarts_optimizer=2,
                                      random_state=0).fit(x[b][:, None], y[b])
        # the same optimum (or a better one) of the same likelihood
        assert batch.log_marginal_likelihood()[b] >= gp.log_marginal_likelihood_value_ - 0.05
        ref = gp.predict(xs[:, None])
        assert np.max(np.abs(mean[b] - ref)) < 0.3  # °C, up to 50 % past the data
    assert np.all(std > 0)


def test_duty_cycle_term_matches_sklearn() -> None:
    """With the profile's period the covariance gains the duty-cycle series; the batch and
    scikit-learn (reasoning.prognosis.reference.DutyCycle) maximise the same likelihood to
    the same optimum (this likelihood has several, so each side's search starts at the
    other's answer rather than racing to its own)."""
    rng = np.random.default_rng(1)
    t = np.linspace(0, 600, 1200)
    y = 40 + 60 * (1 - np.exp(-t / 1000)) + 0.8 * np.sin(2 * np.pi * t / 45) + rng.normal(
        0, 0.3, t.size)
    idx = np.sort(np.array([rng.choice(t.size, 80, replace=False) for _ in range(3)]), axis=1)
    x, y = t[idx] / 600, y[idx]
    period = 45 / 600
    xs = np.linspace(0.0, 1.5, 40)
    for b in range(x.shape[0]):
        gp = GaussianProcessRegressor(reference_kernel(period), normalize_y=True,
                                      random_state=0).fit(x[b][:, None], y[b])
        # sklearn's theta is (c₁, ℓ, c₂, τ, σₙ², c₃, r); ours puts σₙ² before τ
        theta = gp.kernel_.theta[[0, 1, 2, 4, 3, 5, 6]]
        # the same objective: our likelihood at sklearn's optimum is sklearn's
        at = GPBatch(period=period, start=theta, iterations=0).fit(x[b:b + 1], y[b:b + 1])
        assert abs(-at.nll(theta[None])[0] - gp.log_marginal_likelihood_value_) < 1e-6
        # and the same optimum: started there, our Newton steps stay
        one = GPBatch(period=period, start=theta, iterations=10, tol=1e-9).fit(
            x[b:b + 1], y[b:b + 1])
        assert abs(one.log_marginal_likelihood()[0] - gp.log_marginal_likelihood_value_) < 1e-3
        mean, _ = one.predict(xs)
        assert np.max(np.abs(mean[0] - gp.predict(xs[:, None]))) < 0.05


def test_derivatives_match_finite_differences() -> None:
    """The analytic gradient and Hessian (low-rank atoms) against central differences."""
    x, y = history(q=2, k=40)
    for period in (None, 0.1):
        batch = GPBatch(period=period, iterations=0).fit(x, y)  # θ at its initial point
        theta = batch.theta_ + 0.3
        grad, _, hessian = batch._derivatives(batch._evaluate(theta))
        step = 1e-6
        for i in range(theta.shape[1]):
            e = np.zeros(theta.shape[1])
            e[i] = step
            up, down = batch._evaluate(theta + e)["nll"], batch._evaluate(theta - e)["nll"]
            assert np.allclose(grad[:, i], (up - down) / (2 * step), rtol=1e-4, atol=1e-5)
            g_up = batch._derivatives(batch._evaluate(theta + e))[0]
            g_down = batch._derivatives(batch._evaluate(theta - e))[0]
            assert np.allclose(hessian[:, :, i], (g_up - g_down) / (2 * step), rtol=1e-4,
                               atol=1e-4)


def test_samples_are_reproducible_for_a_seed() -> None:
    x, y = history(q=3)
    batch = GPBatch(iterations=20).fit(x, y)
    xs = np.linspace(1.0, 2.0, 20)
    a = batch.sample(xs, 5, np.random.default_rng(7))
    b = batch.sample(xs, 5, np.random.default_rng(7))
    assert a.shape == (3, 5, 20) and np.array_equal(a, b)


def test_each_gp_in_a_batch_is_fitted_as_if_alone() -> None:
    """The fit shrinks its batch as GPs converge and writes each one back when it does;
    none of that may change a GP's own steps: the batch gives what one GP alone gives."""
    x, y = history(seed=3, q=8, k=50)
    for period in (None, 0.1):
        start = GPBatch(period=period, iterations=40).fit(x[:1], y[:1]).theta_[0] + 0.4
        batch = GPBatch(period=period, start=start, iterations=6, tol=1e-3).fit(x, y)
        xs = np.linspace(0.0, 1.3, 25)
        mean, std = batch.predict(xs)
        for b in range(x.shape[0]):
            alone = GPBatch(period=period, start=start, iterations=6, tol=1e-3).fit(
                x[b : b + 1], y[b : b + 1])
            m1, s1 = alone.predict(xs)
            assert np.allclose(batch.theta_[b], alone.theta_[0], rtol=0, atol=1e-8)
            assert np.allclose(mean[b], m1[0], atol=1e-8) and np.allclose(std[b], s1[0],
                                                                          atol=1e-8)


def test_a_long_rbf_as_a_series_gives_the_dense_likelihood_and_derivatives(
        monkeypatch) -> None:
    """Where the RBF's length-scale is long, K⁻¹ comes by Woodbury's identity from its
    series; the likelihood and its derivatives are those of the dense factor, and a short
    RBF is factored whole."""
    import reasoning.prognosis.gp as gp

    x, y = history(seed=5, q=8, k=60)
    rng = np.random.default_rng(2)
    for period in (None, 0.1):
        batch = GPBatch(period=period, iterations=0).fit(x, y)
        theta = batch.theta_ + rng.normal(0.0, 0.3, batch.theta_.shape)
        theta[:, 1] = np.log(np.linspace(0.4, 20.0, x.shape[0]))  # ℓ: 0.4 … 20 spans
        theta[:, 3] = np.log(np.linspace(1e-4, 1e-1, x.shape[0]))  # σₙ²
        terms = gp.series_terms(batch._half_range, *np.exp(theta[:, [1, 0, 3]]).T)
        assert terms.min() > 0 and terms[-1] < terms[0] <= gp.SERIES_TERMS
        # the series itself: the RBF to SERIES_TOL of the noise variance, or to rounding
        for b in (0, x.shape[0] - 1):
            ell, c1 = np.exp(theta[b, 1]), np.exp(theta[b, 0])
            phi = gp.rbf_series(x[b:b + 1] - batch._centre[b], np.array([ell]), terms[b])[0]
            dense = c1 * np.exp(-0.5 * batch._d2[b] / ell ** 2)
            allowed = max(gp.SERIES_TOL * np.exp(theta[b, 3]), 1e-14 * c1)
            assert np.abs(c1 * phi @ phi.T - dense).max() <= allowed
        series_state = batch._evaluate(theta)
        grad_s, _, hess_s = batch._derivatives(series_state)
        with monkeypatch.context() as m:
            m.setattr(gp, "series_terms", lambda *a: np.zeros(x.shape[0], dtype=int))
            dense_state = batch._evaluate(theta)
            grad_d, _, hess_d = batch._derivatives(dense_state)
        assert np.allclose(series_state["nll"], dense_state["nll"], rtol=1e-8, atol=1e-8)
        assert np.allclose(grad_s, grad_d, rtol=1e-5, atol=1e-4)
        assert np.allclose(hess_s, hess_d, rtol=1e-4, atol=1e-3)
    short = gp.series_terms(np.array([0.5]), np.array([0.05]), np.array([1.0]),
                            np.array([1e-3]))
    assert short[0] == 0  # ten length-scales across: factored whole
