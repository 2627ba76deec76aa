"""Flights in, as one aircraft-state stream.

MAVLink tlogs, ArduPilot DataFlash logs (binary and text), PX4 ULogs and live MAVLink over UDP.
"""

from .log import AircraftLog, LogReport, MavlinkSourceError
from .reader import read_log
from .state import STATE_CHANNELS

__all__ = ["STATE_CHANNELS", "AircraftLog", "LogReport", "MavlinkSourceError", "read_log"]
