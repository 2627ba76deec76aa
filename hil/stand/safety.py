"""The safety supervisor: independent of the profile code, it watches what was measured.

Each control cycle it is given the newest measurements and answers with a trip (or None):
combined motor current over the stand's supply limit (averaged over a short window), either
housing thermocouple at the temperature abort, either test actuator beyond its travel
limit, a stream that stopped delivering samples, the controller reporting that it aborted
the test axis itself (its watchdog, off-on-error or abort input), and — on the real-time
clock — a loop that no longer keeps its cycle. A lost link is reported to it by the loop.
Every trip ends through :func:`hil.stand.stop.safe_stop`; the exit status follows the trip's kind
(:attr:`Trip.exit_code`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from hil.scenario.config import SafetyLimits
from hil.stand.stop import EXIT_COMPLETE, EXIT_FAULT, EXIT_OPERATOR, EXIT_TRIP, EXIT_UNSAFE

#: Stop codes by which the controller says it stopped the axis itself (DMC-40x0 SC).
CONTROLLER_STOPS = {7: "abort (the watchdog thread, AB or the abort input)",
                    8: "off-on-error (position error beyond ER)"}
OFF_ON_ERROR = 8
#: Real-time lateness is judged over this many seconds of cycles.
LATENESS_WINDOW = 1.0


@dataclass(frozen=True)
class Trip:
    """Why a run ended other than by completing its profile."""

    #: "current", "temperature", "travel", "link", "stall", "lateness", "controller" (the
    #: supervisor's trips); "failure" (a run to failure's test actuator failed); "aircraft"
    #: (a live flight's link failed); "operator" (a signal); "fault" (the bridge failed)
    kind: str
    reason: str
    planned: bool = False  # the run's intended end, not a fault
    detail: str = ""  # a failure's traceback
    unsafe: bool = False  # the safe stop could not be confirmed

    @property
    def exit_code(self) -> int:
        """The exit status of this kind of end."""
        if self.unsafe:
            return EXIT_UNSAFE
        if self.planned:
            return EXIT_COMPLETE
        return {"operator": EXIT_OPERATOR, "fault": EXIT_FAULT}.get(self.kind, EXIT_TRIP)


class Supervisor:
    """The safety supervisor: every limit of the run, checked each control cycle."""
    def __init__(self, limits: SafetyLimits) -> None:
        self.limits = limits
        self._currents: deque[tuple[float, float]] = deque()
        self._last_sample: dict[str, float] = {}
        self.peak_current = 0.0
        self.peak_temperature = float("-inf")
        self._late: deque[tuple[float, bool]] = deque()
        self._late_count = 0
        #: why a real-time run on an emulated stand is not to be trusted ("" while it is)
        self.degraded = ""

    def paced(self, now: float, lateness: float, emulated: bool) -> Trip | None:
        """One real-time cycle ``lateness`` s after its deadline.

        When more than ``late_fraction`` of the last second's cycles were later than
        ``late_limit``, the loop no longer keeps time: on real links that is a trip (the
        force loop and the supervisor act on stale figures), on an emulated stand the run
        is marked degraded and goes on, since its results, not the stand, are at stake.
        """
        lim = self.limits
        late = lateness > lim.late_limit
        self._late.append((now, late))
        self._late_count += late
        while self._late[0][0] < now - LATENESS_WINDOW:
            self._late_count -= self._late.popleft()[1]
        fraction = self._late_count / len(self._late)
        if fraction <= lim.late_fraction or now - self._late[0][0] < 0.9 * LATENESS_WINDOW:
            return None
        text = (f"the loop was late by more than {lim.late_limit * 1e3:g} ms on "
                f"{fraction:.0%} of its cycles over {LATENESS_WINDOW:g} s "
                f"(limit {lim.late_fraction:.0%})")
        if not emulated:
            return Trip("lateness", text)
        if not self.degraded:
            self.degraded = f"degraded at t = {now:.1f} s: {text}"
        return None

    def controller_stopped(self, axis: str, stop_code: int) -> Trip | None:
        """The data record says the controller stopped the test axis on its own.

        In a run to failure (``failure_is_end``) an off-on-error is the failure the run
        was for: a motor that no longer makes torque cannot follow its profile, and its
        position error passes ER — the way a real stand sees a burnt winding.
        """
        why = CONTROLLER_STOPS.get(stop_code)
        if why is None:
            return None
        if stop_code == OFF_ON_ERROR and self.limits.failure_is_end:
            return Trip("failure", f"the test actuator on axis {axis} failed: it no longer "
                        f"follows its profile (stop code {stop_code}, {why})", planned=True)
        return Trip("controller", f"the controller stopped axis {axis} itself: stop code "
                    f"{stop_code}, {why}")

    def fed(self, stream: str, t: float) -> None:
        """A stream delivered samples up to stand time ``t``."""
        self._last_sample[stream] = t

    def check(self, now: float, currents: list[float] | None,
              housings: dict[str, float], positions: dict[str, float]) -> Trip | None:
        """The first limit the cycle's readings pass (None: none)."""
        lim = self.limits
        if currents is not None:
            total = sum(abs(i) for i in currents)
            self._currents.append((now, total))
            while self._currents and self._currents[0][0] < now - lim.current_window:
                self._currents.popleft()
            mean = sum(c for _, c in self._currents) / len(self._currents)
            self.peak_current = max(self.peak_current, mean)
            if mean > lim.current_limit:
                return Trip("current", f"combined motor current {mean:.2f} A over "
                            f"{lim.current_window:g} s exceeds the {lim.current_limit:g} A limit")
        for name, temp in housings.items():
            self.peak_temperature = max(self.peak_temperature, temp)
            if temp >= lim.temperature_abort:
                return Trip("temperature", f"{name} {temp:.1f} °C reached the "
                            f"{lim.temperature_abort:g} °C abort", planned=lim.temperature_is_end)
        for name, x in positions.items():
            if abs(x) > lim.travel_limit:
                return Trip("travel", f"{name} at {x * 1000:+.1f} mm is beyond the "
                            f"±{lim.travel_limit * 1000:g} mm travel limit")
        for stream, t in self._last_sample.items():
            if now - t > lim.stall_timeout:
                return Trip("stall", f"stream {stream} delivered nothing for {now - t:.2f} s "
                            f"(limit {lim.stall_timeout:g} s)")
        return None
