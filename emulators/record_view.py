"""Attribute views of a structured-array record, for the classes the compiled code steps.

The servo's axes and the stand's actuators keep their state in numpy records that numba
steps; the command layer and the bridge read and set it by name (``axis.tp``,
``actuator.t_housing``) through these properties.
"""

from __future__ import annotations


def record_field(name: str, what: str) -> property:
    """A property reading and writing field ``name`` of ``self._state`` as a Python value."""

    def get(self):
        return self._state[name].item()

    def put(self, value) -> None:
        self._state[name] = value

    return property(get, put, doc=f"``{name}`` of {what}")
