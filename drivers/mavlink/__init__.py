"""MAVLink in: tlogs, ArduPilot DataFlash logs and live UDP, as an aircraft-state stream."""

from .reader import AircraftLog, LogReport, MavlinkSourceError, read_log
from .state import STATE_CHANNELS

__all__ = ["STATE_CHANNELS", "AircraftLog", "LogReport", "MavlinkSourceError", "read_log"]
