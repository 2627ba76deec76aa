"""The DMC-4030 as a model: what it is, its parameters and its :class:`Port`.

What it is: name, firmware, axes. The :class:`Port` is what a connection reaches it through. This is
the vocabulary the controller, its command table and its servers share, kept apart so that none of
them imports another to learn it.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

MODEL = "DMC4030"
FIRMWARE = "Rev 1.2h"
N_AXES = 3
AXES = "ABC"
#: A handler's way of saying "answer nothing now" (DL waits for its terminator).
NO_REPLY = object()


def load_parameters() -> dict[str, dict]:
    """The axis parameters' table (``parameters.toml``)."""
    text = resources.files("emulators.galil").joinpath("parameters.toml").read_text("utf-8")
    return tomllib.loads(text)


PARAMETERS = load_parameters()


def load_command_set() -> dict[str, dict]:
    """The DMC-40x0 mnemonics and how the emulator treats each (``command_set.toml``)."""
    text = resources.files("emulators.galil").joinpath("command_set.toml").read_text("utf-8")
    return tomllib.loads(text)["commands"]


COMMAND_SET = load_command_set()


@dataclass(eq=False)
class Port:
    """One way into the controller: an Ethernet handle, the serial port, or in-process.

    ``push`` delivers bytes the controller emits on its own (unsolicited messages, DR
    records); it must never block the servo loop.
    """

    kind: str  # "tcp", "udp", "serial", "local"
    handle: int | None = None  # 0–7 = A–H for Ethernet
    push: Callable[[bytes], None] = lambda data: None
    peer: tuple[str, int] = ("127.0.0.1", 0)
    local_port: int = 23
    echo: bool = False
    buffer: bytearray = field(default_factory=bytearray)
    overflow: bool = False
    #: the instruction being assembled is inside a ``"`` string, or is a ``'`` comment:
    #: a ``;`` there is text, not a terminator
    quoted: bool = False
    comment: bool = False
    download: list[str] | None = None  # lines of a DL in progress
    download_error: int = 0  # the TC code a DL in progress will end with (0: none yet)
    closed: bool = False
    #: time.monotonic() of the last bytes from the peer (the server's idle-handle rule)
    last_heard: float = field(default_factory=time.monotonic)

    @property
    def letter(self) -> str:
        """The handle's letter (``A``–``H``), ``S`` for the serial port."""
        return "ABCDEFGH"[self.handle] if self.handle is not None else "S"
