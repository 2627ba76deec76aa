"""Driver for the Galil DMC-40x0 motion controller (the FLEA stand's DMC-4030)."""

from .client import Galil
from .errors import (
    GalilCommandError,
    GalilConnectionError,
    GalilError,
    GalilProtocolError,
    GalilTimeoutError,
)
from .record import AxisRecord, DataRecord, decode_record

__all__ = [
    "AxisRecord",
    "DataRecord",
    "Galil",
    "GalilCommandError",
    "GalilConnectionError",
    "GalilError",
    "GalilProtocolError",
    "GalilTimeoutError",
    "decode_record",
]
