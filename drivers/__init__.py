"""Drivers: talk to the stand's hardware, real or emulated, over real links.

This package imports nothing from ``emulators``, ``hil`` or ``reasoning``. It owns the
wire-format codecs (the Galil replies and data record, the DAQ CAN framing, the MAVLink
field mapping), the stream types and the clocks that the other packages share.
"""


def warm_up() -> None:
    """Load the drivers' compiled codecs before a real-time loop starts.

    See :func:`drivers.ni6259.frames.warm_up`.
    """
    from .galil import datarecord_stream
    from .ni6259 import frames, thermocouple

    frames.warm_up()
    thermocouple.warm_up()
    datarecord_stream.warm_up()
