"""A command table filled by a decorator: ``@command("SH")`` puts the handler under its mnemonics.

Shared by the command table and the modules whose handlers it merges, so none of them needs another
to register.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

H = TypeVar("H", bound=Callable)


def registrar(table: dict[str, H]) -> Callable[..., Callable[[H], H]]:
    """The decorator factory that registers handlers into ``table``."""

    def command(*names: str) -> Callable[[H], H]:
        def register(fn: H) -> H:
            for name in names:
                table[name] = fn
            return fn

        return register

    return command
