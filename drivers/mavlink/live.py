"""Live MAVLink over UDP (pymavlink connection strings such as ``udpin:127.0.0.1:14550``).

pymavlink does not write a tlog for UDP links (its ``mavudp.recv_msg`` skips the log), so
this source writes one itself, record for record as pymavlink's own tlogs are written, and
the state it builds is on vehicle time exactly as a replay of that tlog would give.

A vehicle that streams its servo outputs without having sent the servo's calibration
(SERVOn_MIN/TRIM/MAX/REVERSED: a ground station usually fetches the parameters at connect,
so a bridge listening on its own link may never see them) is asked for it with
PARAM_REQUEST_READ, a few times; what it never answers is a warning in the report.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

from .log import AircraftLog, LogReport, MavlinkSourceError, state_block
from .reader import write_tlog_record
from .state import StateBuilder, apply_mavlink


class LiveSource:
    """Receive a live link on a thread; fold it into the state; keep a tlog of it."""

    #: s after the first message before the servo calibration is asked for, and between asks
    PARAM_WAIT = 1.0
    PARAM_ASKS = 3

    def __init__(self, connection: str, tlog: str | Path | None = None,
                 stream: str = "aircraft", servo_channel: int | None = None) -> None:
        from pymavlink import mavutil

        if not connection.startswith(("udpin:", "udpout:", "udp:")):
            raise MavlinkSourceError(f"{connection}: a live source is a pymavlink UDP string")
        host = connection.split(":")[1] if connection.count(":") >= 2 else ""
        if connection.startswith("udpin:") and host not in ("127.0.0.1", "localhost"):
            raise MavlinkSourceError(f"{connection}: bind 127.0.0.1 (loopback) unless the lab "
                                     "network is meant, then say so in the connection string")
        try:
            self.link = mavutil.mavlink_connection(connection)
        except Exception as exc:
            raise MavlinkSourceError(f"{connection}: cannot open ({exc})") from None
        self.stream = stream
        self.report = LogReport(connection)
        self.builder = StateBuilder()
        self.lock = threading.Lock()
        self.last_receive = time.monotonic()
        self._tlog = open(tlog, "wb") if tlog else None  # noqa: SIM115 - closed in close()
        self._wanted = ([f"SERVO{servo_channel}_{p}" for p in ("MIN", "TRIM", "MAX", "REVERSED")]
                        if servo_channel else [])
        self._asks = 0
        self._first: float | None = None  # when the first message came
        self._vehicle: tuple[int, int] | None = None  # (system, component) of the autopilot
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mavlink-live", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.link.recv_match(blocking=True, timeout=0.1)
            except Exception as exc:  # a dropped link ends the stream with a note
                self.report.notes.append(f"link error: {exc}")
                return
            self._ask_for_calibration()
            if msg is None:
                continue
            self.last_receive = time.monotonic()
            if self._first is None:
                self._first = self.last_receive
            if msg.get_type() == "HEARTBEAT" and msg.autopilot != 8 and self._vehicle is None:
                self._vehicle = (msg.get_srcSystem(), msg.get_srcComponent())
            with self.lock:
                self.report.messages += 1
                if msg.get_type() == "BAD_DATA":
                    self.report.bad_data += 1
                    continue
                if self._tlog is not None:
                    write_tlog_record(self._tlog, msg, msg._timestamp)
                apply_mavlink(self.builder, msg)

    def _ask_for_calibration(self) -> None:
        """PARAM_REQUEST_READ for the servo's calibration parameters not yet received."""
        if not self._wanted or self._first is None or self._asks > self.PARAM_ASKS:
            return
        with self.lock:
            missing = [n for n in self._wanted if n not in self.builder.params]
        if not missing:
            self._asks = self.PARAM_ASKS + 1
            return
        if time.monotonic() - self._first < self.PARAM_WAIT * (self._asks + 1):
            return
        self._asks += 1
        if self._asks > self.PARAM_ASKS:
            with self.lock:
                self.report.missing.append("servo calibration")
                self.report.notes.append(f"the vehicle did not answer for {', '.join(missing)} "
                                         f"({self.PARAM_ASKS} requests)")
            return
        system, component = self._vehicle or (1, 1)
        for name in missing:
            try:
                self.link.mav.param_request_read_send(system, component, name.encode(), -1)
            except OSError as exc:  # the sender's address may not be known yet
                self.report.notes.append(f"parameter request failed: {exc}")
                return

    def latest(self) -> dict[str, float] | None:
        """The newest state sample (for live control), or None before the first one."""
        with self.lock:
            if not self.builder.rows:
                return None
            t, values = self.builder.rows[-1]
        from .state import STATE_CHANNELS

        return {"t": t, **dict(zip(STATE_CHANNELS, values, strict=True))}

    def wait_idle(self, idle: float, timeout: float) -> None:
        """Return once nothing has arrived for ``idle`` seconds (or after ``timeout``)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if time.monotonic() - self.last_receive > idle and self.report.messages:
                return
            time.sleep(0.05)

    def result(self) -> AircraftLog:
        """The flight so far as an AircraftLog, with its read report concluded."""
        with self.lock:
            self.report.conclude(self.builder)
            return AircraftLog(state_block(self.builder, self.stream),
                               dict(self.builder.params), self.report)

    def close(self) -> None:
        """Stop listening and close the link and any tlog being written."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.link.close()
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None
