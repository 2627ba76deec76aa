"""The README's tables of measured figures say what their results files say.

``scripts/readme_tables.py`` rebuilds each table from ``docs/results/NAME.json`` (written by the
runs that measure it); a figure typed into the README by hand, or a results file measured
again without a ``render``, fails here.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "readme_tables.py"


def _module():
    spec = importlib.util.spec_from_file_location("readme_tables", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_readme_tables_are_those_of_the_results_files() -> None:
    run = subprocess.run([sys.executable, str(SCRIPT), "check"], capture_output=True,
                         text=True, timeout=60, cwd=ROOT)
    assert run.returncode == 0, run.stderr


def test_a_figure_typed_into_a_table_is_caught() -> None:
    tables = _module()
    text = (ROOT / "README.md").read_text()
    assert tables.rendered(text) == text
    start = text.index("<!-- table:calibration -->")
    end = text.index("<!-- /table:calibration -->")
    block = text[start:end]
    # the first figure of the calibration table, changed by hand
    typed = text[:start] + block.replace("min (", "min  (", 1) + text[end:]
    assert typed != text and tables.rendered(typed) == text


def test_every_results_file_names_its_commands_machine_and_date() -> None:
    tables = _module()
    for name in tables.TABLES:
        results = tables._load(name)
        assert results["commands"] and results["machine"] and results["date"], name
