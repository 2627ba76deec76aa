"""The safety supervisor: independent of the profile code, it watches what was measured.

Each control cycle it is given the newest measurements and answers with a trip (or None):
combined motor current over the stand's supply limit (averaged over a short window), either
housing thermocouple at the temperature abort, either test actuator beyond its travel
limit, or a stream that stopped delivering samples. A lost link is reported to it by the
loop. The loop answers a trip with AB and MO, prints and records the reason, and exits
non-zero (unless the trip is the run's planned end, as the temperature of a run to failure).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from .config import SafetyLimits


@dataclass(frozen=True)
class Trip:
    kind: str  # "current", "temperature", "travel", "link", "stall"
    reason: str
    planned: bool = False  # the run's intended end, not a fault


class Supervisor:
    def __init__(self, limits: SafetyLimits) -> None:
        self.limits = limits
        self._currents: deque[tuple[float, float]] = deque()
        self._last_sample: dict[str, float] = {}
        self.peak_current = 0.0
        self.peak_temperature = float("-inf")

    def fed(self, stream: str, t: float) -> None:
        """A stream delivered samples up to stand time ``t``."""
        self._last_sample[stream] = t

    def check(self, now: float, currents: list[float] | None,
              housings: dict[str, float], positions: dict[str, float]) -> Trip | None:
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
