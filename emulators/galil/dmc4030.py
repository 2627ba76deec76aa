"""The DMC-4030 as its users build it: the controller with the shipped command table.

The controller (:mod:`.controller`) and the table (:mod:`.commands`) are built apart and
meet here, so neither imports the other: the table knows the controller it acts on, and the
controller only calls whatever table it was handed.
"""

from __future__ import annotations

from .commands import execute
from .controller import Controller
from .plant import AxisPlant


class DMC4030(Controller):
    """A Galil DMC-4030 in software, with its shipped command table.

    ``plant``: what its axes drive; the built-in axis model by default.
    """

    def __init__(self, plant: AxisPlant | None = None, serial_number: int = 4030) -> None:
        super().__init__(execute, plant, serial_number)
