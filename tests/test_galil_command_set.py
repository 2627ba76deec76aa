"""The DMC-40x0 command set as data: every mnemonic of the table is either carried out or
refused as the table says, and the README's list is the table's own."""

from __future__ import annotations

from pathlib import Path

import pytest

from emulators.galil import DMC4030, LocalLink
from emulators.galil.command_set import BEGIN, END, markdown
from emulators.galil.commands import HANDLERS
from emulators.galil.model import COMMAND_SET, PARAMETERS

README = Path(__file__).resolve().parent.parent / "README.md"


def test_every_implemented_mnemonic_is_in_the_table_as_emulated() -> None:
    implemented = set(HANDLERS) | set(PARAMETERS)
    assert implemented <= set(COMMAND_SET)
    emulated = {k for k, v in COMMAND_SET.items() if v["status"] == "emulated"}
    assert emulated == implemented


@pytest.mark.parametrize("mnemonic", sorted(k for k, v in COMMAND_SET.items()
                                            if v["status"] != "emulated"))
def test_what_is_not_emulated_is_refused_with_its_code(mnemonic: str) -> None:
    link = LocalLink(DMC4030())
    assert link.command(f"{mnemonic} 1") == b"?"
    code = 2 if COMMAND_SET[mnemonic]["status"] == "program" else 1
    assert link.command("TC") == f" {code}\r\n:".encode()
    assert link.command(f"{mnemonic}A=?") == b"?"  # and never read back as a variable


def test_every_refusal_says_why() -> None:
    for k, v in COMMAND_SET.items():
        assert v["status"] in ("emulated", "program", "refused"), k
        assert v["what"], k
        assert (v["status"] == "refused") == bool(v.get("why")), k


def test_the_readme_lists_the_table() -> None:
    text = README.read_text()
    block = text[text.index(BEGIN):text.index(END) + len(END)]
    assert block == markdown()
