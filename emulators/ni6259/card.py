"""An NI PCI-6259 in software, configured and streamed over CAN FD.

The card keeps the 6259's analog-input facts: ai0–ai31, RSE/NRSE/DIFF (DIFF only on ai0–7
and ai16–23, paired with +8), seven bipolar ranges with 16-bit codes that clip at the range,
a sample clock derived from a 20 MHz timebase, a 1 MS/s aggregate limit (1.25 MS/s for one
channel) and a 4,095-sample FIFO. Samples leave the FIFO as CAN FD data frames; when the bus
will not take them, the FIFO fills and overflows, and the card says so on its status
identifier — never silently.

Configuration frames are handled as they arrive (a python-can Notifier thread); samples are
produced only by :meth:`advance_to`, which the lockstep clock calls (or the card's own thread
in real time), so a lockstep run is deterministic.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Protocol

import can
import numpy as np

from drivers.ni6259 import frames
from emulators.plant.interference import Pickup
from emulators.plant.parameters import EnvironmentParameters

from .channel_map import CardWiring, Transfers, scan_codes

log = logging.getLogger(__name__)

TIMEBASE = 20e6
AGGREGATE_RATE = 1.0e6
SINGLE_CHANNEL_RATE = 1.25e6
FIFO_SAMPLES = 4095
DIFF_CAPABLE = set(range(0, 8)) | set(range(16, 24))


class SensorSource(Protocol):
    """What the card samples: the stand's sensors, in physical units, up to time ``t``."""

    t: float

    def sample_many(self, sensors: list[str], times: np.ndarray) -> np.ndarray:
        """Each sensor's readings at ``times``, one row each (one call per scan)."""


class _Frame(can.Message):
    """The card's outgoing frame: a Message that is never changed once it is sent.

    A virtual bus deep-copies each message for every receiver, and the generic deep copy
    (a memo, a copy of the channel and of the payload) cost more than the rest of a send.
    The card builds a new frame for every send, with an immutable ``bytes`` payload and
    plain values in every other field, so the copy can be the frame itself.
    """

    __slots__ = ()

    def __deepcopy__(self, memo: dict | None) -> _Frame:
        return self


#: Every field of a frame but the payload and its length, which each send sets.
_FIELDS = tuple(f for f in can.Message.__slots__ if f not in ("__weakref__", "data", "dlc"))


class NI6259Card:
    """One NI-6259 card on a CAN bus: its scan list, its clock and its frames."""
    def __init__(self, wiring: CardWiring, sensors: SensorSource, bus: can.BusABC,
                 seed: int = 0) -> None:
        self.wiring = wiring
        self.sensors = sensors
        self.bus = bus
        self.base = wiring.can_id
        self.rng = np.random.default_rng(seed + wiring.can_id)
        self.lock = threading.RLock()
        self.overflows = 0  # FIFO overflow events
        self._unreported = 0  # samples lost in the FIFO whose report has not got through
        self.lost_samples = 0
        self.frames_sent = 0
        self._templates: dict[int, tuple] = {}  # identifier → a frame's fields
        #: the session that configured (and, while it runs, reserves) the card
        self.owner: int | None = None
        self.owner_heard = 0.0  # stand time of the owner's last frame
        params = getattr(sensors, "params", None)
        env = getattr(params, "environment", None) or EnvironmentParameters()
        #: the rack's interference on this card's lines, from a generator of its own
        self.pickup = Pickup(env, np.random.default_rng(seed + wiring.can_id + 4_000_037))
        self._reset()

    def _reset(self) -> None:
        self.channels: list[tuple[int, int, int]] = []  # (ai, range index, terminal)
        self.rate = 0.0
        self._transfer_scans = 1
        self.samples_per_channel = 0
        self.running = False
        self.t_start = 0.0
        self.next_scan = 0
        self.seq = 0
        self.fifo: list[np.ndarray] = []  # blocks of codes not yet on the bus
        self.fifo_first = 0  # scan index of fifo[0][0]

    # -- configuration ---------------------------------------------------------------------

    def on_message(self, msg: can.Message) -> None:
        """A frame from the bus (the rack routes configuration frames here)."""
        if msg.arbitration_id != self.base + frames.CONFIG or msg.is_error_frame:
            return
        data = bytes(msg.data)
        with self.lock:  # every send happens under the card's lock (one template per id)
            try:
                op, session, body = frames.parse_config(data)
            except ValueError:
                self._send(frames.STATUS, frames.status(data[0] if data else 0,
                                                        frames.BAD_FRAME))
                return
            if op == frames.KEEPALIVE:  # unanswered: a running owner's lease, renewed
                if session == self.owner:
                    self.owner_heard = self.sensors.t
                return
            try:
                code, value = self._configure(op, session, body)
            except Exception:  # a malformed frame must never stop the card
                log.exception("bad configuration frame %s", data.hex())
                code, value = frames.BAD_FRAME, 0.0
            self._send(frames.STATUS, frames.status(op, code, value, session))

    def _configure(self, op: int, session: int, data: bytes) -> tuple[int, float]:
        """One configuration frame's answer: a status code and its value."""
        if session == self.owner:
            self.owner_heard = self.sensors.t
        elif self.running and self.sensors.t - self.owner_heard < frames.LEASE:
            return frames.RESERVED, 0.0  # another session's acquisition: not ours to touch
        if op == frames.RESET:
            self._reset()
            self.owner, self.owner_heard = session, self.sensors.t
            return frames.OK, 0.0
        if self.running and op != frames.STOP:
            return frames.RUNNING, 0.0
        handler = {frames.ADD_AI: self._add_ai, frames.TIMING: self._timing,
                   frames.START: self._start}.get(op)
        if handler is not None:
            return handler(session, data)
        if op == frames.STOP:
            self.running = False
            return frames.OK, 0.0
        return frames.BAD_FRAME, 0.0

    def _add_ai(self, session: int, data: bytes) -> tuple[int, float]:
        """One analog input into the scan list.

        A free channel, a range and a terminal configuration the card has (differential only on the
        pairs that have a partner).
        """
        if len(data) < 3:
            return frames.BAD_FRAME, 0.0
        ai, rng, term = data[0], data[1], data[2]
        if ai > 31 or any(c[0] == ai for c in self.channels):
            return frames.BAD_CHANNEL, 0.0
        if len(self.channels) == frames.CODES_PER_FRAME:  # a scan must fit in one frame
            return frames.BAD_CHANNEL, 0.0
        if rng >= len(frames.RANGES):
            return frames.BAD_RANGE, 0.0
        if term >= len(frames.TERMINALS) or (
            frames.TERMINALS[term] == "DIFF" and ai not in DIFF_CAPABLE
        ):
            return frames.BAD_TERMINAL, 0.0
        self.channels.append((ai, rng, term))
        return frames.OK, 0.0

    def _timing(self, session: int, data: bytes) -> tuple[int, float]:
        """The sample clock, made a divisor of the timebase.

        A rate within the card's aggregate limit; the value answered is the rate the card really
        runs at.
        """
        if len(data) < frames.TIMING_BODY.size:
            return frames.BAD_FRAME, 0.0
        rate, samples = frames.TIMING_BODY.unpack_from(data)
        n = max(len(self.channels), 1)
        limit = SINGLE_CHANNEL_RATE if n == 1 else AGGREGATE_RATE / n
        if not 0 < rate <= limit:
            return frames.RATE_TOO_HIGH, limit
        divisor = max(1, round(TIMEBASE / rate))
        self.rate = TIMEBASE / divisor
        self._transfer_scans = max(1, round(self.wiring.transfer_period * self.rate))
        self.samples_per_channel = samples
        return frames.OK, self.rate

    def _start(self, session: int, data: bytes) -> tuple[int, float]:
        """Start the acquisition; the starting session owns the card while it runs."""
        if not self.channels or not self.rate:
            return frames.NOT_CONFIGURED, 0.0
        self._plan()
        self.running = True
        self.t_start = self.sensors.t
        self.next_scan = 0
        self.fifo_first = 0
        self.fifo = []
        self.owner, self.owner_heard = session, self.sensors.t
        return frames.OK, self.t_start

    # -- sampling ----------------------------------------------------------------------------

    def advance_to(self, t: float) -> None:
        """Sample every scan whose time is before ``t`` (and the stand's present), send it."""
        with self.lock:
            if not self.running:
                return
            horizon = min(t, self.sensors.t)
            last = math.ceil((horizon - self.t_start) * self.rate - 1e-9)  # scans < horizon
            if self.samples_per_channel:
                last = min(last, self.samples_per_channel)
            finished = bool(self.samples_per_channel) and last >= self.samples_per_channel
            if last - self.next_scan < self._transfer_scans and not finished:
                self._drain()  # wait for a whole transfer's worth, as the card's DMA does
                return
            if last > self.next_scan:
                self.fifo.append(self._scan(self.next_scan, last))
                self.next_scan = last
                if self.samples_per_channel and last >= self.samples_per_channel:
                    self.running = False
            self._drain()

    def _plan(self) -> None:
        """What every scan needs from the channel list, worked out once at START."""
        self._wired = [(j, self.wiring.wires.get(ai)) for j, (ai, _rng, _term) in
                       enumerate(self.channels)]
        self._sensors = [w.sensor for _, w in self._wired if w is not None]
        self._wired_columns = [j for j, w in self._wired if w is not None]
        self._wires = [w for _, w in self._wired if w is not None]
        self._transfers = Transfers(self._wires)
        self._columns = np.array(self._wired_columns, dtype=np.int64)
        self._codes_per_volt = 32768.0 / np.array([frames.RANGES[rng]
                                                   for _ai, rng, _term in self.channels])
        env = self.pickup.env
        self._pickup_gains = np.where(self._transfers.thermocouple, env.thermocouple_pickup,
                                      1.0)
        stuck_from = getattr(self.sensors, "stuck_from", None)
        #: (column, onset) of each wired channel whose reading is stuck, and the held code
        self._stuck = [(col, onset) for col, sensor in zip(self._wired_columns, self._sensors,
                                                           strict=True)
                       if stuck_from is not None and (onset := stuck_from(sensor)) is not None]
        self._held: dict[int, int] = {}

    def _scan(self, first: int, last: int) -> np.ndarray:
        times = self.t_start + np.arange(first, last) / self.rate
        volts = np.empty((last - first, len(self.channels)))
        pickup = self.pickup.volts(times, self.rate)
        for j, wire in self._wired:
            if wire is None:
                volts[:, j] = self.wiring.unwired_noise * self.rng.standard_normal(times.size)
                if pickup.size:
                    volts[:, j] += pickup
        readings = (self.sensors.sample_many(self._sensors, times) if self._wires
                    else np.zeros((0, times.size)))
        tr = self._transfers
        codes = np.empty(volts.shape, np.int16)
        scan_codes(readings, tr.kinds, tr.gains, tr.offsets, tr.junctions, tr.table_t,
                   tr.table_e, self._columns, volts, self._codes_per_volt, codes, pickup,
                   self._pickup_gains)
        for col, onset in self._stuck:  # the acquisition repeats the code it had at onset
            after = times >= onset
            if after.any():
                held = self._held.setdefault(col, int(codes[np.argmax(after), col]))
                codes[after, col] = held
        return codes

    def _drain(self) -> None:
        n_ch = len(self.channels)
        if self._unreported and self._send(
            frames.STATUS, frames.status(frames.OVERFLOW, frames.OK, float(self._unreported),
                                         self.owner or 0),
            timeout=0.0,
        ):
            self._unreported = 0
        while self.fifo:
            block = self.fifo[0]
            per = frames.scans_per_frame(n_ch)
            payloads = frames.pack_scans(self.seq, self.fifo_first, block)
            sent = 0
            for payload in payloads:
                if not self._send(frames.DATA, payload, timeout=0.0):
                    break
                self.seq = (self.seq + 1) & 0xFFFF
                sent = min(block.shape[0], sent + per)
            if sent < block.shape[0]:
                self.fifo[0] = block[sent:]
                self.fifo_first += sent
                self._check_overflow(n_ch)
                return
            self.fifo.pop(0)
            self.fifo_first += block.shape[0]

    def _check_overflow(self, n_ch: int) -> None:
        held = sum(b.shape[0] for b in self.fifo) * n_ch
        if held <= FIFO_SAMPLES:
            return
        keep = FIFO_SAMPLES // n_ch
        total = sum(b.shape[0] for b in self.fifo)
        drop = total - keep
        merged = np.concatenate(self.fifo)[drop:]
        self.fifo = [merged]
        self.fifo_first += drop
        self.overflows += 1
        self.lost_samples += drop
        self._unreported += drop  # reported as soon as the bus takes a frame again

    def _send(self, kind: int, data: bytes, timeout: float | None = 0.5) -> bool:
        # A frame built field by field from its identifier's template: Message's own
        # constructor checks every field, 1,600 times per stand second.
        template = self._templates.get(kind)
        if template is None:
            template = self._templates[kind] = tuple(
                (name, getattr(m, name)) for m in [can.Message(
                    arbitration_id=self.base + kind, is_extended_id=False, is_fd=True,
                    bitrate_switch=True)] for name in _FIELDS)
        msg = _Frame.__new__(_Frame)
        for name, value in template:
            setattr(msg, name, value)
        msg.data = bytes(data)
        msg.dlc = len(data)
        try:
            self.bus.send(msg, timeout=timeout)
        except can.CanError:
            return False
        if kind == frames.DATA:
            self.frames_sent += 1
        return True

class CardRack:
    """The cards on one CAN bus: routes configuration frames, steps their sample clocks.

    One Notifier reads the bus (python-can allows one per bus) and hands each card its
    frames. The rack is what a lockstep clock attaches, or what runs its own thread in real
    time.
    """

    def __init__(self, bus: can.BusABC, cards: list[NI6259Card]) -> None:
        self.bus = bus
        self.cards = cards
        self._routing = False  # the notifier's thread is handing a frame over
        self._notifier = can.Notifier(bus, [self._route], timeout=0.05)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def _route(self, msg: can.Message) -> None:
        self._routing = True
        try:
            for card in self.cards:
                card.on_message(msg)
        finally:
            self._routing = False

    def card(self, device: str) -> NI6259Card:
        """The card named ``device``."""
        return next(c for c in self.cards if c.wiring.device == device)

    def _settle(self) -> None:
        """Lockstep: every frame already sent to the cards is handled before stand time moves on.

        The notifier's thread hands frames over asynchronously; a lockstep clock races through stand
        time, so a frame sent at stand second 1 (a lease renewal, a stray STOP) could otherwise be
        judged at second 4.
        """
        queue = getattr(self.bus, "queue", None)  # python-can's virtual bus
        if queue is None:
            return
        deadline = time.monotonic() + 0.5
        while (not queue.empty() or self._routing) and time.monotonic() < deadline:
            time.sleep(0.0001)

    def advance_to(self, t: float) -> None:
        """Every card's samples up to stand time ``t``."""
        if self._thread is None:
            self._settle()
        for card in self.cards:
            card.advance_to(t)

    def start_realtime(self, period: float = 0.005) -> None:
        """Sample on a thread at the stand's own pace (the plant's clock leads)."""
        def run() -> None:
            while not self._stop.is_set():
                for card in self.cards:
                    card.advance_to(card.sensors.t)
                time.sleep(period)

        self._thread = threading.Thread(target=run, name="ni6259-rack", daemon=True)
        self._thread.start()

    def shutdown(self) -> None:
        """Stop the real-time thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._notifier.stop(timeout=1.0)
