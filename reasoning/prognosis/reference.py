"""The prognoser's covariance as a scikit-learn kernel: the reference GPBatch is checked against.

``reference_kernel()`` is ``C·RBF + C·SaturatingTrend + White``, the covariance of
:mod:`reasoning.prognosis.gp` with the same bounds, so a ``GaussianProcessRegressor`` with
``normalize_y=True`` maximises the same log marginal likelihood GPBatch does. The benchmark
times a loop of those fits against one batched update; the tests compare optima and means.
"""

from __future__ import annotations

import numpy as np
from sklearn.gaussian_process.kernels import RBF, Hyperparameter, Kernel, WhiteKernel
from sklearn.gaussian_process.kernels import ConstantKernel as C

from .gp import INITIAL, LOG_BOUNDS, trend_basis


class SaturatingTrend(Kernel):
    """k(x, x') = 1 + g(x)·g(x'), g(x) = τ(1 − e^{−x/τ}): a Bayesian linear model on the
    first-order thermal response [1, g]; τ → ∞ gives scikit-learn's DotProduct(σ₀ = 1)."""

    def __init__(self, tau: float = 5.0, tau_bounds=(0.05, 100.0)) -> None:
        self.tau = tau
        self.tau_bounds = tau_bounds

    @property
    def hyperparameter_tau(self) -> Hyperparameter:
        return Hyperparameter("tau", "numeric", self.tau_bounds)

    def __call__(self, X, Y=None, eval_gradient: bool = False):
        X = np.asarray(X, dtype=float)[:, 0]
        gx, hx = trend_basis(X, self.tau)
        if Y is None:
            gy, hy = gx, hx
        else:
            if eval_gradient:
                raise ValueError("the gradient is only defined when Y is None")
            gy, hy = trend_basis(np.asarray(Y, dtype=float)[:, 0], self.tau)
        K = 1.0 + np.outer(gx, gy)
        if not eval_gradient:
            return K
        if self.hyperparameter_tau.fixed:
            return K, np.empty((X.size, X.size, 0))
        return K, (np.outer(hx, gy) + np.outer(gx, hy))[:, :, None]

    def diag(self, X) -> np.ndarray:
        g, _ = trend_basis(np.asarray(X, dtype=float)[:, 0], self.tau)
        return 1.0 + g ** 2

    def is_stationary(self) -> bool:
        return False


def reference_kernel() -> Kernel:
    """The GPBatch covariance, at its initial point and within its bounds."""
    b = np.exp(LOG_BOUNDS)
    c1, ell, c2, noise, tau = np.exp(INITIAL)
    return (C(c1, tuple(b[0])) * RBF(ell, tuple(b[1]))
            + C(c2, tuple(b[2])) * SaturatingTrend(tau, tuple(b[4]))
            + WhiteKernel(noise, tuple(b[3])))
