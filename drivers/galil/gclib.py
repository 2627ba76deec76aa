"""gclib's Python API on the project's own client.

A script written for Galil's ``gclib`` runs against the emulator or a real controller with only its
import line changed (``from drivers.galil import gclib``) and no binary library installed.

The names, arguments, return values and error messages are those of Galil's ``gclib.py``
wrapper (``py()`` with ``GOpen``, ``GCommand``, ``GMotionComplete``, …, and ``GclibError``
carrying gclib's own message text, "question mark returned by controller"). Underneath, every
call is a command of :class:`~drivers.galil.client.Galil` on the same TCP or serial link the
bridge uses, so what works here works there. Where this module and gclib differ, the
docstring of the call says so.
"""

from __future__ import annotations

import contextlib
import re
import time

from . import protocol
from .client import Galil
from .datarecord_stream import DataRecordStream
from .errors import GalilCommandError, GalilConnectionError, GalilTimeoutError
from .link import resolve
from .record import DataRecord

#: gclib's return codes (gclib_errors.h) and the messages ``GError`` gives for them.
G_NO_ERROR = 0
G_TIMEOUT = -1100
G_OPEN_ERROR = -1101
G_COMMAND_CALLED_WITH_ILLEGAL_COMMAND = -1106
G_DATA_RECORD_ERROR = -1107
G_UNSUPPORTED_FUNCTION = -1109
G_ARRAY_NOT_DIMENSIONED = -1200
G_CONNECTION_NOT_ESTABLISHED = -1201
G_ILLEGAL_DATA_IN_PROGRAM = -1202
G_INVALID_PREPROCESSOR_OPTIONS = -1204
G_BAD_RESPONSE_QUESTION_MARK = -10000
G_BAD_VALUE_RANGE = -10002
G_BAD_ADDRESS = -10006
MESSAGES = {
    G_NO_ERROR: "no error",
    G_TIMEOUT: "device timed out",
    G_OPEN_ERROR: "device failed to open",
    G_COMMAND_CALLED_WITH_ILLEGAL_COMMAND: "illegal command passed to command call",
    G_DATA_RECORD_ERROR: "data record error",
    G_UNSUPPORTED_FUNCTION: "function not supported on this communication bus",
    G_ARRAY_NOT_DIMENSIONED: "array not dimensioned on controller or wrong size",
    G_CONNECTION_NOT_ESTABLISHED: "connection to controller not established",
    G_ILLEGAL_DATA_IN_PROGRAM: "illegal ASCII character in program",
    G_INVALID_PREPROCESSOR_OPTIONS: "preprocessor did not recognize options",
    G_BAD_RESPONSE_QUESTION_MARK: "question mark returned by controller",
    G_BAD_VALUE_RANGE: "value passed to function was bad or out of range",
    G_BAD_ADDRESS: "a bad address was specified in open",
}
VERSION = "1.0.0"
#: Commands gclib refuses in GCommand: they have their own calls (GProgramDownload, …).
_ILLEGAL_IN_COMMAND = ("DL", "ED", "QD", "UL")
#: How many array elements one ``MG``/assignment line carries (80-character lines).
_ELEMENTS_PER_LINE = 5
_LISTED_LINE = re.compile(r"^\s*\d+\s?(.*)$")


class GclibError(Exception):
    """A non-zero gclib return code; the message is gclib's text for it."""

    def __init__(self, code: int) -> None:
        super().__init__(MESSAGES.get(code, "gclib unexpected error"))
        self.code = code


def parse_address(address: str) -> tuple[str, dict[str, str]]:
    """Split a gclib address into the host or device and its switches.

    ``"192.168.0.2 --direct -s ALL"``; short forms are mapped to long ones (``-t`` → ``timeout``).
    """
    words = address.split()
    short = {"-a": "address", "-b": "baud", "-c": "command", "-d": "direct", "-s": "subscribe",
             "-t": "timeout", "-u": "unsolicited"}
    flags = {"direct"}
    target, options = "", {}
    i = 0
    while i < len(words):
        word = words[i]
        name = short.get(word) or (word[2:] if word.startswith("--") else None)
        if name is None:
            if target:
                raise GclibError(G_BAD_ADDRESS)
            target = word
        elif name in flags:
            options[name] = "1"
        else:
            if i + 1 >= len(words):
                raise GclibError(G_BAD_ADDRESS)
            i += 1
            options[name] = words[i]
            if name == "address":
                target = words[i]
        i += 1
    if not target:
        raise GclibError(G_BAD_ADDRESS)
    return target, options


class py:  # noqa: N801 - gclib's own class name, so scripts run unchanged
    """One connection to a Galil controller, as ``gclib.py()``."""

    def __init__(self) -> None:
        self._galil: Galil | None = None
        self._address = ""
        self._timeout = 5000
        self._initial_timeout = 5000
        self._subscribe = "NONE"
        self._records: DataRecordStream | None = None

    # -- connection -----------------------------------------------------------------------

    def GOpen(self, address: str) -> None:  # noqa: N802 - gclib's names throughout
        """Open ``address``, a gclib address string.

        An IP (``:port`` or ``--p1 port`` for another port than 23), a serial device with
        ``--baud``, switches ``--timeout``, ``--subscribe`` (MG routes unsolicited messages to this
        connection; DR allows GRecord(1)), ``--direct`` (always: there is no gcaps server here).
        ``--command UDP`` is refused.
        """
        target, options = parse_address(address)
        if options.get("command", "TCP").upper() != "TCP":
            raise GclibError(G_BAD_ADDRESS)
        if "p1" in options and ":" not in target and not target.startswith("/"):
            target = f"{target}:{options['p1']}"
        try:
            spec = resolve(target)
            timeout = int(options.get("timeout", 5000))
        except ValueError:
            raise GclibError(G_BAD_ADDRESS) from None
        if spec.is_serial and options.get("baud", "115200") != "115200":
            raise GclibError(G_BAD_VALUE_RANGE)  # the DMC-40x0 main port runs at 115200
        self.GClose()
        try:
            self._galil = Galil(spec, timeout=timeout / 1000.0)
        except GalilConnectionError:
            raise GclibError(G_OPEN_ERROR) from None
        self._address, self._timeout = target, timeout
        self._initial_timeout = timeout
        self._subscribe = options.get("subscribe", "NONE").upper()
        try:
            self._galil.revision()
            if self._subscribe in ("MG", "ALL"):
                self._galil.command("CW1" if spec.is_serial else "CW1;CFI")
        except (GalilCommandError, GalilTimeoutError, GalilConnectionError):
            self.GClose()
            raise GclibError(G_OPEN_ERROR) from None

    def GClose(self) -> None:  # noqa: N802
        """Close the connection and any record stream it started."""
        if self._records is not None:
            self._records.close()
            self._records = None
        if self._galil is not None:
            self._galil.close()
            self._galil = None

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # a destructor must not raise at exit
            self.GClose()

    def _link(self) -> Galil:
        if self._galil is None:
            raise GclibError(G_CONNECTION_NOT_ESTABLISHED)
        return self._galil

    def _replies(self, text: str) -> list[protocol.Reply]:
        try:
            return self._link().replies(text, self._timeout / 1000.0)
        except GalilTimeoutError:
            raise GclibError(G_TIMEOUT) from None
        except GalilConnectionError:
            raise GclibError(G_CONNECTION_NOT_ESTABLISHED) from None

    # -- commands -----------------------------------------------------------------------

    def GCommand(self, command: str) -> str:  # noqa: N802
        r"""One command-and-response transaction; the response trimmed of its frame.

        The trailing ``\r\n:`` and the leading space go. A ``?`` raises GclibError; ask ``TC1``
        for the reason, as with gclib (nothing here reads TC before the script does).
        """
        if command.strip()[:2].upper() in _ILLEGAL_IN_COMMAND:
            raise GclibError(G_COMMAND_CALLED_WITH_ILLEGAL_COMMAND)
        replies = self._replies(command)
        if any(not r.ok for r in replies):
            raise GclibError(G_BAD_RESPONSE_QUESTION_MARK)
        return "\r\n".join(r.text for r in replies if r.text).strip()

    def GTimeout(self, timeout: int) -> None:  # noqa: N802
        """Set the timeout in ms; -1 restores the one GOpen was given."""
        self._link()
        self._timeout = self._initial_timeout if timeout == -1 else int(timeout)

    @property
    def timeout(self) -> int:
        """The timeout in ms (gclib's ``--timeout``)."""
        return self._timeout

    @timeout.setter
    def timeout(self, value: int) -> None:
        self.GTimeout(value)

    def GVersion(self) -> str:  # noqa: N802
        """The library's version string, as gclib's GVersion returns one."""
        return f"py.{VERSION} (flea-hil-bridge gclib-compatible, no native library)"

    def GInfo(self) -> str:  # noqa: N802
        """``address, revision, serial number`` as gclib gives it."""
        g = self._link()
        revision = self.GCommand("\x12\x16")
        serial = self.GCommand("MG{Z10.0} _BN")
        return f"{self._address}, {revision or g.revision()}, {serial}"

    def GSleep(self, ms: int) -> None:  # noqa: N802
        """Sleep ``ms`` milliseconds (gclib's GSleep)."""
        time.sleep(ms / 1000.0)

    def GMotionComplete(self, axes: str) -> None:  # noqa: N802
        """Block until every named axis has ended its profile.

        ``MG _BGm`` is polled, as gclib's own implementation does.
        """
        for axis in axes.replace(",", "").replace(" ", "").upper() or "A":
            while float(self.GCommand(f"MG _BG{axis}")) != 0:
                time.sleep(0.01)

    # -- programs and arrays --------------------------------------------------------------

    def GProgramDownload(self, program: str, preprocessor: str = "") -> None:  # noqa: N802
        r"""Download a program (lines separated by ``\n`` or ``\r\n``).

        The preprocessor's compression (``--max``) is not done: a line past 80 characters is the
        controller's error, as without a preprocessor.
        """
        if preprocessor.strip() and not preprocessor.strip().startswith("--max"):
            raise GclibError(G_INVALID_PREPROCESSOR_OPTIONS)
        text = program.replace("\r\n", "\n").replace("\r", "\n")
        if "\\" in text or not text.isascii():
            raise GclibError(G_ILLEGAL_DATA_IN_PROGRAM)
        try:
            self._link().download(text or "'", timeout=max(self._timeout / 1000.0, 10.0))
        except GalilCommandError:
            raise GclibError(G_BAD_RESPONSE_QUESTION_MARK) from None
        except GalilTimeoutError:
            raise GclibError(G_TIMEOUT) from None

    def GProgramUpload(self) -> str:  # noqa: N802
        """The program in the controller, without its line numbers.

        Read with ``LS``: the controller's UL framing is not needed for that.
        """
        listing = self.GCommand("LS")
        lines = [_LISTED_LINE.match(line) for line in listing.split("\r\n") if line.strip()]
        return "\r\n".join(m.group(1) for m in lines if m) + ("\r\n" if lines else "")

    def _array_size(self, name: str) -> int:
        try:
            return int(float(self.GCommand(f"MG {name}[-1]")))
        except GclibError:
            raise GclibError(G_ARRAY_NOT_DIMENSIONED) from None

    def _span(self, name: str, first: int, last: int) -> range:
        size = self._array_size(name)
        first = 0 if first < 0 else first
        last = size - 1 if last < 0 else last
        if not 0 <= first <= last < size:
            raise GclibError(G_ARRAY_NOT_DIMENSIONED)
        return range(first, last + 1)

    def GArrayDownload(self, name: str, first: int, last: int,  # noqa: N802
                       array_data) -> None:
        """Write ``array_data`` into ``name[first..last]``.

        First/last −1: the whole array. A few ``name[i]=v`` assignments go per command line.
        """
        span = self._span(name, first, last)
        values = list(array_data)
        if len(values) > len(span):
            raise GclibError(G_ARRAY_NOT_DIMENSIONED)
        for start in range(0, len(values), _ELEMENTS_PER_LINE):
            line = ";".join(f"{name}[{span[start + j]}]={_number(v)}"
                            for j, v in enumerate(values[start:start + _ELEMENTS_PER_LINE]))
            self.GCommand(line)

    def GArrayUpload(self, name: str, first: int, last: int) -> list[float]:  # noqa: N802
        """``name[first..last]`` as floats (first/last −1: the whole array)."""
        out: list[float] = []
        span = self._span(name, first, last)
        for start in range(0, len(span), _ELEMENTS_PER_LINE):
            chunk = span[start:start + _ELEMENTS_PER_LINE]
            text = self.GCommand("MG " + ",".join(f"{name}[{i}]" for i in chunk))
            out += [float(t) for t in text.split()]
        return out

    # -- records, messages, interrupts ------------------------------------------------------

    def GRecord(self, method: int = 0) -> DataRecord:  # noqa: N802
        """A data record, by QR or from a DR stream.

        Method 0 asks ``QR``; method 1 (``--subscribe DR`` or ``ALL``) takes the next record of a
        ``DR`` stream to a UDP handle of this connection, started at the first call. Returns the
        project's :class:`DataRecord` (its fields carry the record's names), not gclib's C union.
        """
        g = self._link()
        try:
            if method == 0:
                return g.data_record(self._timeout / 1000.0)
            if self._subscribe not in ("DR", "ALL") or g.spec.host is None:
                raise GclibError(G_DATA_RECORD_ERROR)
            if self._records is None:
                self._records = g.data_record_stream(samples=8, background=False)
            deadline = time.monotonic() + self._timeout / 1000.0
            while time.monotonic() < deadline:
                got = self._records.read_records()
                if got:
                    return got[-1]
                time.sleep(0.002)
            raise GclibError(G_TIMEOUT)
        except GalilTimeoutError:
            raise GclibError(G_TIMEOUT) from None
        except GalilCommandError:
            raise GclibError(G_DATA_RECORD_ERROR) from None

    def GMessage(self) -> str:  # noqa: N802
        r"""Unsolicited messages received so far (program ``MG`` output).

        Each line is ended by ``\r\n``; empty when there are none (``--subscribe MG`` or ``ALL``
        routes them to this connection).
        """
        lines = self._link().messages(timeout=0.0)
        return "".join(line + "\r\n" for line in lines)

    def GInterrupt(self) -> int:  # noqa: N802
        """Not supported: the emulator has no event interrupts (EI, UI).

        The bridge does not route them from a real controller either.
        """
        self._link()
        raise GclibError(G_UNSUPPORTED_FUNCTION)


def _number(value) -> str:
    """A value as gclib sends it: integers as such, others to four decimals."""
    v = float(value)
    return str(int(v)) if v.is_integer() else f"{v:.4f}"
