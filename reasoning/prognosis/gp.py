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

    def nll(self, theta: np.ndarray | None = None) -> np.ndarray:
        """Negative log marginal likelihood of every GP (standardised outputs)."""
        theta = self.theta if theta is None else theta
        K = self._parts(theta)[0]
        out = np.empty(K.shape[0])
        n = K.shape[1]
        for b in range(K.shape[0]):
            c, info = lapack.dpotrf(K[b], lower=1, clean=1)
            if info != 0:
                out[b] = np.inf
                continue
            a, _ = lapack.dpotrs(c, self.y[b], lower=1)
            out[b] = 0.5 * self.y[b] @ a + np.log(np.diag(c)).sum() + 0.5 * n * math.log(
                2 * math.pi)
        return out

    def log_marginal_likelihood(self) -> np.ndarray:
        """Per GP, in sklearn's convention (``normalize_y``: of the standardised outputs)."""
        return -self.nll()

    def _gradient_and_fisher(self, theta: np.ndarray):
        K, k_rbf, k_lin, ell, noise = self._parts(theta)
        inv, _, _ = _cho_inverse(K)
        alpha = np.einsum("bij,bj->bi", inv, self.y)
        dK = [k_rbf, k_rbf * (self.d2 / (ell[:, None, None] ** 2)), k_lin,
              noise[:, None, None] * self.eye]
        A = [inv @ d for d in dK]
        grad = np.empty(theta.shape)
        fisher = np.empty((theta.shape[0], 4, 4))
        for i in range(4):
            a_d = np.einsum("bi,bij,bj->b", alpha, dK[i], alpha)
            grad[:, i] = 0.5 * (np.einsum("bii->b", A[i]) - a_d)
            for j in range(i, 4):
                f = 0.5 * np.einsum("bij,bji->b", A[i], A[j])
                fisher[:, i, j] = fisher[:, j, i] = f
        return grad, fisher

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
        K = self._parts(self.theta)[0]
        inv, _, _ = _cho_inverse(K)
        ks = self._cross(xs, self.theta)
        mean = np.einsum("bmi,bi->bm", ks, np.einsum("bij,bj->bi", inv, self.y))
        c1, _, c2, _ = np.exp(self.theta).T
        prior = c1[:, None] + c2[:, None] * (1.0 + xs[None, :] ** 2)
        var = prior - np.einsum("bmi,bij,bmj->bm", ks, inv, ks)
        std = np.sqrt(np.maximum(var, 1e-12))
        return mean * self.y_std + self.y_mean, std * self.y_std

    def sample(self, xs: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` posterior trajectories of every GP at ``xs``: (q, n, m)."""
        K = self._parts(self.theta)[0]
        inv, _, _ = _cho_inverse(K)
        ks = self._cross(xs, self.theta)
        mean = np.einsum("bmi,bi->bm", ks, np.einsum("bij,bj->bi", inv, self.y))
        c1, ell, c2, _ = np.exp(self.theta).T
        dss = (xs[:, None] - xs[None, :]) ** 2
        kss = c1[:, None, None] * np.exp(-0.5 * dss[None] / ell[:, None, None] ** 2) + (
            c2[:, None, None] * (1.0 + xs[None, :, None] * xs[None, None, :]))
        cov = kss - ks @ inv @ np.transpose(ks, (0, 2, 1))
        m = xs.size
        L = np.linalg.cholesky(cov + 1e-8 * np.eye(m)[None])
        z = rng.standard_normal((K.shape[0], m, n))
        draws = mean[:, :, None] + L @ z  # (q, m, n)
        return np.transpose(draws, (0, 2, 1)) * self.y_std[:, :, None] + self.y_mean[:, :, None]
