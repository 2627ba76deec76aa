"""The FLEA stand's physics: actuators, coupling, faults, sensors."""

from .faults import ComponentFault, FaultSchedule, SensorFault
from .parameters import StandParameters, load_parameters
from .stand import Stand, flea_stand

__all__ = [
    "ComponentFault",
    "FaultSchedule",
    "SensorFault",
    "Stand",
    "StandParameters",
    "flea_stand",
    "load_parameters",
]
