"""A batch of small Gaussian processes fitted by marginal likelihood, all at once.

The prognoser fits q GPs (default 50) of k points each (default up to 100) at every
prediction time. Each has the covariance

    k(x, x') = c₁·exp(−(x − x')² / 2ℓ²) + c₂·(1 + x·x') + σₙ²·δ,

an RBF for the wiggles plus a linear (DotProduct) term for the trend, with inputs scaled to
the history's span and outputs standardised. The trend term is what lets a trajectory reach a
failure threshold: an RBF alone returns to its mean about one length-scale past the data
(shared/reference/phm-anchors.md §3.3). This is scikit-learn's
``C·RBF + C·DotProduct(σ₀=1, fixed) + White`` with ``normalize_y=True``, so the two can be
compared one to one.

The hyperparameters (log c₁, log ℓ, log c₂, log σₙ²) of every GP maximise its own log
marginal likelihood. They are found by Fisher scoring on all q problems in lockstep,
started from a warm guess: the previous update's optimum, or one GP fitted first. Subsets
of one history have nearly the same optimum, so a few steps suffice; that, and doing the
small LAPACK work for the batch in one place, is why one update costs tens of milliseconds
where a loop of library fits costs about a second.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

LOG_BOUNDS = np.array([[-6.0, 6.0],  # log c1
                       [math.log(0.02), math.log(20.0)],  # log length-scale (scaled input)
                       [-8.0, 6.0],  # log c2
                       [math.log(1e-6), math.log(2.0)]])  # log noise variance
INITIAL = np.array([0.0, math.log(0.5), 0.0, math.log(0.05)])


def _cho_inverse(K: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Per-matrix Cholesky and inverse with LAPACK (faster than numpy's batched inverse)."""
    n_batch, n, _ = K.shape
    inv = np.empty_like(K)
    logdet = np.empty(n_batch)
    ok = True
    for b in range(n_batch):
        c, info = lapack.dpotrf(K[b], lower=1, clean=1)
        if info != 0:
            ok = False
            c, info = lapack.dpotrf(K[b] + 1e-6 * np.eye(n), lower=1, clean=1)
        logdet[b] = 2.0 * np.log(np.diag(c)).sum()
        ci, _ = lapack.dpotri(c, lower=1)
        ci = np.tril(ci)
        inv[b] = ci + np.tril(ci, -1).T
    return inv, logdet, ok


def _psd_factor(cov: np.ndarray) -> np.ndarray:
    """A square root of every posterior covariance: Cholesky with a jitter scaled to the
    diagonal, and for the rare one rounding leaves indefinite (a long extrapolation of a
    near-noiseless fit), the eigen-decomposition with its negative roundings set to zero."""
    m = cov.shape[-1]
    scale = np.maximum(np.einsum("bii->b", cov) / m, 1e-12)
    jittered = cov + (1e-9 * scale)[:, None, None] * np.eye(m)[None]
    try:
        return np.linalg.cholesky(jittered)
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(jittered)
        return v * np.sqrt(np.clip(w, 0.0, None))[:, None, :]


class GPBatch:
    """q independent GPs on (q, k) inputs and outputs; fit, then predict or sample."""

    def __init__(self, x: np.ndarray, y: np.ndarray) -> None:
        self.x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        self.y_mean = y.mean(axis=1, keepdims=True)
        self.y_std = y.std(axis=1, keepdims=True) + 1e-12
        self.y = (y - self.y_mean) / self.y_std
        self.d2 = (self.x[:, :, None] - self.x[:, None, :]) ** 2
        self.lin = 1.0 + self.x[:, :, None] * self.x[:, None, :]
        self.eye = np.eye(self.x.shape[1])
        self.theta = np.tile(INITIAL, (self.x.shape[0], 1))

    # -- the marginal likelihood ----------------------------------------------------------

    def _parts(self, theta: np.ndarray):
        c1, ell, c2, noise = np.exp(theta).T
        rbf = np.exp(-0.5 * self.d2 / (ell[:, None, None] ** 2))
        k_rbf = c1[:, None, None] * rbf
        k_lin = c2[:, None, None] * self.lin
        K = k_rbf + k_lin + noise[:, None, None] * self.eye
        return K, k_rbf, k_lin, ell, noise

    def _factor(self, theta: np.ndarray):
        """K's parts and inverse at ``theta``; the last one is kept, since scoring asks for
        the same point twice (the trial's likelihood, then its gradient once accepted)."""
        cached = getattr(self, "_cache", None)
        if cached is not None and np.array_equal(cached[0], theta):
            return cached[1]
        parts = self._parts(theta)
        inv, logdet, ok = _cho_inverse(parts[0])
        value = (parts, inv, logdet, ok)
        self._cache = (theta.copy(), value)
        return value

    def nll(self, theta: np.ndarray | None = None) -> np.ndarray:
        """Negative log marginal likelihood of every GP (standardised outputs)."""
        theta = self.theta if theta is None else theta
        _, inv, logdet, _ = self._factor(theta)
        n = self.y.shape[1]
        quad = np.einsum("bi,bij,bj->b", self.y, inv, self.y)
        return 0.5 * quad + 0.5 * logdet + 0.5 * n * math.log(2 * math.pi)

    def log_marginal_likelihood(self) -> np.ndarray:
        """Per GP, in sklearn's convention (``normalize_y``: of the standardised outputs)."""
        return -self.nll()

    def _gradient_and_fisher(self, theta: np.ndarray):
        # With A_i = K⁻¹∂K_i: the linear term is rank two (c₂·U·Uᵀ, U = [1, x]) and the
        # noise term is σₙ²·K⁻¹ itself, so only the two RBF derivatives need full products.
        (_, k_rbf, _, ell, noise), inv, _, _ = self._factor(theta)
        c2 = np.exp(theta[:, 2])
        alpha = np.einsum("bij,bj->bi", inv, self.y)
        d1 = k_rbf
        d2 = k_rbf * (self.d2 / (ell[:, None, None] ** 2))
        U = np.stack([np.ones_like(self.x), self.x], axis=2)  # (b, k, 2)
        V = inv @ U
        # K⁻¹·k_rbf without a product: k_rbf = K − c₂UUᵀ − σₙ²I, so it is I − c₂VUᵀ − σₙ²K⁻¹
        A1 = self.eye - c2[:, None, None] * (V @ np.transpose(U, (0, 2, 1))) - (
            noise[:, None, None] * inv)
        A2 = inv @ d2
        W = np.transpose(U, (0, 2, 1)) @ V  # Uᵀ K⁻¹ U, (b, 2, 2)
        ua = np.einsum("bki,bk->bi", U, alpha)  # Uᵀα
        grad = np.empty(theta.shape)
        grad[:, 0] = 0.5 * (np.einsum("bii->b", A1) - np.einsum("bi,bij,bj->b", alpha, d1, alpha))
        grad[:, 1] = 0.5 * (np.einsum("bii->b", A2) - np.einsum("bi,bij,bj->b", alpha, d2, alpha))
        grad[:, 2] = 0.5 * c2 * (np.einsum("bii->b", W) - np.einsum("bi,bi->b", ua, ua))
        grad[:, 3] = 0.5 * noise * (np.einsum("bii->b", inv) - np.einsum("bi,bi->b", alpha, alpha))
        A1V = A1 @ V
        A2V = A2 @ V
        f = np.empty((theta.shape[0], 4, 4))
        f[:, 0, 0] = np.einsum("bij,bji->b", A1, A1)
        f[:, 0, 1] = np.einsum("bij,bji->b", A1, A2)
        f[:, 1, 1] = np.einsum("bij,bji->b", A2, A2)
        f[:, 0, 2] = c2 * np.einsum("bki,bki->b", U, A1V)
        f[:, 1, 2] = c2 * np.einsum("bki,bki->b", U, A2V)
        f[:, 2, 2] = c2 ** 2 * np.einsum("bij,bji->b", W, W)
        f[:, 0, 3] = noise * np.einsum("bij,bji->b", A1, inv)
        f[:, 1, 3] = noise * np.einsum("bij,bji->b", A2, inv)
        f[:, 2, 3] = noise * c2 * np.einsum("bki,bki->b", V, V)
        f[:, 3, 3] = noise ** 2 * np.einsum("bij,bji->b", inv, inv)
        for i, j in ((1, 0), (2, 0), (2, 1), (3, 0), (3, 1), (3, 2)):
            f[:, i, j] = f[:, j, i]
        return grad, 0.5 * f

    def fit(self, start: np.ndarray | None = None, iterations: int = 30,
            tol: float = 1e-5) -> np.ndarray:
        """Maximise every GP's marginal likelihood by damped Fisher scoring."""
        q = self.x.shape[0]
        theta = np.tile(INITIAL if start is None else start, (q, 1)) if (
            start is None or np.ndim(start) == 1) else np.array(start, dtype=float)
        theta = np.clip(theta, LOG_BOUNDS[:, 0], LOG_BOUNDS[:, 1])
        damping = np.full(q, 1e-3)
        current = self.nll(theta)
        active = np.ones(q, dtype=bool)
        for _ in range(iterations):
            if not active.any():
                break
            grad, fisher = self._gradient_and_fisher(theta)
            step = -np.linalg.solve(fisher + damping[:, None, None] * np.eye(4),
                                    grad[:, :, None])[:, :, 0]
            trial = np.clip(theta + np.where(active[:, None], step, 0.0),
                            LOG_BOUNDS[:, 0], LOG_BOUNDS[:, 1])
            value = self.nll(trial)
            better = value < current
            gain = current - value
            theta = np.where(better[:, None], trial, theta)
            current = np.where(better, value, current)
            damping = np.where(better, damping / 3.0, damping * 10.0)
            converged = (better & (gain < tol)) | (damping > 1e6) | (
                np.abs(grad).max(axis=1) < tol)
            active &= ~converged
        self.theta = theta
        return theta

    # -- prediction -----------------------------------------------------------------------

    def _cross(self, xs: np.ndarray, theta: np.ndarray) -> np.ndarray:
        c1, ell, c2, _ = np.exp(theta).T
        d2 = (xs[None, :, None] - self.x[:, None, :]) ** 2
        return c1[:, None, None] * np.exp(-0.5 * d2 / ell[:, None, None] ** 2) + (
            c2[:, None, None] * (1.0 + xs[None, :, None] * self.x[:, None, :]))

    def predict(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predictive mean and standard deviation of the latent function at ``xs``, (q, m)."""
        _, inv, _, _ = self._factor(self.theta)
        ks = self._cross(xs, self.theta)
        mean = np.einsum("bmi,bi->bm", ks, np.einsum("bij,bj->bi", inv, self.y))
        c1, _, c2, _ = np.exp(self.theta).T
        prior = c1[:, None] + c2[:, None] * (1.0 + xs[None, :] ** 2)
        var = prior - np.einsum("bmi,bij,bmj->bm", ks, inv, ks)
        std = np.sqrt(np.maximum(var, 1e-12))
        return mean * self.y_std + self.y_mean, std * self.y_std

    def sample(self, xs: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` posterior trajectories of every GP at ``xs``: (q, n, m)."""
        _, inv, _, _ = self._factor(self.theta)
        ks = self._cross(xs, self.theta)
        mean = np.einsum("bmi,bi->bm", ks, np.einsum("bij,bj->bi", inv, self.y))
        c1, ell, c2, _ = np.exp(self.theta).T
        dss = (xs[:, None] - xs[None, :]) ** 2
        kss = c1[:, None, None] * np.exp(-0.5 * dss[None] / ell[:, None, None] ** 2) + (
            c2[:, None, None] * (1.0 + xs[None, :, None] * xs[None, None, :]))
        cov = kss - ks @ inv @ np.transpose(ks, (0, 2, 1))
        m = xs.size
        L = _psd_factor(0.5 * (cov + np.transpose(cov, (0, 2, 1))))
        z = rng.standard_normal((self.x.shape[0], m, n))
        draws = mean[:, :, None] + L @ z  # (q, m, n)
        return np.transpose(draws, (0, 2, 1)) * self.y_std[:, :, None] + self.y_mean[:, :, None]
