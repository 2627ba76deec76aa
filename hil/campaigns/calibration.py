"""Calibration runs of the stand against the paper's Section VIII figures.

The run-to-failure profile: a sine of 80 mm peak to peak at 0.25 Hz for 30 s, then 15 s of
cooldown, repeated; the load actuator holds a constant force while the test actuator moves
and lets go during cooldown. A jam on the faulty actuator heats it until the winding
insulation gives out. The paper reports failure at 24.6 min (+40 lb push), 9.73 min (+50 lb)
and 17.8 min (−50 lb pull), and a housing near 85 °C at the end, with a nominal actuator
settling near 40 °C.

The run here drives the DMC-4030 emulator in-process (its interpreter, profiler and servo,
position tracking at 100 Hz) with the bridge's own profile and force loop
(:class:`hil.stand.profiles.Profile`, :class:`hil.stand.force_loop.ForceLoop`): the same
physics and the same control the bridge drives over its links, without the link cost.
``python -m hil.campaigns.calibration`` prints the figures for the shipped parameters.
"""

from __future__ import annotations

import sys
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from emulators.plant import FaultSchedule, Stand, load_parameters
from hil.scenario.config import default_stand
from hil.stand.force_loop import ForceLoop
from hil.stand.profiles import Profile
from hil.stand.supply import torque_limits

LB = 4.4482216  # N per pound-force
SETPOINT_RATE = 100.0  # Hz
CURRENT_WINDOW = 0.1  # s, the supervisor's averaging window (hil.scenario.config.SafetyLimits)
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
    """One run to failure: when it failed, its temperatures, currents and tracking."""
    failed_at: float | None  # s
    housing_peak: float  # °C
    housing_at_end: float
    nominal_housing: float  # the uncoupled-at-the-time nominal actuator, last cycle mean
    cycles: list[tuple[float, float, float]] = field(default_factory=list)  # t, T_h, T_w
    #: the combined current of the three motors, largest over the supervisor's 0.1 s
    #: window, A (the paper's supply: 6 A), and largest at any control cycle
    peak_current: float = 0.0
    peak_current_instant: float = 0.0
    tracking_max: float = 0.0  # m, the driven actuator's largest position error


def run_to_failure(load_lb: float, seed: int | None = 0, actuator: str = "faulty",
                   jam: dict | None = None, max_minutes: float = 40.0,
                   stand: Stand | None = None,
                   on_cycle: Callable[[float, Stand], None] | None = None,
                   environment: str | None = None) -> RunResult:
    """Drive ``actuator`` through the run-to-failure profile under ``load_lb`` to failure.

    ``on_cycle(t, stand)`` after every control cycle (a prognoser fed as the DAQ would);
    ``environment``: the stand's surroundings (None: clean).
    """
    from emulators.galil import LocalLink
    from emulators.stand import EmulatedStand

    faults = FaultSchedule.from_table([RTF_JAM] if jam is None else [jam])
    emulated = EmulatedStand(seed or 0, faults, galil=None, cards=False,
                             plant=stand or Stand(load_parameters(seed=seed,
                                                                  environment=environment),
                                                  faults, seed=seed or 0))
    stand, ctl = emulated.plant, emulated.controller
    link = LocalLink(ctl)
    axis = "A" if actuator == "nominal" else "B"
    counts_per_m = stand.params.faulty.counts_per_rev / stand.params.faulty.lead
    send = link.command
    bridge = default_stand()  # the bridge's own settings: gains, profiler, TL, scales
    galil = bridge.galil
    send(galil.gains)
    send(galil.profiler)
    send(torque_limits(galil))
    send("KPC=0;KDC=0;KIC=0;SH;PTA=1;PTB=1")
    coupling = stand.params.coupling
    send(f"SB {coupling.nominal_output if axis == 'A' else coupling.faulty_output}")
    scales = bridge.scales
    dt = 1.0 / SETPOINT_RATE
    profile = Profile("sine", AMPLITUDE, FREQUENCY, motion=MOTION, cooldown=COOLDOWN,
                      load=load_lb * LB, duration=max_minutes * 60.0)
    loop = ForceLoop(scales.load_volts_per_newton, dt,
                     efficiency=scales.load_screw_efficiency, friction=scales.load_friction)
    x_before = 0.0
    t = 0.0
    result = RunResult(None, stand.params.ambient_temperature, 0.0, 0.0)
    test = stand.actuators[0 if axis == "A" else 1]
    window: deque[float] = deque(maxlen=round(CURRENT_WINDOW / dt))
    while t < profile.duration:
        phase = t % (MOTION + COOLDOWN)
        x = profile.position(t)
        send(f"PA{axis}={round(x * counts_per_m)}")
        send(f"OFC={loop.command(profile.force(t), stand.force, (x - x_before) / dt):.4f}")
        x_before = x
        t += dt
        ctl.advance_to(t)
        if abs(phase - (MOTION + COOLDOWN - dt)) < dt / 2:
            result.cycles.append((t, test.t_housing, test.t_winding))
            result.nominal_housing = stand.nominal.t_housing
        result.housing_peak = max(result.housing_peak, test.t_housing)
        combined = sum(abs(a.current) for a in stand.actuators)
        window.append(combined)
        result.peak_current_instant = max(result.peak_current_instant, combined)
        result.peak_current = max(result.peak_current, sum(window) / len(window))
        if on_cycle is not None:
            on_cycle(t, stand)
        if not test.motor_failed:
            result.tracking_max = max(result.tracking_max,
                                      abs(test.angle * test.metres_per_rad - x))
        if test.motor_failed:
            result.failed_at = t
            break
    result.housing_at_end = test.t_housing
    return result


def main() -> int:
    """The three paper cases on seed 0 against the paper's failure times."""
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
