"""Load the emulators' compiled code before a real-time clock starts.

The servo, the stand physics, the sensor readings, the card's codes and the records are
numba-compiled (cached on disk after the first run). The first call of compiled code in a
process still costs about half a second (numba's start-up, then each function's cache),
which in real time is half a second of servo samples the controller would owe at once.
:func:`warm_up` makes those first calls on a throwaway stand, through the same code the
emulators run, so every function is loaded with the argument types it will meet.
"""

from __future__ import annotations

import itertools
import os

import can

from drivers.ni6259 import frames

_channels = itertools.count()


def warm_up() -> None:
    """50 ms of a throwaway Galil and stand with DR records, sampled by both cards."""
    from .galil import DMC4030, BuiltinAxisPlant, Port
    from .stand import EmulatedStand

    emulated = EmulatedStand(faults=[{"kind": "jam", "onset": 0.0}], galil=None,
                             channel=f"warm-up-{os.getpid()}-{next(_channels)}")
    stand, rack = emulated.plant, emulated.rack
    try:
        for card in rack.cards:  # every wired channel, sampling from the stand's start
            message = can.Message(arbitration_id=card.base + frames.CONFIG, is_fd=True,
                                  is_extended_id=False)
            for body in [frames.config(frames.RESET)] + [
                    frames.add_ai(ai, 0, 0) for ai in sorted(card.wiring.wires)] + [
                    frames.timing(1000.0, 0), frames.config(frames.START)]:
                message.data = bytearray(body)
                message.dlc = len(body)
                card.on_message(message)
        for plant in (stand, BuiltinAxisPlant()):
            controller = DMC4030(plant=plant)
            port = Port("udp", push=lambda data: None)
            controller.open_handle(port)
            controller.dr_samples, controller.dr_handle = 2, port.handle
            controller.full_record()
            controller.advance_to(0.05)
            # the commands that reach the servo's functions from Python (SH, BG, ST, AB,
            # MO, the status queries)
            controller.receive(b"SH;PTA=1;PAA=100;PRB=50;BGB;ST;AB1;MO;TS;TB;SC;QR\r", port)
        rack.advance_to(stand.t)
    finally:
        emulated.close()
