"""Calibration runs of the stand against the paper's Section VIII figures.

The run-to-failure profile: a sine of 80 mm peak to peak at 0.25 Hz for 30 s, then 15 s of
cooldown, repeated; the load actuator holds a constant force while the test actuator moves
and lets go during cooldown. A jam on the faulty actuator heats it until the winding
insulation gives out. The paper reports failure at 24.6 min (+40 lb push), 9.73 min (+50 lb)
and 17.8 min (−50 lb pull), and a housing near 85 °C at the end, with a nominal actuator
settling near 40 °C.

The run here drives the DMC-4030 emulator in-process (its interpreter, profiler and servo,
position tracking at 100 Hz) with the bridge's own profile and force loop
(:class:`hil.profiles.Profile`, :class:`hil.force_loop.ForceLoop`): the same physics and the
same control the bridge drives over its links, without the link cost.
``python -m hil.calibration`` prints the figures for the shipped parameters.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

from emulators.plant import FaultSchedule, Stand, load_parameters

from .force_loop import ForceLoop
from .profiles import Profile

LB = 4.4482216  # N per pound-force
SETPOINT_RATE = 100.0  # Hz
MOTION, COOLDOWN = 30.0, 15.0  # s
AMPLITUDE = 0.040  # m (80 mm peak to peak)
FREQUENCY = 0.25  # Hz
#: The paper's failure times, minutes.
PAPER_FAILURE_MIN = {40.0: 24.6, 50.0: 9.73, -50.0: 17.8}
#: The jam of the paper's run-to-failure experiments, as a scenario entry.
RTF_JAM = {"kind": "jam", "actuator": "faulty", "onset": 0.0, "magnitude": 1.0,
           "growth": 0.0}


@dataclass
class RunResult:
    failed_at: float | None  # s
    housing_peak: float  # °C
    housing_at_end: float
    nominal_housing: float  # the uncoupled-at-the-time nominal actuator, last cycle mean
    cycles: list[tuple[float, float, float]] = field(default_factory=list)  # t, T_h, T_w


def run_to_failure(load_lb: float, seed: int | None = 0, actuator: str = "faulty",
                   jam: dict | None = None, max_minutes: float = 40.0,
                   stand: Stand | None = None) -> RunResult:
    """Drive ``actuator`` through the run-to-failure profile under ``load_lb`` until failure."""
    from emulators.galil import LocalLink
    from emulators.stand import EmulatedStand

    faults = FaultSchedule.from_table([RTF_JAM] if jam is None else [jam])
    emulated = EmulatedStand(seed or 0, faults, galil=None, cards=False,
                             plant=stand or Stand(load_parameters(seed=seed), faults,
                                                  seed=seed or 0))
    stand, ctl = emulated.plant, emulated.controller
    link = LocalLink(ctl)
    axis = "A" if actuator == "nominal" else "B"
    counts_per_m = stand.params.faulty.counts_per_rev / stand.params.faulty.lead
    send = link.command
    send("KPA=12;KDA=80;KIA=0.5;KPB=12;KDB=80;KIB=0.5")
    send("ACA=4000000;DCA=4000000;SPA=400000;ACB=4000000;DCB=4000000;SPB=400000")
    send("KPC=0;KDC=0;KIC=0;SH;PTA=1;PTB=1")
    coupling = stand.params.coupling
    send(f"SB {coupling.nominal_output if axis == 'A' else coupling.faulty_output}")
    load = stand.load
    volts_per_newton = load.metres_per_rad / (load.p.efficiency * load.p.torque_constant
                                              * load.p.amplifier_gain)
    dt = 1.0 / SETPOINT_RATE
    profile = Profile("sine", AMPLITUDE, FREQUENCY, motion=MOTION, cooldown=COOLDOWN,
                      load=load_lb * LB, duration=max_minutes * 60.0)
    loop = ForceLoop(volts_per_newton, dt)
    t = 0.0
    result = RunResult(None, stand.params.ambient_temperature, 0.0, 0.0)
    test = stand.actuators[0 if axis == "A" else 1]
    while t < profile.duration:
        phase = t % (MOTION + COOLDOWN)
        send(f"PA{axis}={round(profile.position(t) * counts_per_m)}")
        send(f"OFC={loop.command(profile.force(t), stand.force):.4f}")
        t += dt
        ctl.advance_to(t)
        if abs(phase - (MOTION + COOLDOWN - dt)) < dt / 2:
            result.cycles.append((t, test.t_housing, test.t_winding))
            result.nominal_housing = stand.nominal.t_housing
        result.housing_peak = max(result.housing_peak, test.t_housing)
        if test.motor_failed:
            result.failed_at = t
            break
    result.housing_at_end = test.t_housing
    return result


def main() -> int:
    for load_lb, minutes in PAPER_FAILURE_MIN.items():
        r = run_to_failure(load_lb, max_minutes=minutes * 2)
        got = "no failure" if r.failed_at is None else f"{r.failed_at / 60:.2f} min"
        print(f"{load_lb:+.0f} lb: failed at {got} (paper {minutes} min), "
              f"housing at end {r.housing_at_end:.1f} °C, peak {r.housing_peak:.1f} °C")
    nominal = run_to_failure(50.0, actuator="nominal", jam={"kind": "jam", "actuator": "faulty",
                                                              "onset": 1e9}, max_minutes=30)
    print(f"nominal under +50 lb: housing {nominal.housing_at_end:.1f} °C after 30 min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
