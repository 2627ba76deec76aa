"""A batch of small Gaussian processes fitted by marginal likelihood, all at once.

The prognoser fits q GPs (default 50) of k points each (default up to 100) at every
prediction time. Each has the covariance

    k(x, x') = c₁·exp(−(x − x')² / 2ℓ²) + c₂·(1 + g(x)·g(x')) + σₙ²·δ,
    g(x) = τ·(1 − exp(−x/τ)),

an RBF for the wiggles (the duty cycle's heating and cooldown) plus a *saturating thermal
trend*: a Bayesian linear model on the basis [1, g]. The housing is a first-order thermal
lag, so under a steady fault power it approaches its equilibrium as 1 − exp(−t/τ); g has
slope 1 at onset and exp(−x/τ) after it, and as τ → ∞ it becomes x, the plain DotProduct
trend. The trend is what lets a trajectory reach the failure threshold at all (an RBF alone
returns to its mean about one length-scale past the data, shared/reference/phm-anchors.md
§3.3); its curvature is what puts the crossing at the right time. The straight-line trend
carried the average slope since onset forward, and the housing's slope falls as it heats
(7.8 → 4.5 °C/min in the +50 lb run), so every EOL came early; τ, fitted like the other
hyperparameters, is about 1 000 s on the emulated stand. Inputs are scaled to the
history's span and outputs standardised, as scikit-learn's ``normalize_y=True``;
:mod:`reasoning.prognosis.reference` is the same covariance as a scikit-learn kernel, so the
two can be compared one to one.

The hyperparameters (log c₁, log ℓ, log c₂, log σₙ², log τ) of every GP maximise its own
log marginal likelihood. They are found by damped Fisher scoring on all q problems in
lockstep, started from a warm guess (the previous update's optimum, or one GP fitted first).
Subsets of one history have nearly the same optimum, so a few steps suffice. Every
derivative of K but one RBF term is of low rank or a multiple of K⁻¹, so a step costs one
batched k×k product beyond the Cholesky factors; that, and doing the small LAPACK work for
the batch in one place, is why one update costs a fraction of a loop of library fits.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

PARAMETERS = ("log c_rbf", "log length_scale", "log c_trend", "log noise", "log tau")
LOG_BOUNDS = np.array([[-6.0, 6.0],  # log c1
                       [math.log(0.02), math.log(20.0)],  # log length-scale (scaled input)
                       [-8.0, 6.0],  # log c2
                       [math.log(1e-6), math.log(2.0)],  # log noise variance
                       [math.log(0.05), math.log(100.0)]])  # log τ (scaled input)
INITIAL = np.array([0.0, math.log(0.5), 0.0, math.log(0.05), math.log(5.0)])
#: hyperparameters that are times, and so scale with the input (log ℓ, log τ)
TIME_LIKE = np.array([False, True, False, False, True])


def trend_basis(x: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """g(x) = τ(1 − e^{−x/τ}) and its derivative in log τ, h = g − x·e^{−x/τ}."""
    e = np.exp(-x / tau)
    g = tau * (1.0 - e)
    return g, g - x * e


def _cholesky(K: np.ndarray) -> np.ndarray:
    """Every matrix's lower Cholesky factor, batched; one that rounding leaves indefinite
    gets a small jitter."""
    try:
        return np.linalg.cholesky(K)
    except np.linalg.LinAlgError:
        n = K.shape[-1]
        out = np.empty_like(K)
        for b in range(K.shape[0]):
            c, info = lapack.dpotrf(K[b], lower=1, clean=1)
            if info != 0:
                c, info = lapack.dpotrf(K[b] + 1e-6 * np.trace(K[b]) / n * np.eye(n),
                                        lower=1, clean=1)
            out[b] = c
        return out


def _cho_solve(L: np.ndarray, y: np.ndarray) -> np.ndarray:
    """K⁻¹y for every GP from K's Cholesky factors."""
    out = np.empty_like(y)
    for b in range(L.shape[0]):
        out[b], _ = lapack.dpotrs(L[b], y[b], lower=1)
    return out


def _cho_inverse(L: np.ndarray) -> np.ndarray:
    """K⁻¹ for every GP from K's (clean, lower) Cholesky factors, with LAPACK: faster than
    numpy's batched inverse, which factors K again."""
    lower = np.empty_like(L)
    for b in range(L.shape[0]):
        lower[b], _ = lapack.dpotri(L[b], lower=1)  # the upper triangle stays zero
    diag = np.einsum("bii->bi", lower).copy()
    inv = lower + np.transpose(lower, (0, 2, 1))
    np.einsum("bii->bi", inv)[...] -= diag
    return inv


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
        self.eye = np.eye(self.x.shape[1])
        self.theta = np.tile(INITIAL, (self.x.shape[0], 1))
        self._state: dict | None = None

    # -- the marginal likelihood ----------------------------------------------------------

    def _evaluate(self, theta: np.ndarray) -> dict:
        """K's parts, its inverse and every GP's negative log marginal likelihood at theta."""
        c1, ell, c2, noise, tau = np.exp(theta).T
        k_rbf = c1[:, None, None] * np.exp(-0.5 * self.d2 / (ell[:, None, None] ** 2))
        g, h = trend_basis(self.x, tau[:, None])
        K = k_rbf + c2[:, None, None] * (1.0 + g[:, :, None] * g[:, None, :])
        K += noise[:, None, None] * self.eye
        L = _cholesky(K)
        alpha = _cho_solve(L, self.y)
        logdet = 2.0 * np.log(np.einsum("bii->bi", L)).sum(axis=1)
        n = self.y.shape[1]
        nll = 0.5 * np.einsum("bi,bi->b", self.y, alpha) + 0.5 * logdet + (
            0.5 * n * math.log(2 * math.pi))
        return {"theta": theta, "k_rbf": k_rbf, "g": g, "h": h, "chol": L,
                "alpha": alpha, "nll": nll}

    @staticmethod
    def _inverse(state: dict) -> np.ndarray:
        """K⁻¹ of a state, computed once when first asked (a rejected trial never is)."""
        if "inv" not in state:
            state["inv"] = _cho_inverse(state["chol"])
        return state["inv"]

    def _state_at(self, theta: np.ndarray) -> dict:
        if self._state is None or not np.array_equal(self._state["theta"], theta):
            self._state = self._evaluate(theta)
        return self._state

    def nll(self, theta: np.ndarray | None = None) -> np.ndarray:
        """Negative log marginal likelihood of every GP (standardised outputs)."""
        return self._state_at(self.theta if theta is None else theta)["nll"]

    def log_marginal_likelihood(self) -> np.ndarray:
        """Per GP, in sklearn's convention (``normalize_y``: of the standardised outputs)."""
        return -self.nll()

    def _derivatives(self, state: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gradient, Fisher information and Hessian of the nll in the log hyperparameters.

        With A_i = K⁻¹∂K_i, the gradient is ½(tr A_i − αᵀ∂K_iα) and the Fisher
        information ½tr(A_iA_j). Every A_i is a combination of five "atoms": I, N = K⁻¹,
        E = N·∂K_ℓ, and two of rank two, R₂ = c₂·N·U·Uᵀ (the trend's scale, U = [1, g])
        and R_τ = c₂·N·P·Qᵀ (its time constant, P = [h, g], Q = [g, h]); the RBF scale's is
        I − R₂ − σₙ²N because the three terms sum to K. The Fisher matrix is then
        C·T·Cᵀ with T the 5 × 5 traces of atom products, and only E and tr(E·E) cost a
        full k×k product: everything with a rank-two atom is a k×2 one.
        """
        theta, k_rbf, alpha = state["theta"], state["k_rbf"], state["alpha"]
        inv = self._inverse(state)
        g, h = state["g"], state["h"]
        q, k = g.shape
        _, ell, c2, noise, _ = np.exp(theta).T
        U = np.stack([np.ones_like(g), g], axis=2)  # (q, k, 2)
        P = np.stack([h, g], axis=2)
        Q = np.stack([g, h], axis=2)
        d_ell = k_rbf * (self.d2 / (ell[:, None, None] ** 2))
        E = inv @ d_ell
        V, W = inv @ U, inv @ P
        Ut = np.transpose(U, (0, 2, 1))
        Qt = np.transpose(Q, (0, 2, 1))
        UV, UW, QV, QW = Ut @ V, Ut @ W, Qt @ V, Qt @ W  # (q, 2, 2)

        def flat(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # Σ a∘b, as a batched dot
            return (a.reshape(q, 1, -1) @ b.reshape(q, -1, 1))[:, 0, 0]

        def low(left: np.ndarray, x_right: np.ndarray) -> np.ndarray:  # tr(·) of k×2 pairs
            return np.einsum("bkc,bkc->b", left, x_right)

        tr_N = np.einsum("bii->b", inv)
        tr_E = np.einsum("bii->b", E)
        tr_R2 = c2 * np.einsum("bii->b", UV)
        tr_R5 = c2 * np.einsum("bii->b", QW)
        T = np.empty((q, 5, 5))  # atoms: I, N, E, R2, R5
        pairs = {
            (0, 0): np.full(q, float(k)), (0, 1): tr_N, (0, 2): tr_E, (0, 3): tr_R2,
            (0, 4): tr_R5,
            (1, 1): flat(inv, inv), (1, 2): flat(E, inv),  # N symmetric: tr(EN) = ΣE∘N
            (1, 3): c2 * low(U, inv @ V), (1, 4): c2 * low(Q, inv @ W),
            (2, 2): flat(E, np.ascontiguousarray(np.transpose(E, (0, 2, 1)))),
            (2, 3): c2 * low(U, E @ V), (2, 4): c2 * low(Q, E @ W),
            (3, 3): c2 ** 2 * np.einsum("bij,bji->b", UV, UV),
            (3, 4): c2 ** 2 * np.einsum("bij,bji->b", UW, QV),
            (4, 4): c2 ** 2 * np.einsum("bij,bji->b", QW, QW),
        }
        for (a, b), value in pairs.items():
            T[:, a, b] = T[:, b, a] = value
        zero, one = np.zeros(q), np.ones(q)
        C = np.stack([  # each A_i over the atoms
            np.stack([one, -noise, zero, -one, zero], axis=1),  # c₁ (RBF scale)
            np.stack([zero, zero, one, zero, zero], axis=1),  # ℓ
            np.stack([zero, zero, zero, one, zero], axis=1),  # c₂ (trend scale)
            np.stack([zero, noise, zero, zero, zero], axis=1),  # σₙ²
            np.stack([zero, zero, zero, zero, one], axis=1),  # τ
        ], axis=1)  # (q, 5, 5)
        traces = np.einsum("bia,ba->bi", C, T[:, 0, :])  # tr(A_i) = tr(I·A_i)
        ga, ha = np.einsum("bi,bi->b", g, alpha), np.einsum("bi,bi->b", h, alpha)
        quad = np.stack([
            (alpha[:, None, :] @ k_rbf @ alpha[:, :, None])[:, 0, 0],
            (alpha[:, None, :] @ d_ell @ alpha[:, :, None])[:, 0, 0],
            c2 * (alpha.sum(axis=1) ** 2 + ga ** 2),
            noise * np.einsum("bi,bi->b", alpha, alpha),
            2.0 * c2 * ha * ga], axis=1)
        grad = 0.5 * (traces - quad)
        fisher = 0.5 * np.einsum("bia,bac,bjc->bij", C, T, C)
        # the observed Hessian: H = S − F + bᵢᵀK⁻¹bⱼ with bᵢ = ∂K_iα and
        # S_ij = ½tr(K⁻¹∂²K_ij) − ½αᵀ∂²K_ijα. Most second derivatives repeat a first one
        # (∂²K/∂c₁² = ∂K_c₁, ∂²K/∂c₁∂ℓ = ∂K_ℓ, ...), so S reuses the gradient's entries;
        # only ℓ² and τ² are new, and cross terms between covariance parts are zero.
        tau = np.exp(theta[:, 4])[:, None]
        h2 = h - self.x ** 2 * (1.0 - g / tau) / tau  # ∂h/∂log τ
        b = np.stack([
            (k_rbf @ alpha[:, :, None])[:, :, 0],
            (d_ell @ alpha[:, :, None])[:, :, 0],
            c2[:, None] * (alpha.sum(axis=1)[:, None] + g * ga[:, None]),
            noise[:, None] * alpha,
            c2[:, None] * (h * ga[:, None] + g * ha[:, None])], axis=2)  # (q, k, 5)
        hessian = np.transpose(b, (0, 2, 1)) @ (inv @ b) - fisher
        m_ell = d_ell * (self.d2 / (ell[:, None, None] ** 2) - 2.0)  # ∂²K/∂(log ℓ)²
        s_ell = 0.5 * (flat(inv, m_ell) - (alpha[:, None, :] @ m_ell @ alpha[:, :, None])[
            :, 0, 0])
        h2a = np.einsum("bi,bi->b", h2, alpha)
        s_tau = 0.5 * c2 * (2.0 * (h2[:, None, :] @ (inv @ g[:, :, None]))[:, 0, 0]
                            + 2.0 * (h[:, None, :] @ (inv @ h[:, :, None]))[:, 0, 0]
                            - 2.0 * h2a * ga - 2.0 * ha ** 2)
        for (i, j), value in {(0, 0): grad[:, 0], (0, 1): grad[:, 1], (1, 1): s_ell,
                              (2, 2): grad[:, 2], (2, 4): grad[:, 4], (3, 3): grad[:, 3],
                              (4, 4): s_tau}.items():
            hessian[:, i, j] += value
            if i != j:
                hessian[:, j, i] += value
        return grad, fisher, hessian

    def _rows(self, rows: np.ndarray) -> GPBatch:
        """The GPs ``rows`` as a batch of their own (the ones still converging)."""
        part = object.__new__(GPBatch)
        part.x, part.y, part.d2, part.eye = self.x[rows], self.y[rows], self.d2[rows], self.eye
        return part

    def fit(self, start: np.ndarray | None = None, iterations: int = 30,
            tol: float = 1e-5) -> np.ndarray:
        """Maximise every GP's marginal likelihood by damped Newton / Fisher scoring.

        Each step works on the GPs still converging only, so a warm start where most
        are done after two steps pays for the few that are not.
        """
        q = self.x.shape[0]
        theta = np.tile(INITIAL if start is None else start, (q, 1)) if (
            start is None or np.ndim(start) == 1) else np.array(start, dtype=float)
        theta = np.clip(theta, LOG_BOUNDS[:, 0], LOG_BOUNDS[:, 1])
        damping = np.full(q, 1e-3)
        state = self._evaluate(theta)
        active = np.ones(q, dtype=bool)
        eye = np.eye(theta.shape[1])
        for _ in range(iterations):
            rows = np.flatnonzero(active)
            if rows.size == 0:
                break
            part = self if rows.size == q else self._rows(rows)
            here = state if rows.size == q else {
                key: value[rows] for key, value in state.items() if key != "inv"}
            grad, fisher, hessian = part._derivatives(here)
            # projected: a hyperparameter on its bound that the gradient pushes further
            # out is held there, and the step is solved for the others
            held = ((here["theta"] <= LOG_BOUNDS[:, 0] + 1e-9) & (grad > 0)) | (
                (here["theta"] >= LOG_BOUNDS[:, 1] - 1e-9) & (grad < 0))
            free = ~held
            both = free[:, :, None] & free[:, None, :]
            # Newton on the observed Hessian where it is positive definite (it converges
            # in two or three steps from a warm start, where Fisher scoring creeps);
            # Fisher scoring, always positive, where it is not (far from an optimum)
            hessian = np.where(both, hessian, 0.0) + held[:, :, None] * eye
            fisher = np.where(both, fisher, 0.0) + held[:, :, None] * eye
            convex = np.linalg.eigvalsh(hessian)[:, 0] > 0.0
            curvature = np.where(convex[:, None, None], hessian, fisher)
            grad = np.where(free, grad, 0.0)
            mu = damping[rows]
            step = -np.linalg.solve(curvature + mu[:, None, None] * eye,
                                    grad[:, :, None])[:, :, 0]
            trial = np.clip(here["theta"] + step, LOG_BOUNDS[:, 0], LOG_BOUNDS[:, 1])
            candidate = part._evaluate(trial)
            better = candidate["nll"] < here["nll"]
            gain = here["nll"] - candidate["nll"]
            state.pop("inv", None)  # the accepted rows change below
            accepted = rows[better]
            for key, value in candidate.items():
                state[key][accepted] = value[better]
            damping[rows] = np.where(better, mu / 3.0, mu * 10.0)
            converged = (better & (gain < tol)) | (damping[rows] > 1e6) | (
                np.abs(grad).max(axis=1) < tol)
            active[rows[converged]] = False
        self._state = state
        self.theta = state["theta"]
        return self.theta

    # -- prediction -----------------------------------------------------------------------

    def _cross(self, xs: np.ndarray, theta: np.ndarray) -> np.ndarray:
        c1, ell, c2, _, tau = np.exp(theta).T
        d2 = (xs[None, :, None] - self.x[:, None, :]) ** 2
        g, _ = trend_basis(self.x, tau[:, None])
        gs, _ = trend_basis(xs[None, :], tau[:, None])
        return c1[:, None, None] * np.exp(-0.5 * d2 / ell[:, None, None] ** 2) + (
            c2[:, None, None] * (1.0 + gs[:, :, None] * g[:, None, :]))

    def _prior(self, xs: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Prior covariance at xs, (q, m, m)."""
        c1, ell, c2, _, tau = np.exp(theta).T
        dss = (xs[:, None] - xs[None, :]) ** 2
        gs, _ = trend_basis(xs[None, :], tau[:, None])
        return c1[:, None, None] * np.exp(-0.5 * dss[None] / ell[:, None, None] ** 2) + (
            c2[:, None, None] * (1.0 + gs[:, :, None] * gs[:, None, :]))

    def predict(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predictive mean and standard deviation of the latent function at ``xs``, (q, m)."""
        state = self._state_at(self.theta)
        ks = self._cross(xs, self.theta)
        mean = np.einsum("bmi,bi->bm", ks, state["alpha"])
        c1, _, c2, _, tau = np.exp(self.theta).T
        gs, _ = trend_basis(xs[None, :], tau[:, None])
        prior = c1[:, None] + c2[:, None] * (1.0 + gs ** 2)
        var = prior - np.einsum("bmi,bmi->bm", ks @ self._inverse(state), ks)
        std = np.sqrt(np.maximum(var, 1e-12))
        return mean * self.y_std + self.y_mean, std * self.y_std

    def sample(self, xs: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` posterior trajectories of every GP at ``xs``: (q, n, m)."""
        state = self._state_at(self.theta)
        ks = self._cross(xs, self.theta)
        mean = np.einsum("bmi,bi->bm", ks, state["alpha"])
        cov = self._prior(xs, self.theta) - ks @ self._inverse(state) @ np.transpose(ks, (0, 2, 1))
        m = xs.size
        L = _psd_factor(0.5 * (cov + np.transpose(cov, (0, 2, 1))))
        z = rng.standard_normal((self.x.shape[0], m, n))
        draws = mean[:, :, None] + L @ z  # (q, m, n)
        return np.transpose(draws, (0, 2, 1)) * self.y_std[:, :, None] + self.y_mean[:, :, None]
