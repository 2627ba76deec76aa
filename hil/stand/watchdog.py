"""The second line of defence, on the controller itself: off-on-error and a host watchdog.

The bridge's safe stop needs a living host. When the host dies — ``kill -9``, a power cut, a
hung interpreter — nothing on the PC can stop the stand, so the DMC-4030 is given two ways to
stop itself, both in its own command language so they work the same on a real controller:

* ``OE 1`` on every axis: a position error beyond ``ER``, an amplifier fault or the abort
  input turns the motor off (DMC-40x0 command reference, OE). The load axis holds force, not
  position (KP 0), so its error means nothing and its ``ER`` is disabled (−1); its OE still
  answers the abort input and ``AB``.
* A watchdog thread (``#HILWD``, downloaded with ``DL`` and started with ``XQ``) that watches
  the host's heartbeat variable ``hb``, which the control loop changes on every command line.
  When ``hb`` has not changed for the timeout it sets the load torque to zero, aborts the
  motion (``AB1``, which with OE 1 turns the motors off) and sends ``MO``. It samples four
  times per timeout, so it fires between one and one and a quarter timeouts after the last
  heartbeat. It leaves ``ht`` (controller TIME when it last saw the heartbeat change) and
  ``hf`` (TIME when it fired) for whoever reads the controller afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The heartbeat variable the control loop sets each cycle (names are at most 8 characters).
HEARTBEAT = "hb"
#: Program thread the watchdog runs on (threads 0–7; 0 is where user programs start).
THREAD = 7
LABEL = "#HILWD"
#: Checks per timeout: a finer grain fires closer to the timeout for more program lines.
CHECKS = 4


@dataclass(frozen=True)
class Watchdog:
    """The controller-side protection for one stand: which axes, what limits, what timeout."""

    test_axes: str  # e.g. "AB"
    load_axis: str  # e.g. "C"
    error_limit: int = 16384  # counts of position error before OE turns a test motor off
    timeout_ms: float = 100.0

    def protection(self) -> str:
        """One command line: ER and OE on every axis."""
        parts = [f"ER{a}={self.error_limit}" for a in self.test_axes]
        parts.append(f"ER{self.load_axis}=-1")
        parts += [f"OE{a}=1" for a in self.test_axes + self.load_axis]
        return ";".join(parts)

    def program(self) -> str:
        """The watchdog routine, as downloaded with ``DL``."""
        wait = max(2, round(self.timeout_ms / CHECKS))
        return "\n".join([
            LABEL,
            f"hw={HEARTBEAT};hn=0;ht=TIME",
            "#HILWL",
            f"WT {wait}",
            f"IF ({HEARTBEAT}=hw)",
            "hn=hn+1",
            "ELSE",
            f"hw={HEARTBEAT};hn=0;ht=TIME",
            "ENDIF",
            f"JP #HILWL,hn<{CHECKS}",
            "hf=TIME",
            f"OF{self.load_axis}=0;AB1;MO",
            'MG "HIL watchdog: host heartbeat lost, motors off"',
            "EN",
        ])

    def start(self) -> str:
        """The command that starts the watchdog thread."""
        return f"XQ {LABEL},{THREAD}"

    def describe(self, running: bool) -> str:
        """What holds the stand when the host cannot: the truth for a trip's text."""
        if not running:  # lockstep: the controller's time stops with the host's
            return ("OE 1 on every axis (no watchdog thread: a lockstep controller stops "
                    "with its host)")
        return (f"the controller's watchdog (thread {THREAD}) turns the motors off "
                f"{self.timeout_ms:g} ms after the last heartbeat, and OE 1 on every axis")
