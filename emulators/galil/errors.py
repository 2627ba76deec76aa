"""The exception the emulator's interpreter raises to answer ``?`` with a TC code."""

from __future__ import annotations

from drivers.galil.protocol import TC_MESSAGES


class CommandRejected(Exception):
    """A command the controller refuses; ``code`` is what ``TC`` will then report."""

    def __init__(self, code: int) -> None:
        if code not in TC_MESSAGES:
            raise ValueError(f"no TC code {code}")
        self.code = code
        super().__init__(f"TC {code} {TC_MESSAGES[code]}")
