"""Rebuild the README's tables of measured figures from the runs that measure them.

Each table sits in README.md between ``<!-- table:NAME -->`` and ``<!-- /table:NAME -->``.
Its figures come from ``docs/results/NAME.json``, which ``run NAME`` writes by running the
commands that measure them (the commands, the machine and the date go into the file with the
figures); ``render`` rewrites the README's blocks from those files, and ``check`` (which the
suite runs) fails where the README says other than its results. A figure typed into a block
by hand is overwritten by the next ``render``: the results file is the place to change it,
by measuring again.

    python scripts/readme_tables.py run calibration   # 15 runs to failure, about 2 min
    python scripts/readme_tables.py run table8        # hil run rtf on three seeds, about 5 min
    python scripts/readme_tables.py run campaigns     # eight campaigns, about an hour
    python scripts/readme_tables.py run campaigns-realistic  # the realistic stand's three
    python scripts/readme_tables.py run campaigns-model2     # Model 2 on both stands
    python scripts/readme_tables.py render
    python scripts/readme_tables.py check
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import textwrap
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
RESULTS = ROOT / "docs" / "results"
#: The calibration's held seeds: the stand's figures were fitted on seed 0.
HELD_SEEDS = (7, 8, 9, 10, 11)
#: Table 8's seeds, one per load, which no tuning saw.
TABLE8_RUNS = (("+40lb", 31), ("+50lb", 32), ("-50lb", 33))
#: The campaigns of the comparison table: model, mix and seed as the README names them.
CAMPAIGN_SEED = 6
PROGNOSIS_SEED = 100
PROGNOSIS_RUNS = {"clean": 20, "realistic": 5}
#: Model 1 in flight: the Table 5 mix on synthetic flights, and healthy flights alone.
FLIGHT_MIX = ("--flights", "synthetic", "--scale", "0.2", "--seed", "5")
HEALTHY_FLIGHTS = ("--flights", "synthetic", "--count", "nominal=60", "--seed", "9")
LOAD_NAMES = {40.0: "+40 lb push", 50.0: "+50 lb push", -50.0: "−50 lb pull"}


def _prose(text: str) -> str:
    """A paragraph wrapped as the README's are."""
    return textwrap.fill(text, 92, break_on_hyphens=False)


def _machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def _save(name: str, commands: list[str], figures: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps({"commands": commands, "machine": _machine(),
                                "date": datetime.date.today().isoformat(),
                                "figures": figures}, indent=1) + "\n")
    return path


def _load(name: str) -> dict:
    return json.loads((RESULTS / f"{name}.json").read_text())


def _hil(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "hil.cli", *args], check=True, cwd=ROOT,
                   stdout=subprocess.DEVNULL)


# -- the calibration against the paper's Section VIII ----------------------------------------


def _failure(case: tuple[float, int]) -> dict:
    from hil.campaigns.calibration import PAPER_FAILURE_MIN, run_to_failure

    load_lb, seed = case
    r = run_to_failure(load_lb, seed=seed, max_minutes=PAPER_FAILURE_MIN[load_lb] * 1.5)
    return {"load_lb": load_lb, "seed": seed, "failed_at": r.failed_at,
            "housing_at_end": r.housing_at_end, "peak_current": r.peak_current,
            "peak_current_instant": r.peak_current_instant}


def _nominal_run(seed: int) -> dict:
    from hil.campaigns.calibration import run_to_failure

    never = {"kind": "jam", "actuator": "faulty", "onset": 1e9}
    r = run_to_failure(50.0, seed=seed, actuator="nominal", jam=never, max_minutes=40)
    return {"housing_at_end": r.housing_at_end, "peak_current": r.peak_current,
            "peak_current_instant": r.peak_current_instant}


def run_calibration() -> Path:
    """The paper's three runs to failure on each held seed, and a nominal actuator."""
    from hil.campaigns.calibration import PAPER_FAILURE_MIN

    cases = [(load, seed) for seed in HELD_SEEDS for load in PAPER_FAILURE_MIN]
    with ProcessPoolExecutor(2) as pool:
        runs = list(pool.map(_failure, cases))
        nominal = pool.submit(_nominal_run, HELD_SEEDS[0]).result()
    return _save("calibration", [f"hil.campaigns.calibration.run_to_failure(load, seed) for "
                                 f"seeds {HELD_SEEDS[0]}–{HELD_SEEDS[-1]}"],
                 {"paper_min": {str(k): v for k, v in PAPER_FAILURE_MIN.items()},
                  "runs": runs, "nominal": nominal})


def render_calibration(results: dict) -> str:
    """The failure times per load against the paper's, and the nominal actuator's figures."""
    f = results["figures"]
    runs = f["runs"]
    seeds = sorted({r["seed"] for r in runs})
    lines = [_prose(f"On {len(seeds)} seeds the fit never saw (seeds {seeds[0]}–{seeds[-1]}; "
                    f"`python scripts/readme_tables.py run calibration`, {results['date']}):"),
             "",
             f"| load | paper | emulated failure, {len(seeds)} articles | housing at failure |",
             "| --- | --- | --- | --- |"]
    for key, paper in f["paper_min"].items():
        mine = [r for r in runs if r["load_lb"] == float(key)]
        minutes = np.array([r["failed_at"] / 60 for r in mine if r["failed_at"] is not None])
        housing = np.array([r["housing_at_end"] for r in mine])
        failed = (f"{minutes.min():.1f}–{minutes.max():.1f} min ({minutes.min() / paper:.2f}–"
                  f"{minutes.max() / paper:.2f} of the paper's)" if minutes.size else "none")
        if minutes.size < len(mine):
            failed += f"; {len(mine) - minutes.size} never failed"
        lines.append(f"| {LOAD_NAMES[float(key)]} | {paper:g} min | {failed} | "
                     f"{housing.min():.1f}–{housing.max():.1f} °C |")
    peak = max(r["peak_current"] for r in runs)
    instant = max(r["peak_current_instant"] for r in runs)
    lines += ["", _prose(f"A nominal actuator under +50 lb settles at "
                         f"{f['nominal']['housing_at_end']:.1f} °C. The largest combined "
                         f"current of the three motors was {peak:.2f} A over the supervisor's "
                         f"0.1 s window and {instant:.2f} A at any control cycle.")]
    return "\n".join(lines)


# -- Table 8 of the bridge's own runs to failure -------------------------------------------


def _table8_run(case: tuple[str, int]) -> dict:
    load, seed = case
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        _hil("run", "rtf", "--load", load, "--seed", str(seed), "--out", str(out),
             "--json", str(out / "run.json"))
        answer = json.loads((out / "run.json").read_text())
    table = answer["prognosis"]["table8"]
    rows = table["rows"]
    late = [r for r in rows if r["lambda"] >= 0.5]
    return {"load": load, "seed": seed, "true_eol": table["true_eol"],
            "prognostic_horizon": table["prognostic_horizon"],
            "inside_cone": sum(r["alpha_lambda"] for r in rows), "predictions": len(rows),
            "late": len(late), "covered": sum(r["covered"] for r in late),
            "cra": table["cra"], "cra_crossed": table["cra_crossed"]}


def run_table8() -> Path:
    """``hil run rtf`` on Table 8's three seeds, online, as a user runs it."""
    with ProcessPoolExecutor(2) as pool:
        runs = list(pool.map(_table8_run, TABLE8_RUNS))
    return _save("table8", [f"hil run rtf --load {load} --seed {seed} --json RUN.json"
                            for load, seed in TABLE8_RUNS], {"runs": runs})


def _percent(value: float | None) -> str:
    return "n/a" if value is None or not np.isfinite(value) else f"{100 * value:.1f} %"


def render_table8(results: dict) -> str:
    """Table 8's figures per run, against the paper's."""
    from hil.campaigns.calibration import PAPER_FAILURE_MIN

    paper_ph = {40.0: 6.6, 50.0: 3.73, -50.0: 5.8}  # min, the paper's Table 8
    lines = ["| run | true EOL (paper) | PH (paper) | inside the α-λ cone | "
             "90 % band held the failure, from λ = 0.5 |", "|---|---|---|---|---|"]
    cra = []
    for r in results["figures"]["runs"]:
        load = float(r["load"].removesuffix("lb"))
        band = ("every prediction" if r["covered"] == r["late"] else
                f"{r['covered']} of {r['late']}")
        name = f"{load:+g}".replace("-", "−")
        lines.append(f"| {name} lb, seed {r['seed']} | {r['true_eol'] / 60:.2f} min "
                     f"({PAPER_FAILURE_MIN[load]:g}) | {r['prognostic_horizon'] / 60:.2f} min "
                     f"({paper_ph[load]:g}) | {r['inside_cone']} of {r['predictions']} | "
                     f"{band} |")
        cra.append(f"{_percent(r['cra'])} ({_percent(r['cra_crossed'])} over the predictions "
                   f"that crossed)".replace("-", "−"))
    lines += ["", _prose(f"CRA, +40 / +50 / −50 lb: {'; '.join(cra)} ({results['date']}; "
                         "`python scripts/readme_tables.py run table8`).")]
    return "\n".join(lines)


# -- the campaigns, clean stand and realistic -----------------------------------------------


def _diagnosis_campaign(model: int, environment: str, *extra: str) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "c.json"
        _hil("campaign", "diagnosis", "--model", str(model), "--environment", environment,
             "--out", folder, "--json", str(path), *(extra or ("--seed", str(CAMPAIGN_SEED))))
        s = json.loads(path.read_text())
    nominal = s["rows"].get("nominal", {}).get("scenarios", 0)
    return {"scenarios": s["scenarios"], "accuracy": s["accuracy"],
            "singleton_accuracy": s["singleton_accuracy"], "nominal_runs": nominal,
            "false_alarm_rate": s["false_alarm_rate"], "wall_seconds": s["wall_seconds"]}


def _prognosis_campaign(environment: str) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "p.json"
        _hil("campaign", "prognosis", "--runs", str(PROGNOSIS_RUNS[environment]), "--seed",
             str(PROGNOSIS_SEED), "--environment", environment, "--out", folder, "--json",
             str(path))
        s = json.loads(path.read_text())
    by_load = {}
    for load in LOAD_NAMES:
        rows = [r for r in s["results"] if r["load_lb"] == load]
        ph = [r["prognostic_horizon"] / 60 for r in rows if r.get("prognostic_horizon")]
        cra = [r["cra"] for r in rows if r.get("cra") is not None and np.isfinite(r["cra"])]
        failures = [r["failure_s"] / 60 for r in rows if r["failed"]]
        by_load[str(load)] = {"failure_min": float(np.mean(failures)) if failures else None,
                              "median_ph_min": float(np.median(ph)) if ph else None,
                              "median_cra": float(np.median(cra)) if cra else None}
    return {"runs_per_load": PROGNOSIS_RUNS[environment], "by_load": by_load,
            "coverage_from_half": s["coverage_from_half"],
            "predictions_from_half": s["predictions_from_half"]}


def _environment_campaigns(environment: str) -> dict:
    """Model 1, Model 2 and the prognosis campaign on one stand."""
    figures: dict = {f"model{m}": _diagnosis_campaign(m, environment) for m in (1, 2)}
    figures["prognosis"] = _prognosis_campaign(environment)
    return figures


def _save_part(results: dict, part: str) -> Path:
    """The campaigns' results with one part measured again today."""
    results["machine"] = _machine()
    results.setdefault("dates", {})[part] = datetime.date.today().isoformat()
    path = RESULTS / "campaigns.json"
    path.write_text(json.dumps(results, indent=1) + "\n")
    return path


def run_campaigns_realistic() -> Path:
    """The realistic stand's campaigns again, the rest kept (a change to the environment only)."""
    results = _load("campaigns")
    results["figures"]["realistic"] = _environment_campaigns("realistic")
    return _save_part(results, "realistic")


def run_campaigns_diagnosis() -> Path:
    """Every diagnosis campaign again, the prognosis campaigns kept.

    For a change to the diagnoser, or to what a fault does to the sensors, not to the heating.
    """
    results = _load("campaigns")
    f = results["figures"]
    f["flight"] = _diagnosis_campaign(1, "clean", *FLIGHT_MIX)
    f["healthy_flights"] = _diagnosis_campaign(1, "clean", *HEALTHY_FLIGHTS)
    for env in ("clean", "realistic"):
        for m in (1, 2):
            f[env][f"model{m}"] = _diagnosis_campaign(m, env)
    results.get("dates", {}).pop("model2", None)  # Model 2's are in this part now
    return _save_part(results, "diagnosis")


def run_campaigns_model2() -> Path:
    """Model 2's campaigns again on both stands, the rest kept (a change to Model 2 only)."""
    results = _load("campaigns")
    for env in ("clean", "realistic"):
        results["figures"][env]["model2"] = _diagnosis_campaign(2, env)
    return _save_part(results, "model2")


def run_campaigns() -> Path:
    """Model 1 and 2 campaigns and the prognosis campaign, on the clean and realistic stand."""
    figures: dict = {"flight": _diagnosis_campaign(1, "clean", *FLIGHT_MIX),
                     "healthy_flights": _diagnosis_campaign(1, "clean", *HEALTHY_FLIGHTS)}
    commands = [f"hil campaign diagnosis --model 1 {' '.join(FLIGHT_MIX)}",
                f"hil campaign diagnosis --model 1 {' '.join(HEALTHY_FLIGHTS)}"]
    for env in ("clean", "realistic"):
        figures[env] = _environment_campaigns(env)
        commands += [f"hil campaign diagnosis --model {m} --seed {CAMPAIGN_SEED} "
                     f"--environment {env}" for m in (1, 2)]
        commands.append(f"hil campaign prognosis --runs {PROGNOSIS_RUNS[env]} --seed "
                        f"{PROGNOSIS_SEED} --environment {env}")
    return _save("campaigns", commands, figures)


def _triple(by_load: dict, key: str, fmt: Callable[[float], str]) -> str:
    values = [by_load[str(load)][key] for load in LOAD_NAMES]
    return " / ".join("n/a" if v is None else fmt(v) for v in values)


def render_campaigns(results: dict) -> str:
    """The paper, the clean stand and the realistic one, side by side."""
    f = results["figures"]
    clean, real = f["clean"], f["realistic"]
    date = results["date"]
    dates = results.get("dates", {})
    if "diagnosis" in dates:
        date = (f"the diagnosis campaigns {dates['diagnosis']} (`run campaigns-diagnosis`), "
                f"the prognosis campaigns {date}")
        if dates.get("realistic", results["date"]) != results["date"]:
            date += f" (the realistic stand's {dates['realistic']}, `run campaigns-realistic`)"
    elif dates.get("realistic", date) != date:
        date = (f"{date}, the realistic stand {dates['realistic']} "
                "(`run campaigns-realistic`)")
    if "model2" in dates:
        date += f"; Model 2's campaigns {dates['model2']} (`run campaigns-model2`)"
    lines = [_prose(f"Campaigns on seed {CAMPAIGN_SEED}, prognosis campaigns from seed "
                    f"{PROGNOSIS_SEED} ({clean['prognosis']['runs_per_load']} articles per "
                    f"load clean, {real['prognosis']['runs_per_load']} realistic); "
                    f"{date}, `python scripts/readme_tables.py run campaigns`:"), "",
             "| | paper | clean stand | realistic stand |", "| --- | --- | --- | --- |"]

    def m1(c: dict) -> str:
        return f"{c['accuracy']:.1f} % ({c['singleton_accuracy']:.1f} % singleton)"

    lines.append(f"| Model 1, Table 5 mix ({clean['model1']['scenarios']} scenarios) | 95.63 % | "
                 f"{m1(clean['model1'])} | {m1(real['model1'])} |")
    lines.append(f"| false alarms on the {clean['model1']['nominal_runs']} nominal runs | — | "
                 f"{clean['model1']['false_alarm_rate']:.2f} % | "
                 f"{real['model1']['false_alarm_rate']:.2f} % |")
    lines.append(f"| Model 2, Table 7 mix ({clean['model2']['scenarios']} scenarios) | 79.50 % | "
                 f"{clean['model2']['accuracy']:.1f} % | {real['model2']['accuracy']:.1f} % |")
    flight, healthy = f["flight"], f["healthy_flights"]
    lines.append(f"| Model 1 in flight, Table 5 mix at scale 0.2 ({flight['scenarios']} synthetic "
                 f"flights) | — | {m1(flight)} | — |")
    lines.append(f"| false alarms on {healthy['scenarios']} healthy synthetic flights | — | "
                 f"{healthy['false_alarm_rate']:.2f} % | — |")
    cp, rp = clean["prognosis"]["by_load"], real["prognosis"]["by_load"]

    def minutes(v: float) -> str:
        return f"{v:.2f}"

    def share(v: float) -> str:
        return f"{100 * v:.1f}"

    lines.append(f"| failure, +40 / +50 / −50 lb (min) | 24.6 / 9.73 / 17.8 | "
                 f"{_triple(cp, 'failure_min', minutes)} | {_triple(rp, 'failure_min', minutes)} |")
    lines.append(f"| median PH (min) | 6.6 / 3.73 / 5.8 | {_triple(cp, 'median_ph_min', minutes)} "
                 f"| {_triple(rp, 'median_ph_min', minutes)} |")
    lines.append(f"| median CRA (%) | — | {_triple(cp, 'median_cra', share)} | "
                 f"{_triple(rp, 'median_cra', share)} |")

    def coverage(p: dict) -> str:
        return f"{_percent(p['coverage_from_half'])} of {p['predictions_from_half']}"

    lines.append(f"| 90 % band held the failure, from λ = 0.5 | — | "
                 f"{coverage(clean['prognosis'])} | {coverage(real['prognosis'])} |")
    shifts = [100 * (rp[str(k)]["failure_min"] / cp[str(k)]["failure_min"] - 1)
              for k in LOAD_NAMES if rp[str(k)]["failure_min"] and cp[str(k)]["failure_min"]]
    if shifts:
        lines += ["", _prose(f"With the preset on, the failure times move by "
                             f"{min(shifts):+.1f} to {max(shifts):+.1f} % against the clean "
                             "stand's.")]
    return "\n".join(lines)


# -- the README --------------------------------------------------------------------------------

TABLES: dict[str, tuple[Callable[[], Path], Callable[[dict], str]]] = {
    "calibration": (run_calibration, render_calibration),
    "table8": (run_table8, render_table8),
    "campaigns": (run_campaigns, render_campaigns),
}
#: partial runs: one part of a table measured again, the rest of its results kept
PARTS: dict[str, Callable[[], Path]] = {"campaigns-realistic": run_campaigns_realistic,
                                        "campaigns-diagnosis": run_campaigns_diagnosis,
                                        "campaigns-model2": run_campaigns_model2}


def _block(name: str) -> re.Pattern[str]:
    return re.compile(rf"(<!-- table:{name} -->\n)(.*?)(<!-- /table:{name} -->)", re.S)


def rendered(text: str) -> str:
    """``text`` (the README) with every table block rebuilt from its results file."""
    for name, (_, render) in TABLES.items():
        pattern = _block(name)
        if not pattern.search(text):
            raise SystemExit(f"README.md has no block <!-- table:{name} -->")
        body = render(_load(name))
        text = pattern.sub(lambda m, body=body: m.group(1) + body + "\n" + m.group(3), text)
    return text


def main(argv: list[str]) -> int:
    """``run NAME``, ``render`` or ``check``; returns the exit status."""
    if len(argv) == 2 and argv[0] == "run" and argv[1] in TABLES:
        print(f"wrote {TABLES[argv[1]][0]()}")
        return 0
    if len(argv) == 2 and argv[0] == "run" and argv[1] in PARTS:
        print(f"wrote {PARTS[argv[1]]()}")
        return 0
    if argv == ["render"]:
        README.write_text(rendered(README.read_text()))
        return 0
    if argv == ["check"]:
        text = README.read_text()
        if rendered(text) != text:
            print("README.md's tables differ from docs/results/: "
                  "python scripts/readme_tables.py render", file=sys.stderr)
            return 1
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
