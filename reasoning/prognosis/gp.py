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

The hyperparameters (log c₁, log ℓ, log c₂, log σₙ², log τ, and the duty cycle's two) of
every GP maximise its own log marginal likelihood. They are found by damped Newton steps on
the exact Hessian (Fisher scoring where it is not positive definite) on all q problems in
lockstep, started from a warm guess (the previous update's optimum, or one GP fitted first).
Subsets of one history have nearly the same optimum, so a few steps suffice. Every
derivative of K but the RBF's length-scale is of low rank in one shared basis or a multiple
of K⁻¹, so a step costs K⁻¹ and, where ℓ is free to move, one batched k×k product; that,
and doing the small LAPACK work for the batch in one place, is why one update costs a
fraction of a loop of library fits.

K⁻¹ itself is where the rest of the time went (a Cholesky factor, a triangular inverse and
a k×k product per GP per step). On the housing the RBF fades as the fit converges: c₁ goes
to its lower bound and ℓ to its upper one, 20 times the span, because the trend and the duty
cycle explain the data. An RBF that long is, to rounding, a series of a few terms
(:func:`series_terms`), so K is σₙ²I plus a product of a k × m matrix with itself, m a few
tens, and Woodbury's identity gives K⁻¹ and log|K| from an m × m factor. GPs whose RBF is
short are factored whole as before; each GP's arithmetic depends on its own θ only, never
on the rest of its batch. Prediction always factors K whole (once per fit), because the
predictive variance computed from K⁻¹ loses digits the factor keeps.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.linalg import blas, lapack

#: θ = (log c₁, log ℓ, log c₂, log σₙ², log τ), then (log c₃, log r) with a duty cycle
LOG_BOUNDS = np.array([[-6.0, 6.0],  # log c1
                       [math.log(0.02), math.log(20.0)],  # log length-scale (scaled input)
                       [-8.0, 6.0],  # log c2
                       [math.log(1e-6), math.log(2.0)],  # log noise variance
                       [math.log(0.05), math.log(100.0)]])  # log τ (scaled input)
INITIAL = np.array([0.0, math.log(0.5), 0.0, math.log(0.05), math.log(5.0)])
#: the duty-cycle term's, appended when the profile has a period
CYCLE_BOUNDS = np.array([[-8.0, 4.0],  # log c3
                         [math.log(0.05), 0.0]])  # log r, the harmonics' geometric decay
CYCLE_INITIAL = np.array([-2.0, math.log(0.5)])
#: the RBF as a series (:func:`series_terms`): at most this many terms, and what they leave
#: out below this fraction of the noise variance in every entry of K
SERIES_TERMS = 24
SERIES_STEP = 4
SERIES_TOL = 1e-13
_LOG_FACTORIAL = np.cumsum(np.log(np.maximum(np.arange(SERIES_TERMS + 1), 1)))
HARMONICS = 4  # enough for the rise-and-hold of motion and cooldown (its series falls ~1/h²)


def bounds(cycle: bool) -> np.ndarray:
    """The log-hyperparameters' bounds (with the duty cycle's when ``cycle``)."""
    return np.vstack([LOG_BOUNDS, CYCLE_BOUNDS]) if cycle else LOG_BOUNDS


def initial(cycle: bool) -> np.ndarray:
    """The log-hyperparameters' initial point (with the duty cycle's when ``cycle``)."""
    return np.concatenate([INITIAL, CYCLE_INITIAL]) if cycle else INITIAL


def time_like(cycle: bool) -> np.ndarray:
    """Which hyperparameters are times, and so move with the input scale (log ℓ, log τ)."""
    mask = np.array([False, True, False, False, True])
    return np.concatenate([mask, [False, False]]) if cycle else mask


def trend_basis(x: np.ndarray, tau: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """g(x) = τ(1 − e^{−x/τ}) and its derivative in log τ, h = g − x·e^{−x/τ}."""
    e = np.exp(-x / tau)
    g = tau * (1.0 - e)
    return g, g - x * e


def cycle_basis(x: np.ndarray, period: float, harmonics: int = HARMONICS) -> np.ndarray:
    """[cos ωx, sin ωx, cos 2ωx, sin 2ωx, …] with ω = 2π/period: (…, 2·harmonics)."""
    w = 2.0 * math.pi / period * np.repeat(np.arange(1, harmonics + 1), 2)
    phase = x[..., None] * w
    out = np.cos(phase)
    out[..., 1::2] = np.sin(phase[..., 1::2])
    return out


def cycle_order(harmonics: int = HARMONICS) -> np.ndarray:
    """H − 1 of every column of :func:`cycle_basis`: the exponent of the decay r."""
    return np.repeat(np.arange(harmonics, dtype=float), 2)


def series_terms(half_range: np.ndarray, ell: np.ndarray, c1: np.ndarray,
                 noise: np.ndarray) -> np.ndarray:
    """Terms of the RBF's series each GP needs (0: too many, so K is factored whole).

    About the centre of its inputs, c₁·exp(−(u − u')²/2ℓ²) = Σₙ c₁·φₙ(u)·φₙ(u') with
    φₙ(u) = exp(−u²/2ℓ²)·(u/ℓ)ⁿ/√n!. With a = (half range/ℓ)², the terms left out after
    n are at most c₁·aⁿ/n!·eᵃ in any entry of K; n is the least that puts this below
    SERIES_TOL of the noise variance, so K differs from the dense one by less than its
    rounding does to the factor at this conditioning.
    """
    a = np.maximum((half_range / ell) ** 2, 1e-300)
    n = np.arange(1, SERIES_TERMS + 1)
    log_tail = (n[None, :] * np.log(a)[:, None] - _LOG_FACTORIAL[None, 1:]
                + a[:, None] + np.log(c1)[:, None])
    enough = log_tail <= np.log(SERIES_TOL * noise)[:, None]
    terms = np.argmax(enough, axis=1) + 1
    # in steps of SERIES_STEP: fewer lengths, so fewer groups in a batch (each a few calls)
    terms = np.minimum(-(-terms // SERIES_STEP) * SERIES_STEP, SERIES_TERMS)
    return np.where(enough.any(axis=1), terms, 0)


def rbf_series(u: np.ndarray, ell: np.ndarray, terms: int) -> np.ndarray:
    """φ₀ … φ_{terms−1} of the RBF's series at centred inputs u (q, k): (q, k, terms)."""
    out = np.empty((*u.shape, terms))
    z = u / ell[:, None]
    out[..., 0] = np.exp(-0.5 * z ** 2)
    for j in range(1, terms):
        out[..., j] = out[..., j - 1] * z / math.sqrt(j)
    return out


def _cholesky(K: np.ndarray, rebuild: Callable[[int], np.ndarray]) -> np.ndarray:
    """Every matrix's lower Cholesky factor, in place, one LAPACK call each.

    At k = 100 a loop of ``potrf`` beats numpy's batched routine. One that rounding leaves
    indefinite is rebuilt (``rebuild(b)`` gives K[b] again) and factored with a small jitter.
    """
    n = K.shape[-1]
    for b in range(K.shape[0]):
        # K[b] in C order is Kᵀ = K in Fortran order: its upper factor U is L in C order
        _, info = lapack.dpotrf(K[b].T, lower=0, overwrite_a=1, clean=1)
        if info != 0:
            again = rebuild(b)
            K[b] = again + 1e-6 * np.trace(again) / n * np.eye(n)
            lapack.dpotrf(K[b].T, lower=0, overwrite_a=1, clean=1)
    return K


def _cho_solve(L: np.ndarray, y: np.ndarray) -> np.ndarray:
    """K⁻¹y for every GP from K's Cholesky factors."""
    out = np.empty_like(y)
    for b in range(L.shape[0]):
        out[b], _ = lapack.dpotrs(L[b], y[b], lower=1)
    return out


def _forward(L: np.ndarray, ks: np.ndarray) -> np.ndarray:
    """L⁻¹k*ᵀ for every GP, from cross-covariances ks (q, m, k): (q, k, m).

    One BLAS triangular solve each, on the transposed views, so nothing is copied.
    """
    out = np.empty((ks.shape[0], ks.shape[2], ks.shape[1]))
    for b in range(L.shape[0]):
        # ks[b] (m, k) in C order is k*ᵀ (k, m) in Fortran order; L[b]ᵀ is upper there
        out[b] = blas.dtrsm(1.0, L[b].T, ks[b].T, lower=0, trans_a=1)
    return out


def _dense_factor(V: np.ndarray, s: np.ndarray, k_rbf: np.ndarray,
                  noise: np.ndarray) -> np.ndarray:
    """K = V·diag(s)·Vᵀ + K_rbf + σₙ²I assembled whole, and its Cholesky factor L."""
    Vs, Vt = V * s[:, None, :], np.ascontiguousarray(np.transpose(V, (0, 2, 1)))
    K = Vs @ Vt
    K += k_rbf
    np.einsum("bii->bi", K)[...] += noise[:, None]
    n = K.shape[-1]
    return _cholesky(K, lambda b: Vs[b] @ Vt[b] + k_rbf[b] + noise[b] * np.eye(n))


def _dense_solve(V: np.ndarray, s: np.ndarray, k_rbf: np.ndarray, noise: np.ndarray,
                 y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """log|K|, K⁻¹y and K⁻¹ from K's Cholesky factor L.

    K⁻¹ = L⁻ᵀL⁻¹, through LAPACK's triangular inverse in place (faster than ``potri``, whose
    triangular product is slower than a plain one at this size, and than numpy's batched inverse,
    which factors K again).
    """
    L = _dense_factor(V, s, k_rbf, noise)
    alpha = _cho_solve(L, y)
    logdet = 2.0 * np.log(np.einsum("bii->bi", L)).sum(axis=1)
    for b in range(L.shape[0]):
        lapack.dtrtri(L[b].T, lower=0, overwrite_c=1)  # Lᵀ is upper in that view
    return logdet, alpha, np.transpose(L, (0, 2, 1)) @ L


def _woodbury_solve(W: np.ndarray, noise: np.ndarray,
                    y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """log|K|, K⁻¹y and K⁻¹ for K = σₙ²I + W·Wᵀ (W: q, k, m), through a small matrix.

    With S = W/σₙ and the small C = I + SᵀS, K⁻¹ = (I − S·C⁻¹·Sᵀ)/σₙ² and log|K| = k·log σₙ² +
    log|C|. One (k × m)(m × k) product is all the k×k work.
    """
    n = W.shape[1]
    S = W / np.sqrt(noise)[:, None, None]
    St = np.ascontiguousarray(np.transpose(S, (0, 2, 1)))
    C = St @ S
    np.einsum("bii->bi", C)[...] += 1.0
    Lc = np.linalg.cholesky(C)
    Lci = np.linalg.inv(Lc)
    P = S @ (np.transpose(Lci, (0, 2, 1)) @ Lci * (-1.0 / noise)[:, None, None])
    inv = P @ St  # −S·C⁻¹·Sᵀ/σₙ²
    np.einsum("bii->bi", inv)[...] += (1.0 / noise)[:, None]
    alpha = y / noise[:, None] + (P @ (St @ y[:, :, None]))[:, :, 0]
    logdet = n * np.log(noise) + 2.0 * np.log(np.einsum("bii->bi", Lc)).sum(axis=1)
    return logdet, alpha, inv


def _rows_of(rows: np.ndarray, q: int) -> Callable[[np.ndarray], np.ndarray]:
    """Take ``rows`` of a batch's arrays: without a copy when they are all q of them."""
    return (lambda a: a) if rows.size == q else (lambda a: a[rows])


def _subset(state: dict, index: np.ndarray) -> dict:
    """A fit state's rows ``index``."""
    return {key: value[index] for key, value in state.items()}


def _psd_factor(cov: np.ndarray) -> np.ndarray:
    """A square root of every posterior covariance.

    Cholesky with a jitter scaled to the diagonal, and for the rare one rounding leaves indefinite
    (a long extrapolation of a near-noiseless fit), the eigen-decomposition with its negative
    roundings set to zero.
    """
    m = cov.shape[-1]
    scale = np.maximum(np.einsum("bii->b", cov) / m, 1e-12)
    jittered = cov + (1e-9 * scale)[:, None, None] * np.eye(m)[None]
    try:
        return np.linalg.cholesky(jittered)
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(jittered)
        return v * np.sqrt(np.clip(w, 0.0, None))[:, None, :]


class GPBatch:
    """q independent GPs on (q, k) inputs and outputs; fit, then predict or sample.

    Shaped as scikit-learn's estimators: the hyperparameters of the search (``period``,
    ``harmonics``, the ``start`` θ, ``iterations``, ``tol``) in the constructor,
    ``fit(x, y)`` returning the estimator, the fitted θ as ``theta_`` and the training
    inputs as ``x_train_``. ``iterations=0`` fits nothing: θ stays at ``start`` (the
    likelihood and its derivatives can then be read there).

    ``period`` (in the scaled input) adds the duty-cycle term
    c₃·Σₕ r^{h−1}·cos(hω(x − x')), h = 1…4: a periodic covariance as a finite Fourier
    series with geometrically falling weights. The run-to-failure profile heats the
    housing for 30 s and lets it rest for 15 s, so between the trend and the data there is
    a staircase with a known period; without it a trajectory crosses the threshold up to
    half a cooldown early or late, which is the whole α band near the end. As a series it
    is of rank 2·4 and its derivatives cost no more than the trend's.
    """

    def __init__(self, period: float | None = None, harmonics: int = HARMONICS, *,
                 start: np.ndarray | None = None, iterations: int = 30,
                 tol: float = 1e-5) -> None:
        self.period = period
        self.harmonics = harmonics
        self.start = start  # θ to start from (one row for all, or one per GP); None: initial
        self.iterations = iterations
        self.tol = tol
        self._state: dict | None = None
        self._fact: tuple | None = None  # θ, K's factor, K⁻¹y: see :meth:`_factor`

    @property
    def cycle(self) -> bool:
        """Whether the covariance carries the duty-cycle series."""
        return self.period is not None

    def _set_data(self, x: np.ndarray, y: np.ndarray) -> None:
        """The training series, standardised per GP, and what the covariance reuses of them."""
        self.x_train_ = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        self._y_mean = y.mean(axis=1, keepdims=True)
        self._y_std = y.std(axis=1, keepdims=True) + 1e-12
        self._y = (y - self._y_mean) / self._y_std
        self._d2 = (self.x_train_[:, :, None] - self.x_train_[:, None, :]) ** 2
        lo, hi = self.x_train_.min(axis=1), self.x_train_.max(axis=1)
        self._centre, self._half_range = 0.5 * (lo + hi), 0.5 * (hi - lo)  # of the series
        self._F = (cycle_basis(self.x_train_, self.period, self.harmonics)
                   if self.period is not None else None)
        self._order = cycle_order(self.harmonics)
        self._bounds = bounds(self.cycle)
        self._state, self._fact = None, None

    # -- the marginal likelihood ----------------------------------------------------------

    def _weights(self, theta: np.ndarray) -> np.ndarray:
        """Per GP, the duty-cycle series' weights c₃·r^{h−1}: (q, 2·harmonics)."""
        c3, r = np.exp(theta[:, 5]), np.exp(theta[:, 6])
        return c3[:, None] * r[:, None] ** self._order[None, :]

    def _evaluate(self, theta: np.ndarray) -> dict:
        """K's parts, K⁻¹ and every GP's negative log marginal likelihood at theta.

        K⁻¹ comes from K's Cholesky factor where the RBF is short, and by Woodbury's
        identity where it is long enough to be a short series (:func:`series_terms`):
        there K = σₙ²I + W·Wᵀ with W of a few tens of columns, and K⁻¹, its determinant
        and K⁻¹y cost a product of W with itself instead of a factor, a triangular
        inverse and a k×k product. The housing's GPs are mostly of that kind: its trend
        and duty cycle carry the fit, and the RBF's length-scale goes to its upper bound.
        """
        c1, ell, c2, noise, tau = np.exp(theta[:, :5]).T
        # in place where it can be: every pass over the (q, k, k) arrays is memory-bound
        k_rbf = self._d2 * (-0.5 / ell ** 2)[:, None, None]
        np.exp(k_rbf, out=k_rbf)
        k_rbf *= c1[:, None, None]
        g, h = trend_basis(self.x_train_, tau[:, None])
        state = {"theta": theta, "k_rbf": k_rbf, "g": g, "h": h}
        # the low-rank terms: c₂(1 + g gᵀ) + F·diag(w)·Fᵀ = V·diag(s)·Vᵀ
        V = np.stack([np.ones_like(g), g], axis=2)
        s = np.repeat(c2[:, None], 2, axis=1)
        if self.cycle:
            w = self._weights(theta)
            V = np.concatenate([V, self._F], axis=2)
            s = np.concatenate([s, w], axis=1)
            state["w"] = w
        state["V"], state["s"] = V, s
        q, n = self._y.shape
        terms = series_terms(self._half_range, ell, c1, noise)
        solved = []
        # a group per series length, so that a GP's arithmetic is the same in any batch
        for count in np.unique(terms):
            rows = np.flatnonzero(terms == count)
            pick = _rows_of(rows, q)
            if count == 0:
                part = _dense_solve(pick(V), pick(s), pick(k_rbf), pick(noise), pick(self._y))
            else:
                series = rbf_series(pick(self.x_train_) - pick(self._centre)[:, None], pick(ell),
                                    int(count))
                W = np.concatenate([pick(V) * np.sqrt(pick(s))[:, None, :],
                                    series * np.sqrt(pick(c1))[:, None, None]], axis=2)
                part = _woodbury_solve(W, pick(noise), pick(self._y))
            solved.append((rows, part))
        if len(solved) == 1:  # the usual case: no copy into a batch of the two kinds
            logdet, alpha, inv = solved[0][1]
        else:
            logdet, alpha, inv = np.empty(q), np.empty((q, n)), np.empty((q, n, n))
            for rows, part in solved:
                logdet[rows], alpha[rows], inv[rows] = part
        state["nll"] = 0.5 * np.einsum("bi,bi->b", self._y, alpha) + (
            0.5 * logdet + 0.5 * n * math.log(2 * math.pi))
        state["alpha"], state["inv"] = alpha, inv
        return state

    def _state_at(self, theta: np.ndarray) -> dict:
        if self._state is None or not np.array_equal(self._state["theta"], theta):
            self._state = self._evaluate(theta)
        return self._state

    def nll(self, theta: np.ndarray | None = None) -> np.ndarray:
        """Negative log marginal likelihood of every GP (standardised outputs)."""
        return self._state_at(self.theta_ if theta is None else theta)["nll"]

    def log_marginal_likelihood(self) -> np.ndarray:
        """Per GP, in sklearn's convention (``normalize_y``: of the standardised outputs)."""
        return -self.nll()

    def _basis(self, state: dict) -> tuple[np.ndarray, dict]:
        """One basis B for every low-rank derivative of K, and each one's weights in it.

        B = [1, g, h, ∂h/∂log τ, the cycle's sines and cosines], and every low-rank ∂K
        (and the two low-rank second derivatives) is B·M·Bᵀ with a small M: so one
        product K⁻¹B serves them all, and their traces are sums over (nb × nb) blocks.
        Keys are the hyperparameter's index, "tau2" and "r2" the second derivatives.
        """
        g, h = state["g"], state["h"]
        tau = np.exp(state["theta"][:, 4])[:, None]
        h2 = h - self.x_train_ ** 2 * (1.0 - g / tau) / tau  # ∂h/∂log τ
        columns = [np.ones_like(g), g, h, h2]
        B = np.stack(columns, axis=2)
        if self.cycle:
            B = np.concatenate([B, self._F], axis=2)
        q, nb = g.shape[0], B.shape[2]
        c2 = np.exp(state["theta"][:, 2])

        def weights(entries: dict[tuple[int, int], np.ndarray]) -> np.ndarray:
            M = np.zeros((q, nb, nb))
            for (i, j), value in entries.items():
                M[:, i, j] = value
            return M

        M = {2: weights({(0, 0): c2, (1, 1): c2}),  # c₂(1·1ᵀ + g gᵀ)
             4: weights({(2, 1): c2, (1, 2): c2}),  # c₂(h gᵀ + g hᵀ)
             "tau2": weights({(3, 1): c2, (1, 3): c2, (2, 2): 2.0 * c2})}
        if self.cycle:
            w = state["w"]
            cyc = np.arange(4, nb)
            for key, scale in ((5, 1.0), (6, self._order), ("r2", self._order ** 2)):
                Mk = np.zeros((q, nb, nb))
                Mk[:, cyc, cyc] = w * scale
                M[key] = Mk
        return B, M

    def _atom_weights(self, n_par: int, low: list[int], noise: np.ndarray) -> np.ndarray:
        """C: each A_i as a combination of the atoms, per GP.

        The atoms are I, N, E and the low-rank ones (in ``low``'s order after the first three): (q,
        n_par, 3 + len(low)).
        """
        q = noise.size
        C = np.zeros((q, n_par, 3 + len(low)))
        col = {i: a for a, i in enumerate(low, start=3)}
        C[:, 0, 0] = 1.0  # c₁: I − σₙ²N − (trend scale) − (cycle scale)
        C[:, 0, 1] = -noise
        C[:, 0, col[2]] = -1.0
        if self.cycle:
            C[:, 0, col[5]] = -1.0
        C[:, 1, 2] = 1.0  # ℓ
        C[:, 3, 1] = noise  # σₙ²
        for i in low:
            C[:, i, col[i]] = 1.0
        return C

    def _derivatives(self, state: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gradient, Fisher information and Hessian of the nll in the log hyperparameters.

        With A_i = K⁻¹∂K_i, the gradient is ½(tr A_i − αᵀ∂K_iα) and the Fisher
        information ½tr(A_iA_j). Every A_i is a combination of "atoms": I, N = K⁻¹,
        E = N·∂K_ℓ, and one of low rank N·B·M_i·Bᵀ for each of the trend's and duty
        cycle's hyperparameters (:meth:`_basis`); the RBF scale's is I − σₙ²N − (the
        trend's and cycle's scale atoms) because the terms sum to K. The Fisher matrix is
        C·T·Cᵀ with T the traces of atom products. Only E costs a full k×k product; the
        low-rank atoms' traces all come from three (nb × nb) Gram blocks, BᵀNB, BᵀN²B and
        BᵀNDNB. The observed Hessian adds bᵢᵀK⁻¹bⱼ (bᵢ = ∂K_iα) and the second
        derivatives, most of which repeat a first one.
        """
        theta, k_rbf, alpha = state["theta"], state["k_rbf"], state["alpha"]
        inv = state["inv"]
        q, k = alpha.shape
        n_par = theta.shape[1]
        _, ell, _, noise, _ = np.exp(theta[:, :5]).T
        r2 = self._d2 * (1.0 / ell ** 2)[:, None, None]  # (x − x')²/ℓ², reused below
        d_ell = k_rbf * r2
        B, M = self._basis(state)
        low = [i for i in (2, 4, 5, 6) if i in M]
        NB = inv @ B
        NBt = np.transpose(NB, (0, 2, 1))
        G0 = np.transpose(B, (0, 2, 1)) @ NB  # BᵀNB
        G1 = NBt @ NB  # BᵀN²B
        beta = np.einsum("bkc,bk->bc", B, alpha)  # Bᵀα

        def flat(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # Σ a∘b, as a batched dot
            return (a.reshape(q, 1, -1) @ b.reshape(q, -1, 1))[:, 0, 0]

        def trace(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # tr(a·b)
            return np.einsum("bij,bji->b", a, b)

        def second(Mx: np.ndarray) -> np.ndarray:  # ½tr(N·BMBᵀ) − ½αᵀBMBᵀα
            return 0.5 * (trace(G0, Mx) - np.einsum("bi,bij,bj->b", beta, Mx, beta))

        atoms: list[int | None] = [None, None, None, *low]  # I, N, E, then the low-rank ones
        n_at = len(atoms)
        T = np.zeros((q, n_at, n_at))
        T[:, 0, 0] = k
        T[:, 0, 1] = np.einsum("bii->b", inv)
        T[:, 0, 2] = flat(inv, d_ell)  # tr E = ΣN∘∂K_ℓ (N, ∂K_ℓ symmetric)
        T[:, 1, 1] = flat(inv, inv)
        GM = {i: G0 @ M[i] for i in low}
        for a, i in enumerate(low, start=3):
            T[:, 0, a] = trace(G0, M[i])
            T[:, 1, a] = trace(G1, M[i])
            for c, j in enumerate(low, start=3):
                if c >= a:
                    T[:, a, c] = trace(GM[i], GM[j])
        C = self._atom_weights(n_par, low, noise)
        traces = np.einsum("bia,ba->bi", C, T[:, 0, :])  # tr(A_i) = tr(I·A_i)
        b = np.empty((q, k, n_par))  # bᵢ = ∂K_i·α, and αᵀ∂K_iα = αᵀbᵢ
        b[:, :, 0] = (k_rbf @ alpha[:, :, None])[:, :, 0]
        b[:, :, 1] = (d_ell @ alpha[:, :, None])[:, :, 0]
        b[:, :, 3] = noise[:, None] * alpha
        for i in low:
            b[:, :, i] = (B @ (M[i] @ beta[:, :, None]))[:, :, 0]
        quads = np.einsum("bki,bk->bi", b, alpha)
        grad = 0.5 * (traces - quads)
        # The length-scale's curvature is the one full k×k product of the step (E), and
        # the fit drops it where ℓ is held on its bound (:meth:`held`): there the step
        # leaves ℓ where it is. That is most GPs most of the time, as the housing is a
        # trend with steps and the RBF fades (c₁ on its lower bound, ℓ on its upper).
        s_ell = np.zeros(q)
        curved = np.flatnonzero(~self.held(theta, grad)[:, 1])
        if curved.size:
            pick = _rows_of(curved, q)
            inv_c, d_c, alpha_c, NB_c = pick(inv), pick(d_ell), pick(alpha), pick(NB)
            E = inv_c @ d_c
            G2 = np.transpose(NB_c, (0, 2, 1)) @ (d_c @ NB_c)  # BᵀN·∂K_ℓ·NB
            n_c = curved.size
            T[curved, 1, 2] = (E.reshape(n_c, 1, -1) @ inv_c.reshape(n_c, -1, 1))[:, 0, 0]
            T[curved, 2, 2] = trace(E, E)
            for a, i in enumerate(low, start=3):
                T[curved, 2, a] = trace(G2, pick(M[i]))
            # ∂²K/∂(log ℓ)² = ∂K_ℓ·((x − x')²/ℓ² − 2): its −2·∂K_ℓ part gives −2 × the
            # ℓ gradient, so only W = ∂K_ℓ·(x − x')²/ℓ² needs a pass of its own
            W = pick(r2)
            W *= d_c
            s_ell[curved] = 0.5 * (
                (inv_c.reshape(n_c, 1, -1) @ W.reshape(n_c, -1, 1))[:, 0, 0]
                - (alpha_c[:, None, :] @ W @ alpha_c[:, :, None])[:, 0, 0]) - (
                2.0 * grad[curved, 1])
        iu = np.triu_indices(n_at, 1)
        T[:, iu[1], iu[0]] = T[:, iu[0], iu[1]]
        fisher = 0.5 * np.einsum("bia,bac,bjc->bij", C, T, C)
        hessian = np.transpose(b, (0, 2, 1)) @ (inv @ b) - fisher
        repeats = {(0, 0): 0, (0, 1): 1, (2, 2): 2, (2, 4): 4, (3, 3): 3}
        news = {(1, 1): s_ell, (4, 4): second(M["tau2"])}
        if self.cycle:
            repeats.update({(5, 5): 5, (5, 6): 6})
            news[(6, 6)] = second(M["r2"])
        for (i, j), src in repeats.items():
            news[(i, j)] = grad[:, src]
        for (i, j), value in news.items():
            hessian[:, i, j] += value
            if i != j:
                hessian[:, j, i] += value
        return grad, fisher, hessian

    def held(self, theta: np.ndarray, grad: np.ndarray) -> np.ndarray:
        """Which hyperparameters sit on a bound that the gradient pushes further out.

        The projected step holds them there and is solved for the others.
        """
        lo, hi = self._bounds[:, 0], self._bounds[:, 1]
        return ((theta <= lo + 1e-9) & (grad > 0)) | ((theta >= hi - 1e-9) & (grad < 0))

    def _rows(self, rows: np.ndarray) -> GPBatch:
        """The GPs ``rows`` as a batch of their own (the ones still converging)."""
        part = object.__new__(GPBatch)
        part.__dict__.update(self.__dict__)
        part.x_train_, part._y, part._d2 = self.x_train_[rows], self._y[rows], self._d2[rows]
        part._centre, part._half_range = self._centre[rows], self._half_range[rows]
        part._F = self._F[rows] if self._F is not None else None
        part._state, part._fact = None, None
        return part

    def fit(self, x: np.ndarray, y: np.ndarray) -> GPBatch:
        """Fit q GPs on (q, k) inputs ``x`` and outputs ``y``.

        Every GP's marginal likelihood is maximised by damped Newton / Fisher scoring. The fitted θ
        is ``theta_`` (q, n).

        The steps work on a compact batch of the GPs still converging: a GP that has
        converged is written back into the whole batch's state at once, and the compact
        batch is cut down to the live GPs only when a quarter of it is done. Copying the
        k×k arrays of the live GPs at every step cost more than carrying a few finished
        ones (whose step is zero) until the next cut; a step where every live GP improves
        takes the trial's state whole, without a copy.
        """
        self._set_data(x, y)
        iterations, tol = self.iterations, self.tol
        q = self.x_train_.shape[0]
        start = initial(self.cycle) if self.start is None else np.asarray(self.start, float)
        theta = np.tile(start, (q, 1)) if start.ndim == 1 else start.copy()
        lo, hi = self._bounds[:, 0], self._bounds[:, 1]
        theta = np.clip(theta, lo, hi)
        damping = np.full(q, 1e-3)
        state = self._evaluate(theta)  # the whole batch's; finished GPs are written here
        rows = np.arange(q)  # the GPs of the compact batch (`part`, `here`), by index
        live = np.ones(q, dtype=bool)  # which of them are still converging
        here, part = dict(state), self
        eye = np.eye(theta.shape[1])

        def finish(done: np.ndarray) -> np.ndarray | None:
            """Write converged GPs back; the rows kept if the compact batch was cut."""
            nonlocal here, part, rows, live
            done = done & live
            for key, value in here.items():
                state[key][rows[done]] = value[done]
            live = live & ~done
            if live.sum() >= 0.75 * live.size:
                return None
            keep = live
            here, part, rows = _subset(here, keep), part._rows(keep), rows[keep]
            live = np.ones(rows.size, dtype=bool)
            return keep

        for _ in range(iterations):
            if not live.any():
                break
            grad, fisher, hessian = part._derivatives(here)
            # projected: a hyperparameter on its bound that the gradient pushes further
            # out is held there, and the step is solved for the others
            held = self.held(here["theta"], grad)
            free = ~held
            both = free[:, :, None] & free[:, None, :]
            # Newton on the observed Hessian where it is positive definite (it converges
            # in two or three steps from a warm start); Fisher scoring, always positive,
            # where it is not. A Hessian shifted until positive (modified Newton) reaches
            # every GP's own optimum in fewer steps, but then the GPs fitted on the first
            # minutes after onset scatter and the early predictions leave the α cone;
            # Fisher steps keep a GP far from an optimum near the warm start, the last
            # update's consensus.
            hessian = np.where(both, hessian, 0.0) + held[:, :, None] * eye
            fisher = np.where(both, fisher, 0.0) + held[:, :, None] * eye
            convex = np.linalg.eigvalsh(hessian)[:, 0] > 0.0
            curvature = np.where(convex[:, None, None], hessian, fisher)
            grad = np.where(free, grad, 0.0)
            mu = damping[rows]
            step = -np.linalg.solve(curvature + mu[:, None, None] * eye,
                                    grad[:, :, None])[:, :, 0]
            # a Newton step that promises less than tol (its decrement −½gᵀs) would be
            # the last one: the GP has converged, and needs no trial
            settled = convex & (-0.5 * np.einsum("bi,bi->b", grad, step) < tol)
            settled |= np.abs(grad).max(axis=1) < tol
            if settled.any():
                keep = finish(settled)
                if not live.any():
                    break
                if keep is not None:
                    step, mu = step[keep], mu[keep]
            step[~live] = 0.0  # a converged GP still in the batch stays where it is
            trial = np.clip(here["theta"] + step, lo, hi)
            candidate = part._evaluate(trial)
            better = live & (candidate["nll"] < here["nll"])
            gain = here["nll"] - candidate["nll"]
            if (better | ~live).all():
                here = candidate  # a converged GP's trial is its own state again
            else:
                for key, value in candidate.items():
                    here[key][better] = value[better]
            damping[rows[live]] = np.where(better, mu / 3.0, mu * 10.0)[live]
            converged = (better & (gain < tol)) | (damping[rows] > 1e6)
            if converged.any():
                finish(converged)
        if live.any():
            finish(live)
        self._state = state
        self.theta_ = state["theta"]
        return self

    # -- prediction -----------------------------------------------------------------------

    def _covariance(self, xa: np.ndarray, xb: np.ndarray, theta: np.ndarray,
                    fb: np.ndarray | None = None) -> np.ndarray:
        """Prior covariance between inputs xa (q or 1, m) and xb (q, n): (q, m, n).

        ``fb`` is xb's cycle basis when it is known already (the data's, ``self._F``).
        """
        c1, ell, c2, _, tau = np.exp(theta[:, :5]).T
        out = (xa[:, :, None] - xb[:, None, :]) ** 2
        out *= (-0.5 / ell ** 2)[:, None, None]
        np.exp(out, out=out)
        out *= c1[:, None, None]
        ga, _ = trend_basis(xa, tau[:, None])
        gb, _ = trend_basis(xb, tau[:, None])
        out += c2[:, None, None] * (1.0 + ga[:, :, None] * gb[:, None, :])
        if self.period is not None:
            w = self._weights(theta)[:, None, :]
            fa = cycle_basis(xa, self.period, self.harmonics)  # one row serves every GP
            fb = cycle_basis(xb, self.period, self.harmonics) if fb is None else fb
            out += (fa * w) @ np.transpose(fb, (0, 2, 1))
        return out

    def _prior_variance(self, xs: np.ndarray, theta: np.ndarray) -> np.ndarray:
        c1, _, c2, _, tau = np.exp(theta[:, :5]).T
        gs, _ = trend_basis(xs[None, :], tau[:, None])
        out = c1[:, None] + c2[:, None] * (1.0 + gs ** 2)
        if self.cycle:
            out = out + self._weights(theta)[:, ::2].sum(axis=1)[:, None]  # cos² + sin² = 1
        return out

    def _factor(self) -> tuple[np.ndarray, np.ndarray]:
        """K's Cholesky factor and K⁻¹y at the fitted θ, for prediction (once per fit).

        The predictive variance is the prior less ‖L⁻¹k*‖², which keeps its digits;
        as the prior less k*ᵀK⁻¹k* (the fit's K⁻¹, by Woodbury's identity or not) it
        loses what K's conditioning takes, 10⁻⁵ of the standard deviation on a long
        extrapolation.
        """
        if self._fact is None or not np.array_equal(self._fact[0], self.theta_):
            state = self._state_at(self.theta_)
            L = _dense_factor(state["V"], state["s"], state["k_rbf"],
                              np.exp(self.theta_[:, 3]))
            self._fact = (self.theta_.copy(), L, _cho_solve(L, self._y))
        return self._fact[1], self._fact[2]

    def _cross(self, xs: np.ndarray) -> np.ndarray:
        return self._covariance(xs[None, :], self.x_train_, self.theta_, self._F)

    def predict(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predictive mean and standard deviation of the latent function at ``xs``, (q, m)."""
        L, alpha = self._factor()
        ks = self._cross(xs)
        mean = np.einsum("bmi,bi->bm", ks, alpha)
        v = _forward(L, ks)  # L⁻¹k*: (q, k, m)
        var = self._prior_variance(xs, self.theta_) - np.einsum("bim,bim->bm", v, v)
        std = np.sqrt(np.maximum(var, 1e-12))
        return mean * self._y_std + self._y_mean, std * self._y_std

    def sample(self, xs: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` posterior trajectories of every GP at ``xs``: (q, n, m)."""
        L, alpha = self._factor()
        ks = self._cross(xs)
        mean = np.einsum("bmi,bi->bm", ks, alpha)
        grid = np.broadcast_to(xs, (self.x_train_.shape[0], xs.size))
        v = _forward(L, ks)  # L⁻¹k*: (q, k, m)
        cov = self._covariance(grid, grid, self.theta_) - np.transpose(v, (0, 2, 1)) @ v
        m = xs.size
        L = _psd_factor(0.5 * (cov + np.transpose(cov, (0, 2, 1))))
        z = rng.standard_normal((self.x_train_.shape[0], m, n))
        draws = mean[:, :, None] + L @ z  # (q, m, n)
        return np.transpose(draws, (0, 2, 1)) * self._y_std[:, :, None] + self._y_mean[:, :, None]
