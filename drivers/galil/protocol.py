r"""The Galil ASCII wire format, shared by the driver and the emulator (one definition).

Host → controller: ASCII instructions, each ended by ``;`` or CR (the manuals: "a semicolon or
carriage return terminates the instruction"); LF is ignored, so CR LF ends one instruction.
Controller → host, per command: ``:`` (accepted), ``?`` (rejected, ask ``TC1``), or data then
``\r\n:``. Unsolicited output (program ``MG``, program errors) carries the high bit of every
byte when ``CW1`` is set, which is how a host tells it apart from replies on the same socket.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from importlib import resources

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

CR = b"\r"
OK = b":"
REJECT = b"?"
DATA_END = b"\r\n:"
#: ``^R^V``: the two control characters that ask for the firmware revision.
REVISION_REQUEST = b"\x12\x16"
#: The controller's command-line buffer (longer lines are refused).
MAX_LINE = 80


def _load_codes() -> dict[int, str]:
    text = resources.files("drivers.galil").joinpath("data/tc_codes.toml").read_text("utf-8")
    return {int(k): v for k, v in tomllib.loads(text)["codes"].items()}


#: TC code → message, from the Galil Command Reference TC table.
TC_MESSAGES: dict[int, str] = _load_codes()


def split_commands(line: str) -> list[str]:
    """Split one command line into its instructions, the way the controller cuts them.

    A ``;`` ends an instruction, except inside double quotes (``MG "a;b"`` stays whole) and
    in a ``'`` comment, which runs to the end of the line. Empty instructions are kept:
    the controller answers each one (``TPA;`` then CR is two instructions, two replies).
    """
    if '"' not in line and "'" not in line:
        return line.split(";")
    parts: list[str] = []
    start = 0
    quoted = False
    for i, ch in enumerate(line):
        if ch == '"':
            quoted = not quoted
        elif quoted:
            continue
        elif ch == "'" and not line[start:i].strip():
            break  # a comment: the rest of the line is this one instruction
        elif ch == ";":
            parts.append(line[start:i])
            start = i + 1
    parts.append(line[start:])
    return parts


def count_replies(line: str) -> int:
    """How many terminators (``:`` or ``?``) a command line ended by CR earns.

    One per instruction, empty ones included: every ``;`` and the CR each end one, so
    ``TPA;`` earns two (its data, then the ``:`` of the empty instruction before the CR),
    which is the count EPICS's driver keeps (``;`` + 1).
    """
    return len(split_commands(line))


@dataclass(frozen=True)
class Reply:
    r"""One command's reply: ``ok`` False for ``?``; ``text`` without the ``\r\n:`` frame."""

    ok: bool
    text: str


class ReplyFramer:
    r"""Incremental parser of what a controller sends: replies and unsolicited lines.

    Bytes with the high bit set are unsolicited (``CW1``); they are stripped of the bit and
    collected into lines. The rest is cut into replies: a reply ends at a ``:`` or ``?`` that
    starts it, or at ``:`` right after ``\r\n`` (so a ``:`` inside ``MG`` text is data).
    """

    def __init__(self) -> None:
        self._reply = bytearray()
        self._unsolicited = bytearray()
        self.replies: list[Reply] = []
        self.messages: list[str] = []

    @property
    def partial(self) -> bytes:
        """The bytes of a reply not yet ended by ``:`` or ``?``."""
        return bytes(self._reply)

    def feed(self, data: bytes) -> None:
        """Take bytes from the link: replies, and unsolicited messages (high bit set) apart."""
        if not data.isascii():
            solicited = bytearray()
            for b in data:
                if b & 0x80:
                    self._unsolicited.append(b & 0x7F)
                else:
                    solicited.append(b)
            self._collect_messages()
            data = bytes(solicited)
        self._reply += data
        self._cut()

    def _collect_messages(self) -> None:
        while True:
            nl = self._unsolicited.find(b"\n")
            if nl < 0:
                return
            line = self._unsolicited[:nl].rstrip(b"\r")
            del self._unsolicited[: nl + 1]
            self.messages.append(line.decode("ascii", "replace"))

    def _cut(self) -> None:
        buf = self._reply
        while buf:
            first = buf[0]
            if first == 0x3A or first == 0x3F:  # ':' or '?'
                self.replies.append(Reply(first == 0x3A, ""))
                del buf[:1]
                continue
            end = buf.find(DATA_END)
            if end < 0:
                return
            self.replies.append(Reply(True, buf[:end].decode("ascii", "replace")))
            del buf[: end + 3]


def parse_number(token: str) -> float:
    """A number as the controller prints it: decimal (`` 12.5000``) or hex (``$FFFFF6``)."""
    token = token.strip()
    if token.startswith("$"):
        digits = token[1:]
        value = int(digits, 16)
        bits = 4 * len(digits)
        if value >= 1 << (bits - 1):  # two's complement at the printed width
            value -= 1 << bits
        return float(value)
    return float(token)


def parse_values(text: str) -> list[float]:
    """Comma-separated multi-axis values (``TP`` → `` 0, 10,-5``)."""
    return [parse_number(t) for t in text.split(",") if t.strip()]
