"""The paper's data-collection policy against full-rate recording, on the same run.

The demo scenario (the +50 lb run to failure, about ten minutes of stand time) is run twice
in lockstep on the same seed: once with ``[recording] policy = "full"``, once with
``"paper"``. Reported: each recording's size and the ratio; the online diagnosis and Table 8
of both runs; and ``hil diagnose`` / ``hil prognose`` offline on both recordings, which must
agree with each other. With ``--flight SECONDS``, a synthetic flight of that length is also
replayed with the policy on and off (an injection file holding only ``[stand.recording]``)
and the two recordings' sizes reported.

Prints a table and, last, one JSON line.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import hil

DEMO = Path(hil.__file__).parent / "data" / "scenarios" / "demo.toml"


def _scenario(folder: Path, policy: str) -> Path:
    text = DEMO.read_text().replace(
        'policy = "paper"', f'policy = "{policy}"').replace('name = "demo"',
                                                            f'name = "demo-{policy}"')
    path = folder / f"demo-{policy}.toml"
    path.write_text(text)
    return path


def _hil(*args: str) -> tuple[str, float]:
    t = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True,
                          text=True, timeout=3600)
    if done.returncode != 0:
        raise RuntimeError(f"hil {' '.join(args)}: {done.stdout}{done.stderr}")
    return done.stdout, time.perf_counter() - t


def _offline(tdms: Path, out: Path) -> dict:
    _hil("diagnose", str(tdms), "--json", str(out / f"{tdms.stem}-diag.json"))
    _hil("prognose", str(tdms), "--json", str(out / f"{tdms.stem}-prog.json"))
    diag = json.loads((out / f"{tdms.stem}-diag.json").read_text())
    prog = json.loads((out / f"{tdms.stem}-prog.json").read_text())
    return {"diagnosis": _results(diag), "table8": _results(prog)}


def _results(value):
    """A result without the names of the files it came from or wrote."""
    if isinstance(value, dict):
        return {k: _results(v) for k, v in value.items() if k not in ("recording", "files")}
    if isinstance(value, list):
        return [_results(v) for v in value]
    return value


def main() -> None:
    """Time the collection policy against full-rate recording; print the figures."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--flight", type=float, default=0.0,
                        help="also replay a synthetic flight this long with the policy on")
    parser.add_argument("--keep", type=Path, help="keep the runs in this folder")
    args = parser.parse_args()
    figures: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        offline = {}
        for policy in ("full", "paper"):
            scenario = _scenario(folder, policy)
            _, wall = _hil("run", str(scenario), "--out", str(folder),
                           "--json", str(folder / f"{policy}.json"))
            tdms = folder / f"hil-demo-{policy}.tdms"
            figures[f"{policy}_mb"] = round(tdms.stat().st_size / 1e6, 2)
            figures[f"{policy}_run_wall_s"] = round(wall, 1)
            online = json.loads((folder / f"{policy}.json").read_text())
            figures[f"{policy}_online_diagnosis"] = _results(online.get("diagnosis"))
            figures[f"{policy}_online_table8"] = _results(online.get("prognosis"))
            offline[policy] = _offline(tdms, folder)
        figures["size_ratio"] = round(figures["paper_mb"] / figures["full_mb"], 3)
        figures["offline_diagnosis_equal"] = (offline["full"]["diagnosis"]
                                              == offline["paper"]["diagnosis"])
        figures["offline_table8_equal"] = offline["full"]["table8"] == offline["paper"]["table8"]
        figures["online_diagnosis_equal"] = (figures.pop("full_online_diagnosis")
                                             == figures.pop("paper_online_diagnosis"))
        figures["online_table8_equal"] = (figures.pop("full_online_table8")
                                          == figures.pop("paper_online_table8"))
        if args.flight:
            for policy in ("paper", "full"):
                faults = folder / f"flight-{policy}.toml"
                faults.write_text(f'[stand.recording]\npolicy = "{policy}"\n')
                _, wall = _hil("replay", f"synthetic:0:{args.flight:g}", "--faults",
                               str(faults), "--out", str(folder / policy))
                tdms = next((folder / policy).glob("*.tdms"))
                figures[f"flight_{args.flight:g}s_{policy}_mb"] = round(
                    tdms.stat().st_size / 1e6, 1)
                figures[f"flight_{args.flight:g}s_{policy}_wall_s"] = round(wall, 1)
    for k, v in figures.items():
        if not isinstance(v, dict):
            print(f"{k:34s} {v}")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
