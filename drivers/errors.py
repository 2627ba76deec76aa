"""One root for every error a driver raises, with the three ways a device conversation fails.

A bridge that stops a stand must tell "the device said no" from "the link is gone" from
"no answer in time" whatever the device: a lost link is worth a reconnect before the safe
stop, a refusal is not. The Galil, DAQ and MAVLink errors each subclass :class:`StandError`
and, where it applies, one of its branches; they keep their own names and fields (the
Galil TC code, the nidaqmx error code) for the callers that know the device.
"""

from __future__ import annotations


class StandError(Exception):
    """Anything a driver reports about the stand's hardware or data sources."""


class DeviceError(StandError):
    """The device answered, and refused or failed the request."""


class ConnectionLost(StandError, ConnectionError):
    """The link to the device is down (refused, reset, closed, unplugged)."""


class DeviceTimeout(StandError, TimeoutError):
    """The device did not answer within the deadline."""
