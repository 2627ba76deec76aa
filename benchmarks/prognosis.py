"""One prognosis update against a loop of scikit-learn fits on the same data and kernel.

q = 50 subsets of k = 100 points from a synthetic jammed housing under the run-to-failure
duty cycle; both sides fit the same covariance (C·RBF + C·SaturatingTrend + White, and
+ C·DutyCycle as the run-to-failure runs use it; normalize_y;
reasoning.prognosis.reference) by marginal likelihood.

Reported: the time of one GPBatch update (cold, and warm-started as the online prognoser
runs), the sklearn loop's time, the ratio, and the agreement: the share of GPs on which
both find the same optimum of the log marginal likelihood, and the largest difference of
predictive means there, over the data and 50 % beyond; and a whole prediction of the
prognoser (fit, band, sampled crossings). One core (BLAS 1 thread). Prints a table and,
last, one JSON line.
"""

from __future__ import annotations

import json
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

PERIOD = 45.0  # s: the run-to-failure duty cycle, 30 s of motion and 15 s of cooldown


def housing(seed: int = 0, duration: float = 600.0) -> tuple[np.ndarray, np.ndarray]:
    """A jammed housing heating from 40 °C, sampled 5 times a second.

    First-order heating (τ = 1000 s) while it moves, none in cooldown, thermocouple noise 0.1 °C.
    """
    rng = np.random.default_rng(seed)
    dt = 0.2
    t = np.arange(0.0, duration, dt)
    moving = (t % PERIOD) < 30.0
    y = np.empty(t.size)
    temp = 40.0
    for i, m in enumerate(moving):
        y[i] = temp
        temp += dt * ((0.2 if m else 0.0) - (temp - 25.0) / 1000.0)
    return t, y + rng.normal(0, 0.1, t.size)


def data(seed: int = 0, q: int = 50, k: int = 100):
    """``q`` subsets of ``k`` points of the housing curve, inputs scaled to [0, 1]."""
    t, y = housing()
    rng = np.random.default_rng(seed)
    idx = np.sort(np.array([rng.choice(t.size, k, replace=False) for _ in range(q)]), axis=1)
    return (t[idx] - t[0]) / (t[-1] - t[0]), y[idx]


def measure(period: float | None) -> dict:
    """GPBatch's cold and warm updates against the sklearn loop.

    One cold update (converged: up to 30 Newton steps) and one warm update as the prognoser runs it
    (at most 6 steps from the last optimum), with or without the duty-cycle term (``period`` in the
    scaled input).
    """
    from sklearn.gaussian_process import GaussianProcessRegressor

    from reasoning.prognosis.gp import GPBatch
    from reasoning.prognosis.reference import reference_kernel

    x, y = data()
    xs = np.linspace(0.0, 1.5, 60)
    t0 = time.perf_counter()
    start = GPBatch(period=period, iterations=40).fit(x[:1], y[:1]).theta_[0]
    batch = GPBatch(period=period, start=start, iterations=30, tol=1e-4).fit(x, y)
    mean, _ = batch.predict(xs)
    cold = time.perf_counter() - t0
    x2, y2 = data(seed=1)  # the next update: new subsets, warm start from the last optimum
    warm_start = np.median(batch.theta_, axis=0)
    times = []
    for _ in range(5):  # the median of five: one update is short enough for noise to show
        t0 = time.perf_counter()
        # as the prognoser runs it: at most 6 steps
        nxt = GPBatch(period=period, start=warm_start, iterations=6, tol=1e-3).fit(x2, y2)
        nxt.predict(xs)
        times.append(time.perf_counter() - t0)
    warm = float(np.median(times))
    full = GPBatch(period=period, start=warm_start, iterations=100, tol=1e-9).fit(x2, y2)
    warm_gap = full.log_marginal_likelihood() - nxt.log_marginal_likelihood()
    kernel = reference_kernel(period)
    t0 = time.perf_counter()
    lml, means = [], []
    for b in range(x.shape[0]):
        gp = GaussianProcessRegressor(kernel, normalize_y=True).fit(x[b][:, None], y[b])
        lml.append(gp.log_marginal_likelihood_value_)
        means.append(gp.predict(xs[:, None]))
    loop = time.perf_counter() - t0
    # > 0: ours found the better optimum. The likelihood has local optima (an RBF that
    # vanishes, or one that takes the wiggles), and each side is one local search, so
    # they agree when nearly every GP lands on the same optimum and the rest split.
    gap = batch.log_marginal_likelihood() - np.array(lml)
    mean_gap = np.max(np.abs(mean - np.array(means)), axis=1)  # °C, per GP
    same = np.abs(gap) < 0.05
    return {
        "gpbatch_cold_update_ms": round(cold * 1e3, 1),
        "gpbatch_warm_update_ms": round(warm * 1e3, 1),
        "sklearn_loop_ms": round(loop * 1e3, 1),
        "ratio_cold": round(loop / cold, 2),
        "ratio_warm": round(loop / warm, 2),
        # how far the 6-step warm update is from its own converged optimum
        "warm_converged_share": round(float(np.mean(warm_gap < 0.05)), 3),
        "warm_gap_max": round(float(warm_gap.max()), 3),
        "same_optimum_share": round(float(same.mean()), 3),
        "ours_better": int(np.sum(gap >= 0.05)),
        "sklearn_better": int(np.sum(gap <= -0.05)),
        "lml_diff_median": round(float(np.median(gap)), 4),
        "mean_diff_max_same_optimum_degC": round(float(mean_gap[same].max()), 3),
        # agreement: ≥ 90 % on the same optimum (|Δ log ML| < 0.05), with predictive means
        # there within 0.1 °C over the data and 50 % beyond
        "agree": bool(same.mean() >= 0.9 and mean_gap[same].max() < 0.1),
    }


def prognoser_update_ms() -> float:
    """A whole warm prediction of the prognoser, as the run-to-failure runs use it.

    Subsets, fit, the mean and band, and the sampled trajectories' crossings of 85 °C.
    """
    from reasoning.prognosis import GPPrognoser, PrognosisConfig

    t, y = housing(duration=900.0)
    p = GPPrognoser(PrognosisConfig(period=PERIOD))
    p.confirm_fault("jam")
    p.add(t, y)
    p.predict(570.0)
    t0 = time.perf_counter()
    p.predict(600.0)
    return round((time.perf_counter() - t0) * 1e3, 1)


def main() -> None:
    """GPBatch against the sklearn loop, with and without the duty cycle; print the figures."""
    figures: dict = {"q": 50, "k": 100}
    for name, period in (("trend", None), ("duty_cycle", PERIOD / 600.0)):
        for key, value in measure(period).items():
            figures[f"{name}.{key}"] = value
    figures["prognoser_update_ms"] = prognoser_update_ms()
    figures["agree"] = figures["trend.agree"] and figures["duty_cycle.agree"]
    for k, v in figures.items():
        print(f"{k:44s} {v}")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
