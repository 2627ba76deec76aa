"""The paper's Table 8 and Figs. 11–12 for one run to failure, from its predictions.

Per prediction: ``t_p``, its λ (the fraction of the span from the first prediction to the
true end of life), whether the RUL distribution is inside the α = 0.1 cone around the true
RUL (α-λ accuracy, β = 0.5), and the relative accuracy of the mean RUL. Per run: the true
EOL, the prognostic horizon on the ±α band, CRA and convergence, the share of predictions
inside the cone and whether RA ≥ 90 % holds from λ = 0.5 on.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reasoning.prognosis import (
    Prediction,
    PredictionSet,
    convergence,
    cumulative_relative_accuracy,
    prognostic_horizon,
    relative_accuracy,
)
from reasoning.prognosis.metrics import _mass_inside

ALPHA = 0.1
BETA = 0.5
#: The paper's Fig. 12 shows the predicted trajectories at these fractions of the life.
TRAJECTORY_LAMBDAS = (0.5, 0.7, 0.85)


def table8(predictions: list[Prediction], true_eol: float) -> dict:
    """The paper's Table 8 for ``predictions`` against the ``true_eol``."""
    preds = [p for p in predictions if p.t_p < true_eol]
    if not preds:
        return {"true_eol": true_eol, "rows": [], "note": "no prediction before the end of life"}
    ps = PredictionSet(np.array([p.t_p for p in preds]), [p.eol_samples for p in preds],
                       true_eol)
    rows = []
    for i, p in enumerate(preds):
        r = ps.true_rul(i)
        lam = (p.t_p - ps.t_p) / (true_eol - ps.t_p)
        inside = _mass_inside(ps.rul(i), (1 - ALPHA) * r, (1 + ALPHA) * r) >= BETA
        lo, hi = p.eol_bounds
        rows.append({"t_p": p.t_p, "lambda": lam, "alpha_lambda": bool(inside),
                     "ra": relative_accuracy(ps, i=i), "eol_mean": p.eol_mean,
                     "rul_mean": p.rul_mean, "true_rul": r,
                     "crossing_fraction": p.crossing_fraction,
                     "eol_lower": lo, "eol_upper": hi, "covered": bool(lo <= true_eol <= hi)})
    late = [row for row in rows if row["lambda"] >= 0.5]
    return {
        "true_eol": true_eol,
        "first_prediction": ps.t_p,
        "rows": rows,
        "prognostic_horizon": prognostic_horizon(ps, ALPHA, BETA),
        "alpha_lambda_share": float(np.mean([row["alpha_lambda"] for row in rows])),
        "ra_ge_90_from_half": bool(late) and all(row["ra"] >= 0.9 for row in late),
        "cra": cumulative_relative_accuracy(ps),
        # the same mean over the predictions that crossed (an uncrossed one's RA is −∞)
        "cra_crossed": float(np.mean([r["ra"] for r in rows if np.isfinite(r["ra"])]))
        if any(np.isfinite(r["ra"]) for r in rows) else float("nan"),
        "convergence": _convergence(preds, true_eol),
        "no_crossing": sum(1 for p in preds if not np.isfinite(p.eol_mean)),
        # how often the 90 % EOL interval held the actual failure, from λ = 0.5 on: an
        # honest band holds it about 90 % of the time
        "coverage_from_half": float(np.mean([row["covered"] for row in late]))
        if late else float("nan"),
    }


def _convergence(preds: list[Prediction], true_eol: float) -> float:
    """Convergence over the predictions that crossed the threshold.

    An infinite RUL has no finite error to converge.
    """
    finite = [p for p in preds if np.isfinite(p.eol_mean)]
    if len(finite) < 2:
        return float("nan")
    return convergence(PredictionSet(np.array([p.t_p for p in finite]),
                                     [p.finite for p in finite], true_eol))


def table_text(t: dict, title: str = "") -> str:
    """Table 8 as text."""
    lines = [title] if title else []
    lines.append(f"true EOL {t['true_eol'] / 60:.2f} min")
    if not t["rows"]:
        return "\n".join([*lines, t.get("note", "no predictions")])
    lines.append(f"{'t_p (min)':>9s} {'lambda':>6s} {'alpha-lambda':>12s} {'RA (%)':>7s} "
                 f"{'EOL (min)':>9s} {'RUL (min)':>9s}")
    for r in t["rows"]:
        if not np.isfinite(r["eol_mean"]):
            lines.append(f"{r['t_p'] / 60:9.2f} {r['lambda']:6.2f} {'outside':>12s} "
                         f"{'-':>7s}   no trajectory crossed within the horizon")
            continue
        lines.append(f"{r['t_p'] / 60:9.2f} {r['lambda']:6.2f} "
                     f"{'inside' if r['alpha_lambda'] else 'outside':>12s} {100 * r['ra']:7.1f} "
                     f"{r['eol_mean'] / 60:9.2f} {r['rul_mean'] / 60:9.2f}")
    lines.append(f"PH {_minutes(t['prognostic_horizon'])}; inside the α cone at "
                 f"{100 * t['alpha_lambda_share']:.0f} % of predictions; RA ≥ 90 % from λ 0.5: "
                 f"{'yes' if t['ra_ge_90_from_half'] else 'no'}; CRA {_percent(t['cra'])} "
                 f"({_percent(t['cra_crossed'])} over the "
                 f"{len(t['rows']) - t['no_crossing']} predictions that crossed); "
                 f"convergence {_minutes(t['convergence'])}; the 90 % band held the "
                 f"failure in {_percent(t['coverage_from_half'], 0)} of predictions from λ 0.5")
    return "\n".join(lines)


def _percent(value: float, digits: int = 1) -> str:
    """A fraction as a percentage, or "n/a" where it could not be computed.

    A CRA over a prediction that never crossed is −∞: the mean has no meaning.
    """
    return f"{100 * value:.{digits}f} %" if np.isfinite(value) else "n/a"


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.2f} min" if np.isfinite(seconds) else "n/a"


def write_csv(t: dict, path: Path) -> None:
    """Table 8 as CSV."""
    import csv

    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_p_min", "lambda", "alpha_lambda_inside", "ra_percent", "eol_min",
                    "rul_min", "true_rul_min"])
        for r in t["rows"]:
            w.writerow([f"{r['t_p'] / 60:.3f}", f"{r['lambda']:.3f}", int(r["alpha_lambda"]),
                        f"{100 * r['ra']:.2f}", f"{r['eol_mean'] / 60:.3f}",
                        f"{r['rul_mean'] / 60:.3f}", f"{r['true_rul'] / 60:.3f}"])


def plot(predictions: list[Prediction], t: dict, housing: tuple[np.ndarray, np.ndarray],
         threshold: float, path_rul: Path, path_traj: Path) -> None:
    """The paper's Fig. 12 for one run: the RUL in the α cone, and trajectories.

    The predicted trajectories at 50, 70 and 85 % of the life from the first prediction (λ = 0.5,
    0.7, 0.85; the prediction at or just before each).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eol = t["true_eol"]
    preds = [p for p in predictions if p.t_p < eol and np.isfinite(p.eol_mean)]
    fig, ax = plt.subplots(figsize=(7, 4))
    if preds:
        tp = np.array([p.t_p for p in preds]) / 60
        true = (eol / 60) - tp
        ax.plot(tp, true, "k-", label="true RUL")
        ax.fill_between(tp, (1 - ALPHA) * true, (1 + ALPHA) * true, color="0.85",
                        label=f"α = {ALPHA} cone")
        means = np.array([p.rul_mean for p in preds]) / 60
        bounds = np.array([p.eol_bounds for p in preds]) / 60 - tp[:, None]
        ax.errorbar(tp, means, yerr=[np.clip(means - bounds[:, 0], 0, None),
                                     np.clip(bounds[:, 1] - means, 0, None)],
                    fmt="o", ms=3, capsize=2, label="predicted RUL (mean, 5–95 %)")
    ax.set_xlabel("time (min)")
    ax.set_ylabel("RUL (min)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path_rul, dpi=110)
    plt.close(fig)

    picks = _at_lambdas(preds, eol, TRAJECTORY_LAMBDAS)
    fig, axes = plt.subplots(1, max(1, len(picks)), figsize=(3.2 * max(1, len(picks)), 3.2),
                             sharey=True, squeeze=False)
    th, yh = housing
    for ax, (lam, p) in zip(axes[0], picks, strict=False):
        ax.plot(th / 60, yh, color="0.6", lw=0.8, label="housing")
        ax.plot(p.grid / 60, p.mean, "b-", lw=1, label="predicted mean")
        ax.fill_between(p.grid / 60, p.band[0], p.band[1], color="b", alpha=0.15,
                        label="2σ band")
        ax.axhline(threshold, color="r", lw=0.8)
        ax.axvline(p.t_p / 60, color="k", lw=0.6, ls=":")
        ax.axvline(eol / 60, color="r", lw=0.6, ls="--")
        ax.set_title(f"λ = {lam:g}: t_p = {p.t_p / 60:.1f} min", fontsize=9)
        ax.set_xlabel("time (min)")
    axes[0][0].set_ylabel("°C")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path_traj, dpi=110)
    plt.close(fig)


def _at_lambdas(preds: list[Prediction], eol: float,
                lambdas: tuple[float, ...]) -> list[tuple[float, Prediction]]:
    """For each λ, the last prediction made at or before t_P + λ (EOL − t_P)."""
    if not preds:
        return []
    first = preds[0].t_p
    picks = []
    for lam in lambdas:
        at = first + lam * (eol - first)
        before = [p for p in preds if p.t_p <= at]
        picks.append((lam, before[-1] if before else preds[0]))
    return picks


def housing_series(blocks, channel: str) -> tuple[np.ndarray, np.ndarray]:
    """One point per block of the 1 kHz card: the health feature as the prognoser saw it."""
    t, y = [], []
    for b in blocks:
        if channel in b.channels and b.n_samples:
            t.append(float(b.times().mean()))
            y.append(float(np.nanmean(b.column(channel))))
    return np.array(t), np.array(y)


def true_end_of_life(t: np.ndarray, y: np.ndarray, threshold: float) -> float | None:
    """When ``y`` first reached ``threshold`` (None if it never did)."""
    above = np.flatnonzero(y >= threshold)
    return float(t[above[0]]) if above.size else None


def write_rtf_outputs(predictions: list[Prediction], blocks, channel: str, threshold: float,
                      out_dir: Path, stem: str, failure_time: float | None = None) -> dict | None:
    """Table 8 (text, CSV) and Figs. 11–12 (PNG) of one run to failure; None without an EOL.

    The true end of life is the actuator's failure where the run reached it (the paper
    compares its predictions with the actual failure times); a run stopped at a temperature
    has only the crossing of ``threshold`` to go by.
    """
    th, yh = housing_series(blocks, channel)
    eol = failure_time if failure_time is not None else true_end_of_life(th, yh, threshold)
    if eol is None or not predictions:
        return None
    t = table8(predictions, eol)
    paths = {"text": out_dir / f"{stem}-table8.txt", "csv": out_dir / f"{stem}-table8.csv",
             "fig12_rul": out_dir / f"{stem}-fig12-rul.png",
             "fig12_trajectories": out_dir / f"{stem}-fig12-trajectories.png"}
    paths["text"].write_text(table_text(t, stem) + "\n")
    write_csv(t, paths["csv"])
    plot(predictions, t, (th, yh), threshold, paths["fig12_rul"], paths["fig12_trajectories"])
    t["files"] = {k: str(v) for k, v in paths.items()}
    return t


def flight_plot(predictions: list[Prediction], housing: tuple[np.ndarray, np.ndarray],
                onset: float, threshold: float, path: Path) -> None:
    """The paper's Fig. 16 for a flight.

    The housing temperature as the flight went, the prognoser's onset and the flight's abort, each
    prediction's EOL (mean and 90 % band) at its t_p, and the predicted trajectories of the first,
    middle and last prediction.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    th, yh = housing
    eol = true_end_of_life(th, yh, threshold)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    top.plot(th / 60, yh, color="0.3", lw=0.9, label="housing temperature")
    top.axhline(onset, color="0.5", lw=0.7, ls=":", label=f"prognosis onset {onset:g} °C")
    top.axhline(threshold, color="r", lw=0.8, label=f"stop {threshold:g} °C")
    finite = [p for p in predictions if np.isfinite(p.eol_mean)]
    picks = finite if len(finite) <= 3 else [finite[0], finite[len(finite) // 2], finite[-1]]
    for p in picks:
        top.plot(p.grid / 60, p.mean, lw=0.8, label=f"predicted, t_p {p.t_p / 60:.1f} min")
    top.set_ylabel("°C")
    top.legend(fontsize=7)
    top.grid(alpha=0.3)
    if finite:
        tp = np.array([p.t_p for p in finite]) / 60
        means = np.array([p.eol_mean for p in finite]) / 60
        bounds = np.array([p.eol_bounds for p in finite]) / 60
        bottom.fill_between(tp, bounds[:, 0], bounds[:, 1], color="b", alpha=0.15,
                            label="EOL 90 % band")
        bottom.plot(tp, means, "bo-", ms=3, lw=0.8, label="EOL mean")
    if eol is not None:
        bottom.axhline(eol / 60, color="r", lw=0.8, ls="--",
                       label=f"{threshold:g} °C reached ({eol / 60:.2f} min)")
    if not finite:
        bottom.text(0.5, 0.5, f"no prediction reached {threshold:g} °C within its horizon",
                    transform=bottom.transAxes, ha="center", va="center", fontsize=8)
    bottom.set_xlabel("time (min)")
    bottom.set_ylabel(f"predicted time of {threshold:g} °C (min)")
    if bottom.get_legend_handles_labels()[0]:
        bottom.legend(fontsize=7)
    bottom.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
