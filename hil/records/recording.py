"""Recording every stream to TDMS (npTDMS), and reading it back as the same SampleBlocks.

Layout: one group per stream, one channel per stream channel, with NI's waveform properties
(``wf_start_time``, ``wf_increment``, ``wf_start_offset``, ``wf_samples``, ``unit_string``,
``NI_ChannelName``, ``NI_UnitDescription``) so LabVIEW, DIAdem and npTDMS's
``as_dataframe(time_index=True)`` read every channel as a waveform on stand time. The
bookkeeping that makes :func:`read_blocks` return exactly the blocks the live run saw (bit
for bit) sits in a group of its own, ``STREAM.blocks``: the block boundaries
(``block_t0``, ``block_n``) and an irregular stream's sample times.

Discontinuities are shown as NI's tools show them: a sample lost on the way is NaN in its
place on the time axis (a break in the plotted line, never a value); a time jump in a regular
stream opens a new waveform group, ``STREAM~1``, with its own start. Events (safety trips,
scenario milestones, diagnoses) go to the ``events`` group. The scenario and configuration
are file properties.

Data is written in segments, one per second of stand time, so a killed run keeps all but
its last second.
"""

from __future__ import annotations

import contextlib
import functools
import io
import logging
import pickle
import queue
import shutil
import signal
import struct
import sys
import threading
from collections import defaultdict
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from nptdms import ChannelObject, GroupObject, RootObject, TdmsFile, TdmsWriter

from drivers.ni6259 import thermocouple
from drivers.streams import SampleBlock
from hil.records import jsonout
from hil.stand.one_core import unpinned

EVENTS = "events"
#: Free space (MB) below which a run stops instead of writing on: a few minutes of recording.
MIN_FREE_MB = 32.0
#: Segments (seconds of recording) handed over but not yet on the pipe at which the run stops.
BACKLOG = 10
#: Seconds the end of a run waits for a writer to take what is still to be written.
DRAIN_TIMEOUT = 60.0
log = logging.getLogger(__name__)


#: Units whose values are whole numbers by construction: stored as int32, read back exactly.
INTEGER_UNITS = {"counts", "bits", "code", "samples"}


class RecorderError(RuntimeError):
    """The recording cannot go on: its writer died, or the disk is (nearly) full."""


class Recorder:
    """Buffers blocks and events; a writer process writes a TDMS segment every second.

    The writer is a process of its own (not a thread): building a TDMS segment is a few tens
    of milliseconds of Python, which in a thread would hold the interpreter lock and delay the
    control loop by as much. The loop only hands over its buffers once a second, to a sender
    thread that puts them on the pipe: a pipe holds 64 KiB, so while the writer is busy (a slow
    disk, a starved core) a send from the loop itself would wait for it, and the loop with it.
    A writer :data:`BACKLOG` segments behind is a failure of a ``realtime`` run, like a dead
    one; a lockstep run waits for it instead (its time is its own, and its memory is bounded
    that way). If the run is killed, the writer sees the pipe close and finishes the file.
    """

    def __init__(self, path: str | Path, properties: dict[str, object],
                 segment_seconds: float = 1.0, min_free_mb: float = MIN_FREE_MB,
                 realtime: bool = False) -> None:
        import subprocess
        import sys

        self.path = Path(path)
        self.segment_seconds = segment_seconds
        self.realtime = realtime
        self.min_free = min_free_mb * 1e6
        self._pending: dict[str, list[SampleBlock]] = defaultdict(list)
        self._events: list[tuple[float, str, str]] = []
        self._last_flush = 0.0
        self.closed = False
        # A plain child process, not multiprocessing: that would re-import the caller's
        # main module (a script without a __main__ guard, or stdin) in the child. Started
        # beside a lockstep stand, it would inherit the stand's one core and take its time
        # from the stand's; it is told the cores to go back to instead.
        cores = unpinned()
        self._process = subprocess.Popen(
            [sys.executable, "-m", "hil.records.recording", str(self.path),
             ",".join(map(str, sorted(cores))) if cores else ""],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            # its own session: a Ctrl-C at the terminal goes to the bridge, which answers it
            # with the safe stop and then closes the file; the pipe is the writer's lifeline
            start_new_session=True)
        self._conn = _Pipe(self._process.stdout, self._process.stdin)
        self._conn.send(properties)
        self._expect("ready")
        self._outbox: queue.Queue[object] = queue.Queue()
        #: messages handed to the sender and not yet on the pipe, and its signal when one is
        self._in_flight = 0
        self._sent = threading.Condition()
        self._send_error: BaseException | None = None
        self._sender = threading.Thread(target=self._send_all, name="tdms-sender", daemon=True)
        self._sender.start()

    def _send_all(self) -> None:
        """The sender thread: every message of the outbox onto the pipe, in order."""
        while (message := self._outbox.get()) is not None:
            try:
                if self._send_error is None:
                    self._conn.send(message)
            except (OSError, ValueError) as exc:  # a dead writer: its pipe is broken
                self._send_error = exc
            with self._sent:
                self._in_flight -= 1
                self._sent.notify_all()

    def _send(self, message: object) -> None:
        """Queue a message for the pipe (``None`` ends the sender, and is not counted)."""
        if message is None:
            self._outbox.put(None)
            return
        with self._sent:
            self._in_flight += 1
        self._outbox.put(message)

    def _wait_sent(self, below: int, timeout: float) -> None:
        """Wait until fewer than ``below`` messages are still to go on the pipe."""
        with self._sent:
            if not self._sent.wait_for(lambda: self._in_flight < below, timeout):
                raise RecorderError(f"the TDMS writer took no data for {timeout:g} s; "
                                    f"{self.path} holds what it wrote before")

    def _catch_up(self) -> None:
        """The writer is BACKLOG segments behind: trip a real-time run, hold a lockstep one."""
        if self.realtime:
            raise RecorderError(f"the TDMS writer is {self._in_flight} segments behind the run "
                                f"(a disk or a core too slow for {self.path})")
        self._wait_sent(BACKLOG, DRAIN_TIMEOUT)

    def _drain(self, timeout: float = DRAIN_TIMEOUT) -> None:
        """Wait until everything handed over is on the pipe (the writer may still be writing)."""
        self._wait_sent(1, timeout)
        self._check_sent()

    def _check_sent(self) -> None:
        """A failed send (a broken pipe: the writer is gone) is the run's failure."""
        if self._send_error is not None:
            raise RecorderError(f"the TDMS writer cannot be reached ({self._send_error}); "
                                f"{self.path} holds what it wrote before")

    def _expect(self, what: str) -> None:
        try:
            reply = self._conn.recv()
        except EOFError:
            reply = "the writer process ended"
        if reply != what:
            raise RuntimeError(f"TDMS writer for {self.path}: {reply}")

    def add(self, block: SampleBlock) -> None:
        """Queue a block for the next segment."""
        if block.n_samples:
            self._pending[block.stream].append(block)

    def event(self, t: float, kind: str, text: str, candidates: tuple[str, ...] = ()) -> None:
        """An event at stand time ``t``.

        ``candidates`` (a diagnosis's) are for the collection policy, which triggers on detections
        (:mod:`hil.records.collection`).
        """
        self._events.append((t, kind, text))

    def tick(self, t: float) -> None:
        """Call with stand time; hands a segment to the writer once a second has gathered."""
        if t - self._last_flush >= self.segment_seconds:
            self._hand_over(live=True)
            self._last_flush = t

    def _hand_over(self, live: bool = False) -> None:
        """One segment to the writer, after checking that it lives and has room to write.

        A dead writer, one that has fallen behind, or a disk about to fill is a failure of the
        run (the loop answers it with the safe stop) found within a second, not a file found
        short afterwards. Once the run has ended (``live`` false) a writer behind is waited for.
        """
        status = self._process.poll()
        if status is not None:
            raise RecorderError(f"the TDMS writer process ended (status {status}); "
                                f"{self.path} holds what it wrote before")
        self._check_sent()
        if live and self._in_flight >= BACKLOG:
            self._catch_up()
        if self.min_free > 0:
            free = shutil.disk_usage(self.path.parent).free
            if free < self.min_free:
                raise RecorderError(f"low disk: {free / 1e6:.1f} MB free beside {self.path} "
                                    f"(the recording needs {self.min_free / 1e6:g} MB)")
        if self._pending or self._events:
            batches = {stream: Batch.of(blocks) for stream, blocks in self._pending.items()
                       if blocks}
            self._send(("segment", batches, self._events))
            self._pending, self._events = defaultdict(list), []

    def flush(self) -> None:
        """Write everything gathered so far, and wait until it is on disk."""
        self._hand_over()
        self._send(("flush",))
        self._drain()
        self._expect("flushed")

    def close(self, properties: dict[str, object] | None = None) -> None:
        """Write what is pending and close the file, with ``properties`` at its root."""
        if self.closed:
            return
        self.closed = True
        try:
            self._hand_over()
            self._send(("close", properties or {}))
            self._drain()
            self._expect("closed")
        finally:
            self._send(None)
            self._sender.join(timeout=30)
            self._conn.close()
            self._process.wait(timeout=30)


@dataclass
class Batch:
    """One stream's blocks of a segment, joined for the pipe.

    Pickling a hundred small blocks a second per stream cost more than joining them.

    ``header`` is the first block without its samples (rate, channels, units, meta).
    """

    header: SampleBlock
    data: np.ndarray
    t0s: np.ndarray
    counts: np.ndarray
    times: np.ndarray | None  # irregular streams: every sample's time

    @classmethod
    def of(cls, blocks: list[SampleBlock]) -> Batch:
        """Blocks of one stream joined into one batch."""
        first = blocks[0]
        regular = first.rate is not None
        header = replace(first, data=first.data[:0],
                         timestamps=None if regular else first.timestamps[:0])
        return cls(header, np.concatenate([b.data for b in blocks], axis=0),
                   np.array([b.t0 for b in blocks], dtype=float),
                   np.array([b.n_samples for b in blocks], dtype=np.int64),
                   None if regular else np.concatenate([b.times() for b in blocks]))


class _Pipe:
    """Length-prefixed pickles over a pair of byte streams (the child's stdin and stdout)."""

    def __init__(self, reader, writer) -> None:
        self.reader, self.writer = reader, writer

    def send(self, obj: object) -> None:
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        self.writer.write(struct.pack("<Q", len(data)) + data)
        self.writer.flush()

    def recv(self) -> object:
        head = self.reader.read(8)
        if len(head) < 8:
            raise EOFError
        (n,) = struct.unpack("<Q", head)
        data = self.reader.read(n)
        if len(data) < n:
            raise EOFError
        return pickle.loads(data)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.writer.close()


def _writer_main(path: str, properties: dict[str, object], conn) -> None:
    """The writer process: segments arrive on ``conn``; EOF (a killed parent) closes the file."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when the file ends
    try:
        writer = SegmentWriter(path, properties)
    except Exception as exc:
        conn.send(f"cannot create the file: {exc}")
        return
    # the compiled scaling a thermocouple channel's check loads, before the run starts: a
    # first segment that loads it (seconds where numba's cache is cold) holds up the next
    thermocouple.warm_up()
    conn.send("ready")
    try:
        while True:
            try:
                message = conn.recv()
            except (EOFError, OSError):
                break
            if message[0] == "segment":
                writer.write(message[1], message[2])
            elif message[0] == "flush":
                conn.send("flushed")
            elif message[0] == "close":
                writer.close(message[1])
                conn.send("closed")
                return
    except Exception as exc:
        with contextlib.suppress(OSError):
            conn.send(f"write failed: {exc}")
    writer.close({})


#: The group beside each stream's that keeps its bookkeeping (block boundaries, the sample
#: times of an irregular stream, gap positions), so the stream's own group holds waveforms
#: only and NI's tools (and npTDMS's ``as_dataframe(time_index=True)``) index all of it.
BLOCKS = ".blocks"
#: the group of a stream's channels kept continuously after a detection (hil.records.collection);
#: it reads back as the stream itself
TRIGGERED = ".triggered"
#: A regular stream whose next block does not start where the last one ended (a clock
#: step, a restart) goes on in a new waveform group ``stream~1``, ``stream~2``…: one
#: waveform has one start and one increment, and a jump inside it would misplace every
#: later sample in LabVIEW and DIAdem. :func:`read_blocks` joins the parts again.
PART = "~"


class SegmentWriter:
    """Turns batches of blocks into TDMS segments (the writer process's side)."""

    def __init__(self, path: str, properties: dict[str, object]) -> None:
        self.path = Path(path)
        self._writer = TdmsWriter(str(self.path))
        self._writer.__enter__()
        self._described: set[str] = set()
        self._kinds: dict[tuple[str, str], tuple[str, float | None]] = {}
        self._written: dict[str, int] = {}
        #: per stream: its current part, the stand time its next block should start at
        self._part: dict[str, int] = {}
        self._next_t0: dict[str, float] = {}
        self._first_t0: dict[str, float] = {}
        self.start_time = datetime.now(timezone.utc)
        root = {k: (jsonout.dumps(v) if isinstance(v, dict | list) else v)
                for k, v in properties.items()}
        root["datetime"] = np.datetime64(self.start_time.replace(tzinfo=None), "us")
        self._writer.write_segment([RootObject(root)])
        self.closed = False

    def write(self, batches: dict[str, Batch], events: list[tuple[float, str, str]]) -> None:
        """One TDMS segment of ``batches`` and ``events``."""
        objects: list = []
        for stream, batch in batches.items():
            for part, piece in self._split_at_jumps(stream, batch):
                objects += self._objects(stream, part, piece)
        if events:
            t, kind, text = zip(*events, strict=True)
            objects += [GroupObject(EVENTS, {}),
                        ChannelObject(EVENTS, "time", np.array(t, dtype=float),
                                      {"unit_string": "s"}),
                        ChannelObject(EVENTS, "kind", np.array(kind)),
                        ChannelObject(EVENTS, "text", np.array(text))]
        if objects:
            self._writer.write_segment(objects)

    def _split_at_jumps(self, stream: str, batch: Batch) -> list[tuple[int, Batch]]:
        """The batch cut where a regular stream's time does not run on.

        That is, at a block that does not start half a sample from where the last ended; each cut
        opens the next part.
        """
        part = self._part.get(stream, 0)
        rate = batch.header.rate
        if not rate:
            return [(part, batch)]
        n = len(batch.counts)
        starts = np.concatenate(([0], np.cumsum(batch.counts)))
        ends = batch.t0s + batch.counts / rate
        expected = np.concatenate(([self._next_t0.get(stream, batch.t0s[0])], ends[:-1]))
        jump = np.abs(batch.t0s - expected) > 0.5 / rate
        self._next_t0[stream] = float(ends[-1])
        out: list[tuple[int, Batch]] = []
        lo = 0
        for k in range(1, n + 1):
            if k < n and not jump[k]:
                continue
            piece = batch if (lo == 0 and k == n) else replace(
                batch, data=batch.data[int(starts[lo]):int(starts[k])],
                t0s=batch.t0s[lo:k], counts=batch.counts[lo:k])
            if jump[lo]:
                part += 1
            out.append((part, piece))
            lo = k
        self._part[stream] = part
        return out

    def _objects(self, stream: str, part: int, batch: Batch) -> list:
        group = stream if not part else f"{stream}{PART}{part}"
        first = batch.header
        objects: list = []
        group_props = {}
        if group not in self._described:
            group_props = {"rate": first.rate or 0.0, "regular": first.rate is not None,
                           "stream": stream.removesuffix(TRIGGERED), "part": part}
            if stream.endswith(TRIGGERED):
                group_props["collection"] = "triggered"
            self._described.add(group)
            self._first_t0[group] = float(batch.t0s[0])
            self._written[group] = 0
        objects.append(GroupObject(group, group_props))
        data = batch.data
        exact_at: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        t0 = self._first_t0[group]
        written = self._written[group] + data.shape[0]
        opening = self._written[group] == 0
        for j, (name, unit) in enumerate(zip(first.channels, first.units, strict=True)):
            kind, scale = self._kind(stream, name, unit, first, j)
            column = data[:, j]
            # TDMS keeps an object's properties from segment to segment: the waveform's
            # description goes with its first segment, then only its growing length
            props: dict[str, object] = {"wf_samples": written}
            if opening:
                props.update({
                    "unit_string": unit,
                    "NI_ChannelName": name,
                    "NI_UnitDescription": unit,
                    # the waveform: its first sample at stand time t0
                    "wf_start_offset": t0,
                    "wf_start_time": np.datetime64(self.start_time.replace(tzinfo=None), "us")
                    + np.timedelta64(round(t0 * 1e6), "us"),
                })
                if first.rate:
                    props["wf_increment"] = 1.0 / first.rate
                if kind == "tc32":
                    tc_type, cjc, per_code = scale
                    props.update({"hil_tc_type": tc_type, "hil_tc_cjc": cjc,
                                  "hil_raw_scale": per_code})
                elif kind == "volts32":
                    props["hil_raw_scale"] = scale
            if kind in ("tc32", "volts32"):
                # float32 of a code's value: NI's tools read degrees or volts, a lost sample
                # is NaN — no value — where an int16 code would have read 0 V, and the reader
                # finds the code again and gives back the driver's own float64 reading; a
                # sample the code does not give back (a saturated thermocouple, a velocity
                # past float32's 24 bits) is kept exactly in the bookkeeping group
                stored = column.astype(np.float32)
                objects.append(ChannelObject(group, name, stored, props))
                exact = _inexact(column, stored, kind, scale)
                if exact.size:
                    exact_at[name] = (self._written[group] + exact, column[exact])
            elif kind == "int32":
                objects.append(ChannelObject(group, name, column.astype(np.int32), props))
            else:
                objects.append(ChannelObject(group, name, np.ascontiguousarray(column),
                                             props))
        self._written[group] = written
        books = group + BLOCKS
        objects.append(GroupObject(books, {}))
        if batch.times is not None:
            objects.append(ChannelObject(books, "time", batch.times, {"unit_string": "s"}))
        objects.append(ChannelObject(books, "block_t0", batch.t0s, {"unit_string": "s"}))
        objects.append(ChannelObject(books, "block_n", batch.counts.astype(np.int32)))
        for name, (at, values) in exact_at.items():
            objects.append(ChannelObject(books, f"{name}{EXACT_AT}", at.astype(np.int64)))
            objects.append(ChannelObject(books, f"{name}{EXACT}", values))
        return objects

    def _kind(self, stream: str, name: str, unit: str, block: SampleBlock,
              j: int) -> tuple[str, float | None]:
        """How a channel is stored, decided once (TDMS keeps one type per channel)."""
        key = (stream, name)
        if key not in self._kinds:
            scales = block.meta.get("raw_scale")
            thermocouples = block.meta.get("thermocouple")
            if thermocouples and thermocouples[j]:
                self._kinds[key] = ("tc32", tuple(thermocouples[j]))
            elif scales and scales[j]:
                self._kinds[key] = ("volts32", float(scales[j]))
            elif unit in INTEGER_UNITS:
                self._kinds[key] = ("int32", None)
            else:
                self._kinds[key] = ("float64", None)
        return self._kinds[key]

    def close(self, properties: dict[str, object]) -> None:
        """Write the root ``properties`` and close the file."""
        if self.closed:
            return
        if properties:
            self._writer.write_segment([RootObject(
                {k: (jsonout.dumps(v) if isinstance(v, dict | list) else v)
                 for k, v in properties.items()})])
        self._writer.__exit__(None, None, None)
        self.closed = True


_BOOKKEEPING = {"block_t0", "block_n", "time"}
#: bookkeeping of a float32 thermocouple channel: the samples whose code does not give the
#: reading back (a saturated input), by index, with their exact value
EXACT_AT, EXACT = ".exact_at", ".exact"


def _inexact(column: np.ndarray, stored: np.ndarray, kind: str, scale) -> np.ndarray:
    """Indices where reading ``stored`` back through its code misses ``column``."""
    back = _from_tc32(stored, scale) if kind == "tc32" else _from_volts32(stored, scale)
    same = (back == column) | (np.isnan(back) & np.isnan(column))
    return np.flatnonzero(~same)


def _from_volts32(stored: np.ndarray, scale: float) -> np.ndarray:
    return np.rint(np.asarray(stored, dtype=np.float64) / scale) * scale


def _from_tc32(stored: np.ndarray, scale: tuple) -> np.ndarray:
    tc_type, cjc, per_code = scale
    codes = thermocouple.to_code(stored, str(tc_type), float(cjc), float(per_code))
    return thermocouple.from_code(codes, str(tc_type), float(cjc), float(per_code))


def _column(channel) -> np.ndarray:
    """A channel's values as the live run had them.

    Card volts back on their 16-bit code, which is what the driver gave; older recordings kept the
    codes themselves.
    """
    props = channel.properties
    if "hil_tc_type" in props:
        return _from_tc32(np.asarray(channel[:], dtype=np.float64),
                          (props["hil_tc_type"], props["hil_tc_cjc"], props["hil_raw_scale"]))
    if "hil_raw_scale" in props:
        return _from_volts32(channel[:], float(props["hil_raw_scale"]))
    if props.get("NI_Scaling_Status") == "unscaled":
        raw = channel.read_data(scaled=False).astype(np.float64)
        return raw * float(props["NI_Scale[0]_Linear_Slope"])
    return np.asarray(channel[:], dtype=np.float64)


class RecordingError(ValueError):
    """A file that is not a readable recording of a run (or lacks what is asked of it)."""


#: A TDMS segment's lead-in: tag, table-of-contents mask, version, next-segment and raw-data
#: offsets (NI's TDMS file format reference).
_LEAD_IN = struct.Struct("<4siiQQ")
_VERSIONS = (4712, 4713)


@functools.lru_cache(maxsize=1)
def _open(path: str, mtime_ns: int, size: int) -> tuple[TdmsFile, tuple[str, ...]]:
    try:
        return TdmsFile.read(path), ()
    except Exception as exc:  # npTDMS rejects the whole file for one bad segment
        data = Path(path).read_bytes()
        whole, lost = _whole_segments(data)
        if not whole:
            raise RecordingError(f"{path}: not a readable TDMS file ({exc})") from None
        return TdmsFile.read(io.BytesIO(b"".join(whole))), tuple(lost)


def open_tdms(path: str | Path) -> TdmsFile:
    """The recording as npTDMS reads it; where a segment is damaged, every whole segment.

    Each segment the recorder writes carries its own metadata (npTDMS writes a new object
    list every time), so the segments that read alone read together without the bad one:
    a corrupt second costs that second, not the run. :func:`damage` says what was lost.
    """
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise RecordingError(f"{path}: {exc.strerror}") from None
    return _open(str(p), st.st_mtime_ns, st.st_size)[0]


def damage(path: str | Path) -> list[str]:
    """What :func:`open_tdms` had to leave out of ``path`` (empty for a whole file)."""
    st = Path(path).stat()
    return list(_open(str(Path(path)), st.st_mtime_ns, st.st_size)[1])


def _whole_segments(data: bytes) -> tuple[list[bytes], list[str]]:
    """The segments of ``data`` that read on their own, and a line for each that does not."""
    whole: list[bytes] = []
    lost: list[str] = []
    pos, n = 0, 0
    while pos + _LEAD_IN.size <= len(data):
        n += 1
        tag, _toc, version, next_offset, raw_offset = _LEAD_IN.unpack_from(data, pos)
        end = pos + _LEAD_IN.size + next_offset
        segment = data[pos:end]
        ok = (tag == b"TDSm" and version in _VERSIONS and raw_offset <= next_offset
              and end <= len(data))
        if ok:
            try:
                TdmsFile.read(io.BytesIO(segment))
            except Exception:
                ok = False
        if ok:
            whole.append(segment)
            pos = end
            continue
        following = data.find(b"TDSm", pos + 4)
        stop = following if following >= 0 else len(data)
        what = "cut short" if end > len(data) and following < 0 else "damaged"
        lost.append(f"segment {n} (bytes {pos}–{stop}) is {what} and was left out")
        pos = stop
    return whole, lost


def read_blocks(path: str | Path) -> dict[str, list[SampleBlock]]:
    """Every recorded stream as the list of blocks the live run produced.

    Its parts, the waveforms a time jump started, joined in the order they were written.
    """
    tdms = open_tdms(path)
    groups = {g.name: g for g in tdms.groups()}
    out: dict[str, list[SampleBlock]] = {}
    for group in groups.values():
        if group.name == EVENTS or group.name.endswith(BLOCKS):
            continue
        books = groups.get(group.name + BLOCKS, group)  # older files kept them inline
        if "block_n" not in books:
            continue
        stream = str(group.properties.get("stream", group.name))
        blocks = _group_blocks(stream, group, books)
        if blocks:
            out.setdefault(stream, []).extend(blocks)
    return out  # parts in the order they were written: groups keep their file order


def _group_blocks(stream: str, group, books) -> list[SampleBlock]:
    names = [c.name for c in group.channels()
             if c.name not in _BOOKKEEPING and not c.name.endswith(".gaps")]
    if not names:
        return []
    regular = bool(group.properties.get("regular", True))
    rate = float(group.properties.get("rate", 0.0)) if regular else None
    columns = [_column(group[n]) for n in names]
    # a killed run's last segment may be cut short: keep only the blocks whose every
    # sample made it to disk (all but the last second, by the one-second segments)
    available = min(len(c) for c in columns)
    data = np.column_stack([c[:available] for c in columns])
    for j, n in enumerate(names):
        if f"{n}{EXACT_AT}" in books:
            at = books[f"{n}{EXACT_AT}"][:].astype(np.int64)
            keep = at < available
            data[at[keep], j] = books[f"{n}{EXACT}"][:][keep]
        # older files: the positions of NaN samples
        if f"{n}.gaps" in group:
            gaps = group[f"{n}.gaps"][:].astype(np.int64)
            data[gaps[gaps < available], j] = np.nan
    units = tuple(str(group[n].properties.get("unit_string", "")) for n in names)
    times = books["time"][:] if not regular else None
    if times is not None:
        available = min(available, len(times))
    t0s, ns = books["block_t0"][:], books["block_n"][:]
    blocks = []
    start = 0
    for t0, n in zip(t0s[: len(ns)], ns[: len(t0s)], strict=True):
        n = int(n)
        if start + n > available:
            break
        blocks.append(SampleBlock(
            stream, float(t0), rate, tuple(names), units, data[start : start + n],
            None if times is None else times[start : start + n]))
        start += n
    return blocks


def read_events(path: str | Path) -> list[tuple[float, str, str]]:
    """A recording's events: time, kind, text."""
    tdms = open_tdms(path)
    if EVENTS not in [g.name for g in tdms.groups()]:
        return []
    g = tdms[EVENTS]
    return list(zip(g["time"][:].tolist(), g["kind"][:].tolist(), g["text"][:].tolist(),
                    strict=True))


def read_properties(path: str | Path) -> dict[str, object]:
    """A recording's root properties."""
    return dict(open_tdms(path).properties)


if __name__ == "__main__":  # the writer process (started by Recorder)
    if len(sys.argv) > 2 and sys.argv[2]:  # off the core of the stand that started it
        import os

        with contextlib.suppress(OSError, AttributeError):
            os.sched_setaffinity(0, {int(c) for c in sys.argv[2].split(",")})
    _conn = _Pipe(sys.stdin.buffer, sys.stdout.buffer)
    _writer_main(sys.argv[1], _conn.recv(), _conn)
