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
    batch = GPBatch(x, y)
    single = GPBatch(x[:1], y[:1])
    batch.fit(start=single.fit(iterations=40)[0], iterations=40, tol=1e-9)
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


def test_samples_are_reproducible_for_a_seed() -> None:
    x, y = history(q=3)
    batch = GPBatch(x, y)
    batch.fit(iterations=20)
    xs = np.linspace(1.0, 2.0, 20)
    a = batch.sample(xs, 5, np.random.default_rng(7))
    b = batch.sample(xs, 5, np.random.default_rng(7))
    assert a.shape == (3, 5, 20) and np.array_equal(a, b)
