"""Typed errors of the Galil driver.

One root (:class:`GalilError`) so a caller can catch the controller as a whole, and a leaf per
way a conversation fails: the controller said ``?`` (with its TC code), the link died, or the
controller did not finish a reply before the deadline.
"""

from __future__ import annotations

from ..errors import ConnectionLost, DeviceError, DeviceTimeout, StandError


class GalilError(StandError):
    """Anything that went wrong talking to a Galil controller."""


class GalilCommandError(GalilError, DeviceError):
    """The controller answered ``?``; ``code`` and ``message`` come from ``TC1``."""

    def __init__(self, code: int, message: str, command: str) -> None:
        self.code = code
        self.message = message
        self.command = command
        super().__init__(f"{command!r} rejected: TC {code} {message}")


class GalilConnectionError(GalilError, ConnectionLost):
    """The link is down (refused, reset, closed, unplugged). ``reconnect()`` may recover it."""


class GalilTimeoutError(GalilError, DeviceTimeout):
    """No complete reply before the deadline; the partial reply is kept for the report."""

    def __init__(self, command: str, timeout: float, partial: bytes) -> None:
        self.command = command
        self.timeout = timeout
        self.partial = partial
        super().__init__(f"{command!r}: no complete reply within {timeout:g} s (got {partial!r})")


class GalilProtocolError(GalilError, DeviceError):
    """Bytes that do not fit the Galil framing (a short data record, a bad header)."""
