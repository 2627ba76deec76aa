"""A Galil DMC-4030 in software: command interpreter, profiler, servo, and its links."""

from .dmc4030 import DMC4030
from .model import Port
from .plant import AxisMechanics, AxisPlant, BuiltinAxisPlant
from .server import GalilServer, LocalLink, PtyServer

__all__ = [
    "DMC4030",
    "AxisMechanics",
    "AxisPlant",
    "BuiltinAxisPlant",
    "GalilServer",
    "LocalLink",
    "Port",
    "PtyServer",
]
