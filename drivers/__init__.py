"""Drivers: talk to the stand's hardware, real or emulated, over real links.

This package imports nothing from ``emulators``, ``hil`` or ``reasoning``. It owns the
wire-format codecs (the Galil replies and data record, the DAQ CAN framing, the MAVLink
field mapping), the stream types and the clocks that the other packages share.
"""
