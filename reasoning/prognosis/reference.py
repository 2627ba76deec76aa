"""The prognoser's covariance as a scikit-learn kernel: the reference GPBatch is checked against.

``reference_kernel()`` is ``C·RBF + C·SaturatingTrend + White`` (``+ C·DutyCycle`` when
the profile has a period), the covariance of :mod:`reasoning.prognosis.gp` with the same
bounds, so a ``GaussianProcessRegressor`` with
``normalize_y=True`` maximises the same log marginal likelihood GPBatch does. The benchmark
times a loop of those fits against one batched update; the tests compare optima and means.
"""

from __future__ import annotations

import numpy as np
from sklearn.gaussian_process.kernels import RBF, Hyperparameter, Kernel, WhiteKernel
from sklearn.gaussian_process.kernels import ConstantKernel as C

from .gp import (
    CYCLE_BOUNDS,
    CYCLE_INITIAL,
    HARMONICS,
    INITIAL,
    LOG_BOUNDS,
    cycle_basis,
    cycle_order,
    trend_basis,
)


class SaturatingTrend(Kernel):
    """k(x, x') = 1 + g(x)·g(x'), g(x) = τ(1 − e^{−x/τ}).

    A Bayesian linear model on the first-order thermal response [1, g]; τ → ∞ gives scikit-learn's
    DotProduct(σ₀ = 1).
    """

    def __init__(self, tau: float = 5.0, tau_bounds=(0.05, 100.0)) -> None:
        self.tau = tau
        self.tau_bounds = tau_bounds

    @property
    def hyperparameter_tau(self) -> Hyperparameter:
        """The time constant's hyperparameter."""
        return Hyperparameter("tau", "numeric", self.tau_bounds)

    def __call__(self, X, Y=None, eval_gradient: bool = False):
        """The kernel matrix (and its gradient in log τ when asked)."""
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
        """The kernel's diagonal."""
        g, _ = trend_basis(np.asarray(X, dtype=float)[:, 0], self.tau)
        return 1.0 + g ** 2

    def is_stationary(self) -> bool:
        """False: the trend is not stationary."""
        return False


class DutyCycle(Kernel):
    """k(x, x') = Σ_{h=1…H} r^{h−1}·cos(hω(x − x')), ω = 2π/period.

    The duty cycle's periodic term as a Fourier series with geometrically falling weights; the
    period is the profile's, not a hyperparameter.
    """

    def __init__(self, decay: float = 0.5, period: float = 1.0, harmonics: int = HARMONICS,
                 decay_bounds=(0.05, 1.0)) -> None:
        self.decay = decay
        self.period = period
        self.harmonics = harmonics
        self.decay_bounds = decay_bounds

    @property
    def hyperparameter_decay(self) -> Hyperparameter:
        """The harmonics' decay hyperparameter."""
        return Hyperparameter("decay", "numeric", self.decay_bounds)

    def _features(self, X) -> np.ndarray:
        return cycle_basis(np.asarray(X, dtype=float)[:, 0], self.period, self.harmonics)

    def __call__(self, X, Y=None, eval_gradient: bool = False):
        """The kernel matrix (and its gradient in log decay when asked)."""
        order = cycle_order(self.harmonics)
        w = self.decay ** order
        fx = self._features(X)
        fy = fx if Y is None else self._features(Y)
        K = (fx * w) @ fy.T
        if not eval_gradient:
            return K
        if Y is not None:
            raise ValueError("the gradient is only defined when Y is None")
        if self.hyperparameter_decay.fixed:
            return K, np.empty((K.shape[0], K.shape[1], 0))
        return K, ((fx * (w * order)) @ fx.T)[:, :, None]

    def diag(self, X) -> np.ndarray:
        """The kernel's diagonal."""
        return np.full(np.asarray(X).shape[0], float(np.sum(self.decay ** np.arange(
            self.harmonics))))

    def is_stationary(self) -> bool:
        """True: the periodic term is stationary."""
        return True


def reference_kernel(period: float | None = None) -> Kernel:
    """The GPBatch covariance, at its initial point and within its bounds.

    ``period`` in the scaled input, as GPBatch takes it.
    """
    b = np.exp(LOG_BOUNDS)
    c1, ell, c2, noise, tau = np.exp(INITIAL)
    kernel = (C(c1, tuple(b[0])) * RBF(ell, tuple(b[1]))
              + C(c2, tuple(b[2])) * SaturatingTrend(tau, tuple(b[4]))
              + WhiteKernel(noise, tuple(b[3])))
    if period is not None:
        cb = np.exp(CYCLE_BOUNDS)
        c3, r = np.exp(CYCLE_INITIAL)
        kernel = kernel + C(c3, tuple(cb[0])) * DutyCycle(r, period, HARMONICS, tuple(cb[1]))
    return kernel
