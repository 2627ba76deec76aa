"""``hil demo`` as far as the project reaches today: the emulated DMC-4030 in lockstep.

It starts the controller emulator on a loopback TCP port, connects the driver to it exactly
as to a real controller, and streams a 0.25 Hz sine (the paper's profile shape) to axis A in
position-tracking mode at 100 Hz for 20 s of stand time, reading the data record after every
setpoint. It prints the tracking error it measured. The stand physics, the DAQ, recording,
diagnosis and prognosis join this command as their issues land.
"""

from __future__ import annotations

import math

from drivers.clock import LockstepClock
from drivers.galil import Galil
from emulators.galil import DMC4030, GalilServer

SETPOINT_RATE = 100.0  # Hz
AMPLITUDE = 20000  # counts (40 000 peak to peak)
FREQUENCY = 0.25  # Hz


def run(duration: float = 20.0) -> dict[str, float]:
    controller = DMC4030()
    clock = LockstepClock()
    clock.attach(controller)
    with GalilServer(controller) as server, Galil.open(server.url) as galil:
        galil.command("SH;ACA=2048000;DCA=2048000;SPA=200000;PTA=1")
        errors = []
        n = int(duration * SETPOINT_RATE)
        for k in range(1, n + 1):
            t = k / SETPOINT_RATE
            target = round(AMPLITUDE * math.sin(2 * math.pi * FREQUENCY * t))
            galil.command(f"PAA={target}")
            clock.sleep_until(t)
            rec = galil.data_record()
            if t > 1.0:  # after the first second the tracking loop is in steady state
                errors.append(target - rec.axes["A"].motor_position)
        galil.command("STA")
    rms = math.sqrt(sum(e * e for e in errors) / len(errors))
    return {"setpoints": n, "rms_error_counts": rms,
            "max_error_counts": float(max(abs(e) for e in errors))}


def main() -> int:
    print(__doc__.strip().splitlines()[0])
    figures = run()
    print(f"{figures['setpoints']} setpoints sent over TCP; tracking error after 1 s: "
          f"RMS {figures['rms_error_counts']:.1f} counts, max {figures['max_error_counts']:.0f}")
    print("not yet in the demo: stand physics, NI-6259 DAQ, TDMS recording, diagnosis, prognosis")
    return 0
