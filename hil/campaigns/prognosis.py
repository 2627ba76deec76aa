"""The prognoser over many runs to failure: are its end-of-life bands honest?

The paper's Table 8 scores one run per load, and one run cannot say whether a 90 % band
holds the failure nine times in ten. This runs the three run-to-failure loads on many
articles (seeds) of the stand's physics and servo —
:func:`hil.campaigns.calibration.run_to_failure`, the bridge's profile, force loop and
torque limits on the in-process controller, without the links, so a 25-minute run takes
seconds — and feeds the prognoser the faulty housing
thermocouple as the bridge does: one block mean per 10 ms control cycle, with the mean's
share of the thermocouple's noise. The jam is taken as diagnosed from the start (the demo's
diagnoser confirms it within seconds, long before the 40 °C onset). Predictions come every
``interval`` seconds from the onset to the failure; each run is scored as Table 8 is, against
its actual failure time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drivers.ni6259 import thermocouple
from hil.campaigns.calibration import (
    COOLDOWN,
    MOTION,
    PAPER_FAILURE_MIN,
    SETPOINT_RATE,
    run_to_failure,
)
from reasoning.prognosis import GPPrognoser, PrognosisConfig

__all__ = ["PAPER_FAILURE_MIN", "Case", "cases", "run_case", "summarise", "summary_text"]
from hil.records.prognosis_report import table8

#: The 1 kHz card's samples in one control cycle's block: the prognoser sees their mean.
SAMPLES_PER_BLOCK = 10
#: °C where a thermocouple spike's height is turned into kelvin (the housing's mid-run)
SPIKE_AT_C = 60.0
#: s between the points of each run's housing curve kept for Fig. 11
CURVE_STEP = 5.0


@dataclass(frozen=True)
class Case:
    """One article of the prognosis campaign: load, seed, interval and environment."""
    load_lb: float
    seed: int
    interval: float = 30.0  # s between predictions
    environment: str = "clean"  # the stand's surroundings


def run_case(case: Case) -> dict:
    """One article run to failure under ``case.load_lb``, predicted all the way.

    A plain dict (picklable) with its Table 8 figures and its band coverage from λ = 0.5.
    """
    from emulators.plant import load_parameters

    params = load_parameters(seed=case.seed, environment=case.environment)
    noise = params.noise.thermocouple / math.sqrt(SAMPLES_PER_BLOCK)
    env = params.environment
    # a spike on the thermocouple's line lands in one sample of one block: its share of the
    # block's mean, in kelvin at the type T pair's sensitivity (the driver's EMF table)
    table_t, table_e = thermocouple.emf_table("T")
    volts_per_k = float(np.interp(SPIKE_AT_C, table_t, np.gradient(table_e, table_t)))
    spike_k = env.spike * env.thermocouple_pickup / volts_per_k / SAMPLES_PER_BLOCK
    spike_p = env.spike_rate * SAMPLES_PER_BLOCK / 1000.0  # per block of 1 kHz samples
    rng = np.random.default_rng(case.seed + 7_000_003)
    times: list[float] = []
    values: list[float] = []

    def feed(t: float, stand) -> None:
        times.append(t)
        reading = stand.faulty.t_housing + noise * rng.standard_normal()
        if spike_k and rng.random() < spike_p:
            reading += spike_k * rng.choice((-1.0, 1.0))
        values.append(reading)

    r = run_to_failure(case.load_lb, seed=case.seed, on_cycle=feed,
                       max_minutes=PAPER_FAILURE_MIN[case.load_lb] * 2.0,
                       environment=case.environment)
    step = round(CURVE_STEP * SETPOINT_RATE)
    out = {"load_lb": case.load_lb, "seed": case.seed, "failed": r.failed_at is not None,
           "failure_s": r.failed_at, "housing_at_failure": r.housing_at_end,
           "housing_curve": [times[::step], values[::step]]}
    if r.failed_at is None:
        return out
    prognoser = GPPrognoser(PrognosisConfig(period=MOTION + COOLDOWN, seed=case.seed))
    prognoser.confirm_fault("jam")
    prognoser.add(np.array(times), np.array(values))
    if prognoser.onset_time is None:
        return out
    predictions = []
    t_p = prognoser.onset_time + case.interval
    while t_p < r.failed_at:
        p = prognoser.predict(t_p)
        if p is not None:
            predictions.append(p)
        t_p += case.interval
    table = table8(predictions, r.failed_at)
    late = [row for row in table["rows"] if row["lambda"] >= 0.5]
    out.update(predictions=len(predictions), late=len(late),
               covered=sum(row["covered"] for row in late),
               prognostic_horizon=table.get("prognostic_horizon"),
               cra=table.get("cra_crossed"), alpha_lambda_share=table.get("alpha_lambda_share"),
               band_width_from_half=float(np.median([row["eol_upper"] - row["eol_lower"]
                                                     for row in late])) if late else None)
    return out


def summarise(results: list[dict]) -> dict:
    """Coverage per load and over all.

    The share of predictions from λ = 0.5 whose 90 % EOL interval held the actual failure (the
    issue's target: 80–97 %).
    """
    by_load: dict[str, dict] = {}
    for load_lb in sorted({r["load_lb"] for r in results}):
        rows = [r for r in results if r["load_lb"] == load_lb]
        done = [r for r in rows if r.get("late")]
        late = sum(r["late"] for r in done)
        failures = [r["failure_s"] / 60 for r in rows if r["failed"]]
        by_load[f"{load_lb:+g} lb"] = {
            "runs": len(rows), "failed": len(failures),
            "failure_min_mean": float(np.mean(failures)) if failures else None,
            "failure_min_sd": float(np.std(failures)) if failures else None,
            "paper_min": PAPER_FAILURE_MIN.get(load_lb),
            "housing_at_failure_mean": float(np.mean([r["housing_at_failure"] for r in rows])),
            "housing_at_failure_sd": float(np.std([r["housing_at_failure"] for r in rows])),
            "predictions_from_half": late,
            "coverage_from_half": sum(r["covered"] for r in done) / late if late else None,
            "band_width_min": float(np.median([r["band_width_from_half"] for r in done])) / 60
            if done else None,
        }
    late = sum(r.get("late", 0) for r in results)
    covered = sum(r.get("covered", 0) for r in results)
    return {"by_load": by_load, "predictions_from_half": late,
            "coverage_from_half": covered / late if late else None}


def summary_text(s: dict) -> str:
    """The prognosis campaign's summary as text."""
    lines = [f"{'load':>7s} {'runs':>4s} {'failure (min)':>14s} {'paper':>6s} "
             f"{'housing at failure':>19s} {'90 % band held it':>18s} {'band (min)':>10s}"]
    for name, row in s["by_load"].items():
        fail = (f"{row['failure_min_mean']:6.2f} ± {row['failure_min_sd']:4.2f}"
                if row["failure_min_mean"] is not None else "none")
        cov = (f"{100 * row['coverage_from_half']:5.1f} % of {row['predictions_from_half']}"
               if row["coverage_from_half"] is not None else "-")
        band = f"{row['band_width_min']:.2f}" if row["band_width_min"] is not None else "-"
        housing = f"{row['housing_at_failure_mean']:.1f} ± {row['housing_at_failure_sd']:.1f} °C"
        lines.append(f"{name:>7s} {row['runs']:4d} {fail:>14s} {row['paper_min']:6.2f} "
                     f"{housing:>19s} {cov:>18s} {band:>10s}")
    if s["coverage_from_half"] is not None:
        lines.append(f"all: the 90 % EOL band held the failure in "
                     f"{100 * s['coverage_from_half']:.1f} % of {s['predictions_from_half']} "
                     "predictions from λ = 0.5")
    return "\n".join(lines)


def cases(runs: int, first_seed: int, loads: tuple[float, ...] | None = None,
          interval: float = 30.0, environment: str = "clean") -> list[Case]:
    """``runs`` articles per load from ``first_seed``."""
    return [Case(load, seed, interval, environment)
            for seed in range(first_seed, first_seed + runs)
            for load in (loads or tuple(PAPER_FAILURE_MIN))]


def fig11(results: list[dict], path) -> None:
    """The paper's Fig. 11: the housing temperature to failure of the three runs.

    The first article of each load, with where each failed and the 85 °C the paper gives.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    shown = set()
    for r in sorted(results, key=lambda r: (r["load_lb"], r["seed"])):
        if r["load_lb"] in shown or not r["failed"]:
            continue
        shown.add(r["load_lb"])
        t, y = (np.asarray(v, dtype=float) for v in r["housing_curve"])
        line, = ax.plot(t / 60, y, lw=1, label=f"{r['load_lb']:+g} lb (seed {r['seed']}): "
                        f"failed at {r['failure_s'] / 60:.2f} min, "
                        f"paper {PAPER_FAILURE_MIN[r['load_lb']]} min")
        ax.plot(r["failure_s"] / 60, r["housing_at_failure"], "x", color=line.get_color())
    ax.axhline(85.0, color="r", lw=0.8, ls="--", label="85 °C (the paper's failure)")
    ax.set_xlabel("time (min)")
    ax.set_ylabel("faulty housing (°C)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
