"""The nidaqmx shape over the stand's DAQ: Task, channel collections, timing, reads.

Code written against nidaqmx (``Task``, ``ai_channels.add_ai_voltage_chan``,
``timing.cfg_samp_clk_timing``, ``read``, ``in_stream`` with ``AnalogMultiChannelReader``)
runs here unchanged against a card on CAN — the emulator or any card speaking the framing of
:mod:`drivers.ni6259.frames`. Bad channel names and ranges are refused at configuration, as
DAQmx does; a reader that falls behind gets −200279, a read that times out −200284, and frames
lost on the way show up as a gap (NaN samples and a :class:`DaqGapWarning`), never silently.
"""

from __future__ import annotations

import secrets
import threading
import time
import warnings

import numpy as np

from ..streams import SampleBlock
from . import frames, thermocouple
from .channels import AIChannel, AIChannelCollection, from_celsius
from .constants import (
    READ_ALL_AVAILABLE,
    WAIT_INFINITELY,
    AcquisitionType,
    CJCSource,
    DAQmxErrors,
    Edge,
    LoggingMode,
    LoggingOperation,
    Slope,
    TemperatureUnits,
    member,
)
from .errors import DaqError, DaqGapWarning, DaqReadError
from .events import TaskEvents
from .logging_tdms import TdmsLog
from .system import CanDevices, default_devices

_STATUS_ERRORS = {
    frames.BAD_CHANNEL: (DAQmxErrors.PHYSICAL_CHAN_DOES_NOT_EXIST, "physical channel refused"),
    frames.BAD_RANGE: (DAQmxErrors.INVALID_ATTRIBUTE_VALUE, "range not supported"),
    frames.BAD_TERMINAL: (DAQmxErrors.INVALID_ATTRIBUTE_VALUE,
                          "terminal configuration not supported on this channel"),
    frames.RATE_TOO_HIGH: (DAQmxErrors.SAMP_RATE_TOO_HIGH, "sample rate too high"),
    frames.NOT_CONFIGURED: (DAQmxErrors.INVALID_TASK, "task not configured"),
    frames.RUNNING: (DAQmxErrors.INVALID_TASK, "task already running"),
    frames.BAD_FRAME: (DAQmxErrors.UNKNOWN, "card rejected a malformed frame"),
    frames.RESERVED: (DAQmxErrors.RESOURCE_RESERVED,
                      "the device is reserved by another task that is running"),
}


#: On-demand (software-timed) reads, a task with no sample clock: the card samples at this
#: rate behind the task and every read returns the scans taken after the call, so a read
#: gives the current value, as DAQmx's on-demand timing does.
ON_DEMAND_RATE = 1000.0
#: DAQmx's TaskMode, as nidaqmx numbers it (Task.control).
TASK_START, TASK_STOP, TASK_VERIFY, TASK_COMMIT, TASK_RESERVE, TASK_UNRESERVE, TASK_ABORT = range(7)
#: DAQmx -200278, "Attempted to read a sample beyond the final sample acquired".
_BEYOND_FINAL = ("Attempted to read a sample beyond the final sample acquired. The acquisition "
                 "has stopped, therefore the sample specified by the combination of position "
                 "and offset will never be available.")


def default_buffer(rate: float) -> int:
    """DAQmx's automatic input buffer size for a continuous task, per channel."""
    if rate <= 100:
        return 1_000
    if rate <= 10_000:
        return 10_000
    if rate <= 1_000_000:
        return 100_000
    return 1_000_000


class Timing:
    """A task's sample clock: nidaqmx's ``task.timing``."""
    def __init__(self, task: Task) -> None:
        self._task = task
        self.samp_clk_rate = 1000.0
        self.samp_quant_samp_mode = AcquisitionType.FINITE
        self.samp_quant_samp_per_chan = 1000
        self.configured = False

    def cfg_samp_clk_timing(self, rate: float, source: str = "", active_edge=None,
                            sample_mode: AcquisitionType = AcquisitionType.FINITE,
                            samps_per_chan: int = 1000) -> None:
        """Configure the sample clock: rate, sample mode and samples per channel."""
        self._task._check_idle()
        if source:
            raise DaqError("only the onboard sample clock is available",
                           DAQmxErrors.INVALID_ATTRIBUTE_VALUE, self._task.name)
        if not rate > 0:
            raise DaqError("rate must be positive", DAQmxErrors.INVALID_ATTRIBUTE_VALUE,
                           self._task.name)
        mode = member(AcquisitionType, sample_mode)
        if int(samps_per_chan) < (1 if mode == AcquisitionType.FINITE else 0):
            raise DaqError(f"samps_per_chan {samps_per_chan} is out of range for a "
                           f"{mode.name.lower()} acquisition",
                           DAQmxErrors.INVALID_ATTRIBUTE_VALUE, self._task.name)
        self.samp_clk_rate = float(rate)
        self.samp_quant_samp_mode = mode
        self.samp_quant_samp_per_chan = int(samps_per_chan)
        self.configured = True


class StartTrigger:
    """``task.triggers.start_trigger``: acquisition begins at an edge.

    An analog edge is found in the task's own samples, as the 6259's analog trigger circuit
    compares the selected input with the level: the scans before the crossing are never
    returned. A digital edge waits on a PFI line; the stand wires none, so it waits as a
    real card with nothing connected does (reads time out with −200284).
    """

    def __init__(self, task: Task) -> None:
        self._task = task
        self.trig_type: str | None = None  # None, "analog" or "digital"
        self.source = ""
        self.slope = Slope.RISING
        self.level = 0.0

    def cfg_anlg_edge_start_trig(self, trigger_source: str = "",
                                 trigger_slope: Slope = Slope.RISING,
                                 trigger_level: float = 0.0) -> None:
        """Start on an analog edge of ``trigger_source`` at ``trigger_level``."""
        self._task._check_idle()
        self.trig_type, self.source = "analog", trigger_source
        self.slope, self.level = member(Slope, trigger_slope), float(trigger_level)

    def cfg_dig_edge_start_trig(self, trigger_source: str,
                                trigger_edge: Edge = Edge.RISING) -> None:
        """Start on a digital edge of ``trigger_source``."""
        self._task._check_idle()
        self.trig_type, self.source = "digital", trigger_source
        self.slope = Slope.RISING if member(Edge, trigger_edge) == Edge.RISING else Slope.FALLING

    def disable_start_trig(self) -> None:
        """Start at once, with no trigger."""
        self._task._check_idle()
        self.trig_type = None


class ReferenceTrigger(StartTrigger):
    """``task.triggers.reference_trigger``: a finite acquisition around an edge.

    It keeps ``pretrigger_samples`` scans from before the edge and the rest after it.
    """

    def __init__(self, task: Task) -> None:
        super().__init__(task)
        self.pretrig_samples = 0

    def cfg_anlg_edge_ref_trig(self, trigger_source: str, pretrigger_samples: int,
                               trigger_slope: Slope = Slope.RISING,
                               trigger_level: float = 0.0) -> None:
        """A reference trigger on an analog edge, ``pretrigger_samples`` scans kept before it."""
        self.cfg_anlg_edge_start_trig(trigger_source, trigger_slope, trigger_level)
        self.pretrig_samples = int(pretrigger_samples)

    def cfg_dig_edge_ref_trig(self, trigger_source: str, pretrigger_samples: int,
                              trigger_edge: Edge = Edge.RISING) -> None:
        """A reference trigger on a digital edge, ``pretrigger_samples`` scans kept before it."""
        self.cfg_dig_edge_start_trig(trigger_source, trigger_edge)
        self.pretrig_samples = int(pretrigger_samples)

    def disable_ref_trig(self) -> None:
        """No reference trigger."""
        self.disable_start_trig()


class Triggers:
    """nidaqmx's ``task.triggers``: the start and the reference trigger."""
    def __init__(self, task: Task) -> None:
        self.start_trigger = StartTrigger(task)
        self.reference_trigger = ReferenceTrigger(task)


class InStream:
    """Acquisition bookkeeping: buffer, position, losses (what DAQmx keeps per task)."""

    def __init__(self, task: Task) -> None:
        self._task = task
        self.input_buf_size = 0
        #: DAQmx's Read.ReadAllAvailSamp: a finite READ_ALL_AVAILABLE read returns what is
        #: there now (True) or waits for the whole acquisition (False, DAQmx's default)
        self.read_all_avail_samp = False
        self._requested_buf_size = 0
        self.curr_read_pos = 0
        self.total_samp_per_chan_acquired = 0
        self.gaps = 0  # samples read as NaN because their frame never arrived
        self.late_frames = 0  # frames that arrived after their samples were read
        self.reordered_frames = 0
        self.card_overflows = 0  # FIFO overflow reports from the card
        self.card_lost_samples = 0
        #: DAQmx's Read.Timeout, the raw read's wait (s)
        self.timeout = 10.0

    @property
    def avail_samp_per_chan(self) -> int:
        """Scans per channel acquired and not yet read."""
        self._task._collect()
        return self._task._highest - self.curr_read_pos

    def cfg_input_buffer(self, num_samps_per_chan: int) -> None:
        """The input buffer's size, per channel, for the next start.

        DAQmx's ``DAQmxCfgInputBuffer``; 0 goes back to DAQmx's automatic size.
        """
        self._task._check_idle()
        if num_samps_per_chan < 0:
            raise DaqError("the buffer size cannot be negative",
                           DAQmxErrors.INVALID_ATTRIBUTE_VALUE, self._task.name)
        self._requested_buf_size = int(num_samps_per_chan)

    def read(self, number_of_samples_per_channel: int = READ_ALL_AVAILABLE) -> np.ndarray:
        """Raw samples: the card's 16-bit codes, scan-interleaved (a 6259's raw order).

        As nidaqmx's ``in_stream.read`` returns them; ``timeout`` is this stream's.
        """
        data, _ = self._task._read_array(number_of_samples_per_channel, self.timeout, raw=True)
        return data

    @property
    def raw_data_width(self) -> int:
        """Bytes per raw sample (DAQmx's RawDataWidth)."""
        return 2

    def configure_logging(self, file_path, logging_mode: LoggingMode = LoggingMode.LOG_AND_READ,
                          group_name: str = "",
                          operation: LoggingOperation = LoggingOperation.OPEN_OR_CREATE) -> None:
        """DAQmx's TDMS logging.

        ``LOG`` writes every sample as it is acquired (the task cannot be read), ``LOG_AND_READ``
        every sample as it is read, ``OFF`` stops it.
        """
        self._task._check_idle()
        mode = member(LoggingMode, logging_mode)
        self._task._log = None if mode == LoggingMode.OFF else TdmsLog(
            file_path, mode, group_name, member(LoggingOperation, operation), self._task.name)


class Task:
    """An analog-input task on one NI 6259 reached over CAN."""

    def __init__(self, new_task_name: str = "", *, devices: CanDevices | None = None) -> None:
        self._closed = True
        self.name = new_task_name or f"_unnamedTask<{id(self):x}>"
        #: no system given: the default one, as nidaqmx's Task() uses the local system
        self._devices = devices if devices is not None else default_devices()
        self.ai_channels = AIChannelCollection(self)
        self.timing = Timing(self)
        self.triggers = Triggers(self)
        self.in_stream = InStream(self)
        self._running = False
        #: the event thread and the caller share the task: frames, ring and position
        self._lock = threading.RLock()
        self._events = TaskEvents(self)
        self._implicit = False  # started by a read, not by start()
        #: a finite acquisition's scans: [first, end) of the card's count (triggers move them)
        self._window: tuple[int, int] | None = None
        self._armed: StartTrigger | None = None  # a trigger not fired yet
        self._log: TdmsLog | None = None  # configure_logging's file
        self._done = False
        self._ring: np.ndarray | None = None
        self._filled: np.ndarray | None = None
        self._highest = 0
        self._expected_seq: int | None = None
        self._overwritten = False
        self._card_overflow = False
        self.t_start = 0.0
        self.t_wall = 0.0  # time.time() at the start
        #: host time minus card time (s), set by :meth:`align`
        self.time_offset = 0.0
        self.actual_rate = 0.0
        #: this task's session on the bus: its card answers it, and only it while it runs
        self._session = secrets.randbits(32)
        self._renewed = 0  # the scan count at the last KEEPALIVE (its stand time)
        self._closed = False

    # -- lifecycle -----------------------------------------------------------------------

    @property
    def channel_names(self) -> list[str]:
        """The names of the task's channels, in scan order."""
        return [c.name for c in self.ai_channels]

    @property
    def number_of_channels(self) -> int:
        """How many channels the task scans."""
        return len(self.ai_channels)

    @property
    def device(self) -> str:
        """The device the task's channels are on."""
        return self.ai_channels[0].device

    def _check_idle(self) -> None:
        if self._closed:
            raise DaqError("the task is closed", DAQmxErrors.INVALID_TASK, self.name)
        if self._running and self._implicit:
            self.stop()  # a read started it; DAQmx goes back to the configured state
        if self._running:
            raise DaqError("stop the task before changing it", DAQmxErrors.INVALID_TASK,
                           self.name)

    @property
    def on_demand(self) -> bool:
        """No sample clock configured: every read is software-timed (DAQmx on-demand)."""
        return not self.timing.configured

    def _request(self, payload: bytes, timeout: float = 2.0) -> float:
        dev = self.device
        queue = self._devices.status[dev]
        self._devices.send_config(dev, payload)
        deadline = time.monotonic() + timeout
        while True:
            self._devices.pump(0.01)
            while queue:
                op, code, session, value = frames.parse_status(queue.popleft())
                if session != self._session:
                    continue  # another task's answer on the shared bus
                if op == frames.OVERFLOW:
                    self.in_stream.card_overflows += 1
                    continue
                if op != payload[0]:
                    continue
                if code != frames.OK:
                    err, text = _STATUS_ERRORS.get(code, (DAQmxErrors.UNKNOWN, "card error"))
                    raise DaqError(f"{dev}: {text}", err, self.name)
                return value
            if time.monotonic() > deadline:
                raise DaqError(f"{dev} did not answer on the CAN bus",
                               DAQmxErrors.OPERATION_TIMED_OUT, self.name)

    def start(self) -> None:
        """Start the acquisition: send the scan list and the clock to the card and start it."""
        if self._closed:
            raise DaqError("the task is closed", DAQmxErrors.INVALID_TASK, self.name)
        if self._running:
            return
        if not len(self.ai_channels):
            raise DaqError("no input channels", DAQmxErrors.READ_NO_INPUT_CHANS_IN_TASK,
                           self.name)
        if self._events.every_n is not None and self.on_demand:
            raise DaqError("Every N Samples events need a buffered task: configure the "
                           "sample clock", DAQmxErrors.
                           EVERY_N_SAMPLES_EVENT_NOT_SUPPORTED_FOR_NON_BUFFERED_TASKS, self.name)
        timing = self.timing
        self._request(frames.config(frames.RESET, session=self._session))
        for c in self.ai_channels:
            self._request(frames.add_ai(c.ai, c.range_index, c.terminal, self._session))
        finite = timing.samp_quant_samp_mode == AcquisitionType.FINITE and not self.on_demand
        trigger = self._trigger()
        samples = timing.samp_quant_samp_per_chan if finite and trigger is None else 0
        rate = ON_DEMAND_RATE if self.on_demand else timing.samp_clk_rate
        self.actual_rate = self._request(frames.timing(rate, samples, self._session))
        size = samples if samples else max(timing.samp_quant_samp_per_chan,
                                           default_buffer(self.actual_rate))
        if self.in_stream._requested_buf_size:  # the caller's buffer, as DAQmx honours it
            size = max(self.in_stream._requested_buf_size, samples, 2)
        self.in_stream.input_buf_size = size
        self._ring = np.zeros((size, len(self.ai_channels)), dtype=np.int16)
        self._filled = np.zeros(size, dtype=bool)
        self._spans = np.array([c.span / 32768.0 for c in self.ai_channels])
        self._compile_scaling()
        self._highest = self._renewed = 0
        self.in_stream.curr_read_pos = 0
        self._window = (0, timing.samp_quant_samp_per_chan) if finite else None
        self._armed = trigger
        self._expected_seq = None
        self._overwritten = False
        self._devices.data[self.device].clear()
        self.t_start = self._request(frames.config(frames.START, session=self._session))
        self._running = True
        self._implicit = False
        self.t_wall = time.time()  # DAQmx's waveform t0 is the absolute time of the start
        if self._log is not None:
            self._log.open(self.channel_names, [c.unit for c in self.ai_channels],
                           self.actual_rate, self.t_start)
        self._events.start()

    def _compile_scaling(self) -> None:
        """What :meth:`_take` does to each row, worked out once per start."""
        channels = list(self.ai_channels)
        thermocouples = [(j, c) for j, c in enumerate(channels) if c.kind == "thermocouple"]
        constant = [(j, c) for j, c in thermocouples
                    if c.cjc_source != CJCSource.SCANNABLE_CHANNEL]
        # type T pairs with a constant junction (the stand's) go through the compiled
        # scaling; other types, scannable junctions and other units are finished afterwards
        type_t = [(j, c) for j, c in constant if c.thermocouple_type == "T"]
        self._tc_rows = np.array([j for j, _ in type_t], dtype=np.int64)
        self._tc_junctions = np.array([thermocouple.cold_junction_emf(float(c.cjc))
                                       for _, c in type_t])
        table_t, table_e = thermocouple.emf_table()
        self._tc_table = (table_e, table_t)  # volts → °C
        self._tc_other = [(j, c.thermocouple_type,
                           thermocouple.cold_junction_emf(float(c.cjc), c.thermocouple_type))
                          for j, c in constant if c.thermocouple_type != "T"]
        self._scaled = [(j, c.scale) for j, c in enumerate(channels) if c.scale is not None]
        self._tc_scanned = []
        for j, c in thermocouples:
            if c.cjc_source != CJCSource.SCANNABLE_CHANNEL:
                continue
            try:
                source = self.ai_channels.find(c.cjc_channel)
            except KeyError:
                source = None
            if not isinstance(source, AIChannel) or source is c or (
                    source.cjc_source == CJCSource.SCANNABLE_CHANNEL
                    and source.kind == "thermocouple"):
                raise DaqError(f"{c.name}: its cold-junction channel {c.cjc_channel!r} must "
                               "be another channel of the task, not itself compensated by a "
                               "scanned junction", DAQmxErrors.CJC_CHAN_NOT_SPECD, self.name)
            self._tc_scanned.append((j, c.thermocouple_type, channels.index(source)))
        self._tc_units = [(j, c.temperature_units) for j, c in thermocouples
                          if c.temperature_units != TemperatureUnits.DEG_C]
        self._block_header = (tuple(self.channel_names), tuple(c.unit for c in channels),
                              tuple(c.raw_scale for c in channels),
                              tuple(c.thermocouple_code for c in channels))

    def stop(self) -> None:
        """Stop the acquisition; the task can be started again."""
        self._events.stop()
        if self._running:
            self._running = False
            try:
                if self._log is not None and self._log.mode == LoggingMode.LOG:
                    self._log_acquired()  # what the card sent before the stop
            finally:
                if self._log is not None:
                    self._log.close()
            self._request(frames.config(frames.STOP, session=self._session))

    def _log_acquired(self) -> None:
        """``LOG`` mode: every sample acquired goes to the file, none to a reader."""
        self._collect()
        n = self._highest - self.in_stream.curr_read_pos
        if self._window is not None:
            n = min(n, self._window[1] - self.in_stream.curr_read_pos)
        if n > 0:
            self._take(n)

    def close(self) -> None:
        """Stop and release the task (a second close warns, as nidaqmx's does)."""
        if self._closed:
            warnings.warn(f"task {self.name} already closed", ResourceWarning, stacklevel=2)
            return
        try:
            if self._running:
                self.stop()
        finally:
            self._closed = True

    def __enter__(self) -> Task:
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._closed:
            self.close()

    # -- data ------------------------------------------------------------------------------

    def _collect(self) -> None:
        """Move this device's frames into the ring (by scan index, so order does not matter)."""
        with self._lock:
            self._collect_frames()

    def _collect_frames(self) -> None:
        if self._ring is None:
            return
        self._devices.pump(0.0)
        if self._running and (self._highest - self._renewed
                              >= frames.KEEPALIVE_PERIOD * self.actual_rate):
            # renewed on stand time (the scans received), which a lockstep run races through
            self._renewed = self._highest
            self._devices.send_config(self.device,
                                      frames.config(frames.KEEPALIVE, session=self._session))
        status = self._devices.status[self.device]
        while status:
            op, _code, session, value = frames.parse_status(status.popleft())
            if op == frames.OVERFLOW and session == self._session:
                self.in_stream.card_overflows += 1
                self.in_stream.card_lost_samples += int(value)
                self._card_overflow = True
        queue = self._devices.data[self.device]
        size, n_ch = self._ring.shape
        pos = self.in_stream.curr_read_pos
        if not queue:
            return
        # popped one by one: another thread's pump may append to the queue meanwhile
        payloads = [queue.popleft() for _ in range(len(queue))]
        words = np.frombuffer(frames.join_frames(payloads), "<u2")
        counts = np.zeros(2, np.int64)
        highest, expected = frames.store_frames(
            words, n_ch, self._ring, self._filled, pos,
            -1 if self._expected_seq is None else self._expected_seq, counts)
        reordered, late = counts.tolist()
        self.in_stream.reordered_frames += reordered
        self.in_stream.late_frames += late
        if expected >= 0:
            self._expected_seq = expected
        self._highest = max(self._highest, highest)
        if self._highest - pos > size:
            self._overwritten = True
        self.in_stream.total_samp_per_chan_acquired = self._highest

    def _trigger(self) -> StartTrigger | None:
        """The trigger the next start arms (checked as DAQmx checks it at start)."""
        ref, start = self.triggers.reference_trigger, self.triggers.start_trigger
        finite = (self.timing.samp_quant_samp_mode == AcquisitionType.FINITE
                  and not self.on_demand)
        if ref.trig_type is not None:
            if not finite:
                raise DaqError("a reference trigger needs a finite acquisition",
                               DAQmxErrors.INVALID_ATTRIBUTE_VALUE, self.name)
            if not 2 <= ref.pretrig_samples <= self.timing.samp_quant_samp_per_chan - 2:
                raise DaqError("pretrigger samples must leave at least two samples on "
                               "either side of the trigger",
                               DAQmxErrors.INVALID_ATTRIBUTE_VALUE, self.name)
            chosen: StartTrigger = ref
        elif start.trig_type is not None:
            chosen = start
        else:
            return None
        if chosen.trig_type == "analog":
            self._trigger_row(chosen)
        return chosen

    def _trigger_row(self, trigger: StartTrigger) -> int:
        source = trigger.source.strip().lstrip("/")
        for j, c in enumerate(self.ai_channels):
            if source in ("", c.name, c.physical_channel) or (
                    j == 0 and source.upper().endswith("APFI0")):
                if c.kind != "voltage":
                    break
                return j
        raise DaqError(f"the analog trigger source {trigger.source!r} is not a voltage "
                       "channel of this task", DAQmxErrors.INVALID_ATTRIBUTE_VALUE, self.name)

    def _seek_trigger(self) -> bool:
        """Look for the armed trigger in the scans received; True once it has fired.

        Scans that can no longer hold it (or its pretrigger samples) are dropped, so the
        ring never fills while the task waits for its edge.
        """
        trigger = self._armed
        assert trigger is not None and self._ring is not None and self._filled is not None
        pretrigger = getattr(trigger, "pretrig_samples", 0)
        pos, high = self.in_stream.curr_read_pos, self._highest
        if trigger.trig_type != "analog" or high - pos < 2:
            self._drop(max(pos, high - pretrigger - 1))
            return False
        row = self._trigger_row(trigger)
        size = self._ring.shape[0]
        idx = np.arange(pos, high) % size
        values = self._ring[idx, row] * (self.ai_channels[row].span / 32768.0)
        before, after = values[:-1], values[1:]
        if trigger.slope == Slope.RISING:
            hits = np.flatnonzero((before < trigger.level) & (after >= trigger.level))
        else:
            hits = np.flatnonzero((before > trigger.level) & (after <= trigger.level))
        at = hits + 1 + pos  # the first scan at or past the level
        at = at[at - pretrigger >= 0]
        if not at.size:
            self._drop(max(pos, high - pretrigger - 1))
            return False
        first = int(at[0]) - pretrigger
        self._drop(first)
        self._window = (first, first + self.timing.samp_quant_samp_per_chan)
        self._armed = None
        return True

    @property
    def _window_end(self) -> int:
        """One past the last scan of a finite acquisition's window (only asked when finite)."""
        assert self._window is not None
        return self._window[1]

    def _drop(self, upto: int) -> None:
        pos = self.in_stream.curr_read_pos
        if upto > pos:
            assert self._filled is not None
            self._filled[np.arange(pos, upto) % self._filled.size] = False
            self.in_stream.curr_read_pos = upto

    def is_task_done(self) -> bool:
        """Whether a finite acquisition has taken all its scans."""
        return self.acquisition_done()

    def wait_until_done(self, timeout: float = 10.0) -> None:
        """Wait for a finite acquisition to take its scans (−200560 past ``timeout``)."""
        deadline = None if timeout == WAIT_INFINITELY else time.monotonic() + timeout
        while not self.acquisition_done():
            if deadline is not None and time.monotonic() > deadline:
                raise DaqError("Wait Until Done did not indicate that the task was done "
                               "within the specified timeout.",
                               DAQmxErrors.WAIT_UNTIL_DONE_DOES_NOT_INDICATE_DONE, self.name)
            self._devices.pump(0.002)

    def control(self, action: int) -> None:
        """DAQmx's task state changes (``TaskMode``).

        Start, stop and abort act; verify, commit, reserve and unreserve have nothing to prepare on
        these cards.
        """
        action = int(action)
        if action == TASK_START:
            self.start()
        elif action in (TASK_STOP, TASK_ABORT, TASK_UNRESERVE):
            self.stop()
        elif action not in (TASK_VERIFY, TASK_COMMIT, TASK_RESERVE):
            raise DaqError(f"no task action {action}", DAQmxErrors.INVALID_ATTRIBUTE_VALUE,
                           self.name)

    def acquisition_done(self) -> bool:
        """DAQmx's "task done": stopped, or a finite acquisition that has taken its scans."""
        if not self._running:
            return True
        if self._window is None:
            return False
        self._collect()
        if self._armed is not None and not self._seek_trigger():
            return False
        return self._highest >= self._window[1]

    def _take(self, n: int, raw: bool = False) -> tuple[np.ndarray, int]:
        """Scale and remove ``n`` scans from the ring: (channels × n array, first index).

        ``raw``: the card's codes instead, scan-interleaved as a 6259 delivers them.
        """
        with self._lock:
            return self._take_scans(n, raw)

    def _take_scans(self, n: int, raw: bool) -> tuple[np.ndarray, int]:
        ring, filled = self._ring, self._filled
        assert ring is not None and filled is not None  # only read while running
        pos = self.in_stream.curr_read_pos
        size = ring.shape[0]
        i = pos % size
        if i + n <= size:  # the usual case: one stretch of the ring, no index arrays
            codes, ok = ring[i : i + n], filled[i : i + n].copy()
            filled[i : i + n] = False
        else:
            idx = np.arange(pos, pos + n) % size
            codes, ok = ring[idx], filled[idx]
            filled[idx] = False
        out = np.empty((codes.shape[1], n))
        frames.scale_codes(codes, self._spans, self._tc_rows, self._tc_junctions,
                           *self._tc_table, out)
        for row, kind, junction in self._tc_other:
            out[row] = thermocouple.to_celsius(out[row], junction, kind)
        for row, scale in self._scaled:
            out[row] = scale.forward(out[row])
        for row, kind, source in self._tc_scanned:  # the junction's °C, sample by sample
            out[row] = thermocouple.to_celsius(out[row], thermocouple.emf(out[source], kind),
                                               kind)
        for row, units in self._tc_units:
            out[row] = from_celsius(out[row], units)
        if not ok.all():
            missing = int((~ok).sum())
            self.in_stream.gaps += missing
            out[:, ~ok] = np.nan
            warnings.warn(DaqGapWarning(
                f"{self.name}: {missing} samples per channel lost in transfer at scans "
                f"{pos}..{pos + n - 1}"), stacklevel=3)
        self.in_stream.curr_read_pos = pos + n
        if self._log is not None:
            self._log.write(out)
        if raw:  # a lost frame's codes are 0 in a raw read: raw data has no NaN
            return np.where(ok[:, None], codes, 0).astype(np.int16).ravel(), pos
        return out, pos

    def _read_array(self, n: int, timeout: float, raw: bool = False) -> tuple[np.ndarray, int]:
        if self._closed:
            raise DaqError("the task is closed", DAQmxErrors.INVALID_TASK, self.name)
        if self._log is not None and self._log.mode == LoggingMode.LOG:
            raise DaqError("the task logs only (LOG mode): read it from its TDMS file, or "
                           "log with LOG_AND_READ", DAQmxErrors.READ_NOT_SUPPORTED_FOR_LOGGING_MODE,
                           self.name)
        if not self._running:
            self.start()
            self._implicit = True
        deadline = None if timeout == WAIT_INFINITELY else time.monotonic() + timeout
        on_demand = self.on_demand
        finite = self._window is not None
        if on_demand:  # the scans taken from now on: a software-timed read is current
            self._collect()
            self._overwritten = False
            self.in_stream.curr_read_pos = max(self.in_stream.curr_read_pos, self._highest)
            n = 1 if n == READ_ALL_AVAILABLE else n
        elif finite and self._armed is None and n != READ_ALL_AVAILABLE and n > 0 and (
                self.in_stream.curr_read_pos >= self._window_end):
            raise DaqReadError(_BEYOND_FINAL, DAQmxErrors.SAMPLES_WILL_NEVER_BE_AVAILABLE, 0,
                               self.name)
        while True:
            self._collect()
            if self._armed is not None and not self._seek_trigger():
                if deadline is not None and time.monotonic() >= deadline:
                    raise DaqReadError("Some or all of the samples requested have not yet "
                                       "been acquired: the trigger has not fired.",
                                       DAQmxErrors.SAMPLES_NOT_YET_AVAILABLE, 0, self.name)
                self._devices.pump(0.002)
                continue
            if self._card_overflow:
                self._card_overflow = False
                raise DaqReadError(
                    "Onboard device memory overflow: the card's FIFO filled because its "
                    "samples could not leave on the bus; the lost samples read as NaN.",
                    DAQmxErrors.INPUT_FIFO_OVERFLOW_2, 0, self.name)
            if self._overwritten:
                self._overwritten = False
                assert self._ring is not None
                size = self._ring.shape[0]
                self.in_stream.curr_read_pos = self._highest - size
                raise DaqReadError(
                    "The application is not able to keep up with the hardware acquisition: "
                    "samples were overwritten before they were read.",
                    DAQmxErrors.SAMPLES_NO_LONGER_AVAILABLE, 0, self.name)
            available = self._highest - self.in_stream.curr_read_pos
            want = n
            if n == READ_ALL_AVAILABLE:
                want = available if not finite or self.in_stream.read_all_avail_samp else (
                    self._window_end - self.in_stream.curr_read_pos)
            if finite:
                want = min(want, self._window_end - self.in_stream.curr_read_pos)
            if available >= want:
                return self._take(want, raw)
            if deadline is not None and time.monotonic() >= deadline:
                raise DaqReadError(
                    f"Some or all of the samples requested have not yet been acquired "
                    f"({available} of {want} available).",
                    DAQmxErrors.SAMPLES_NOT_YET_AVAILABLE, 0, self.name)
            self._devices.pump(0.002)

    def read(self, number_of_samples_per_channel=None, timeout: float = 10.0):
        """Read samples: scalars and lists shaped as nidaqmx's ``read`` returns them."""
        n = 1 if number_of_samples_per_channel is None else number_of_samples_per_channel
        data, _ = self._read_array(n, timeout)
        n_ch = data.shape[0]
        if number_of_samples_per_channel is None:
            return float(data[0, 0]) if n_ch == 1 else data[:, 0].tolist()
        return data[0].tolist() if n_ch == 1 else data.tolist()

    def read_waveform(self, number_of_samples_per_channel: int = READ_ALL_AVAILABLE,
                      timeout: float = 10.0):
        """Read an ``nitypes`` AnalogWaveform per channel, as nidaqmx's ``read_waveform`` does.

        One waveform for one channel, else a list, with t0, Δt, channel name and units.
        """
        from .waveform import waveforms

        data, first = self._read_array(number_of_samples_per_channel, timeout)
        out = waveforms(self, data, first)
        return out[0] if len(out) == 1 else out

    # -- events ----------------------------------------------------------------------------

    def register_every_n_samples_acquired_into_buffer_event(self, sample_interval: int,
                                                            callback_method) -> None:
        """Call ``callback_method`` each time another ``sample_interval`` scans are in.

        ``callback_method(task, event_type, number_of_samples, callback_data)``; None unregisters.
        """
        self._events.register_every_n(sample_interval, callback_method)

    def register_every_n_samples_transferred_from_buffer_event(self, sample_interval: int,
                                                               callback_method) -> None:
        """Refused: an output task's event (DAQmx's error for an input task)."""
        raise DaqError("Every N Samples Transferred From Buffer is an output task's event",
                       DAQmxErrors.EVERY_N_SAMPS_TRANSFERRED_FROM_BUFFER_NOT_FOR_INPUT,
                       self.name)

    def register_done_event(self, callback_method) -> None:
        """Call ``callback_method`` once a finite acquisition has taken its scans.

        ``callback_method(task, status, callback_data)``; None unregisters.
        """
        self._events.register_done(callback_method)

    def align(self, host_time: float) -> None:
        """The task's first sample was taken at host time ``host_time`` (its start).

        Blocks are then on the host's time base instead of the card's own clock.
        """
        self.time_offset = host_time - self.t_start

    def read_block(self, number_of_samples_per_channel: int = READ_ALL_AVAILABLE,
                   timeout: float = 10.0) -> SampleBlock:
        """The same samples as a SampleBlock on the stand's time base."""
        data, first = self._read_array(number_of_samples_per_channel, timeout)
        names, units, raw_scale, thermocouples = self._block_header
        return SampleBlock(
            self.name, self.t_start + self.time_offset + first / self.actual_rate,
            self.actual_rate, names, units,
            np.ascontiguousarray(data.T),
            # volts per raw code of each voltage channel (None: not linear), so a recorder
            # can keep the 16-bit codes and give back the same floats
            meta={"device": self.device, "first_sample": first, "raw_scale": raw_scale,
                  "thermocouple": thermocouples},
        )
