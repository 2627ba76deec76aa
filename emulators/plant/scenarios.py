"""Fault scenarios as TOML files: the shipped ones by name, or any file by path."""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

from .faults import FaultSchedule

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def shipped() -> list[str]:
    """Names of the scenarios shipped with the package."""
    folder = resources.files("emulators.plant").joinpath("data/scenarios")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_faults(name_or_path: str | Path) -> FaultSchedule:
    """A scenario's ``[[fault]]`` tables; a shipped name (``"spall"``) or a file path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.exists():
        text = path.read_text()
        where = str(path)
    else:
        ref = resources.files("emulators.plant").joinpath(f"data/scenarios/{name_or_path}.toml")
        if not ref.is_file():
            raise FileNotFoundError(
                f"no scenario {name_or_path!r}: give a .toml path or one of {shipped()}")
        text = ref.read_text()
        where = str(name_or_path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{where}: not valid TOML ({exc})") from None
    try:
        return FaultSchedule.from_table(data.get("fault", []))
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
