"""The house's rules, read from the code: the CLI reaches emulators only through the modules
that build them, and the emulated stand is built in one place."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def imported(path: Path) -> set[str]:
    """Every module ``path`` imports, at the top or inside a function."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_the_cli_imports_no_emulator() -> None:
    assert not {m for m in imported(ROOT / "hil" / "cli.py") if m.startswith("emulators")}


def test_only_the_factory_wires_cards_to_a_plant() -> None:
    """``flea_rack`` (cards on a bus, sampling a plant) is called by the factory alone."""
    callers = []
    for path in ROOT.rglob("*.py"):
        if ".git" in path.parts or path.name == "test_structure.py":
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id == "flea_rack"):
                callers.append(str(path.relative_to(ROOT)))
    assert callers == ["emulators/stand.py"], callers
