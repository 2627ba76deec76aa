"""What reading a flight gives, whatever its format.

The aircraft-state block, the vehicle's parameters, and the read report (what was read, what was
missing).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import StandError
from ..streams import SampleBlock
from .state import N_SERVOS, STATE_CHANNELS, STATE_UNITS, StateBuilder


class MavlinkSourceError(StandError):
    """A log or link that cannot be read at all; the message names it and says why."""


@dataclass
class LogReport:
    """What a read found: messages, bad data, what was missing and what was assumed."""
    source: str
    messages: int = 0
    bad_data: int = 0
    bytes_read: int = 0
    size: int = 0
    recovered_messages: int = 0
    notes: list[str] = field(default_factory=list)
    range_failures: dict[str, int] = field(default_factory=dict)
    #: servo outputs that carried a value (1-based), and the inputs the log never gave
    servo_channels: list[int] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    other_heartbeats: int = 0

    def as_dict(self) -> dict:
        """The report as a plain dict (for JSON output)."""
        return dict(self.__dict__)

    def conclude(self, sb: StateBuilder) -> None:
        """What the state builder saw: range failures, servo channels, missing inputs."""
        self.range_failures = dict(sb.range_failures)
        self.other_heartbeats = sb.other_heartbeats
        if not sb.rows:
            return
        data = np.array([r[1] for r in sb.rows], dtype=float)
        self.servo_channels = [i + 1 for i in range(N_SERVOS)
                               if np.isfinite(data[:, i]).any()]
        inputs = ("airspeed", "press_abs", "nz")
        self.missing = [m for m in self.missing if m not in inputs] + [
            name for name in inputs if not np.isfinite(data[:, STATE_CHANNELS.index(name)]).any()]


@dataclass
class AircraftLog:
    """One flight: its aircraft-state block, the vehicle's parameters and the read report."""
    state: SampleBlock | None
    params: dict[str, float]
    report: LogReport


def state_block(sb: StateBuilder, stream: str) -> SampleBlock | None:
    """The builder's rows as one aircraft-state block in vehicle-time order; None if empty."""
    if not sb.rows:
        return None
    rows = sorted(sb.rows, key=lambda r: r[0])  # vehicle time, not arrival order
    t = np.array([r[0] for r in rows])
    data = np.array([r[1] for r in rows], dtype=float)
    return SampleBlock(stream, float(t[0]), None, STATE_CHANNELS, STATE_UNITS, data, t)
