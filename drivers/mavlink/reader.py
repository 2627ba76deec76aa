"""Reading a flight into an aircraft-state stream.

A MAVLink tlog (with or without a preamble), an ArduPilot DataFlash log of any generation (binary
``.bin`` or text ``.log``), a PX4 ULog (``.ulg``, through pyulog), or live UDP (:mod:`.live`). The
format is told from the file's first bytes, not its name.

What pymavlink does on damaged logs (shared/reference/mavlink-erits.md §1.5) is handled here:
BAD_DATA messages are counted and reported; the tlog reader's silent early stop after a
corrupt timestamp is detected (bytes consumed against the file size) and the rest of the file
is recovered with a bare MAVLink parser — vehicle time does not need the tlog's timestamps;
DataFlash values are range-checked (it has no checksum); a truncated log ends cleanly with a
note; a file pymavlink cannot open gives a :class:`MavlinkSourceError` naming it.
"""

from __future__ import annotations

import contextlib
import os
import struct
from pathlib import Path

from .log import AircraftLog, LogReport, MavlinkSourceError, state_block
from .state import StateBuilder, apply_dataflash, apply_mavlink

TLOG_TYPES = ["SERVO_OUTPUT_RAW", "VFR_HUD", "SCALED_PRESSURE", "RAW_IMU", "SCALED_IMU",
              "ATTITUDE", "RPM", "HEARTBEAT", "PARAM_VALUE", "BAD_DATA"]
DATAFLASH_TYPES = ["RCOU", "ARSP", "BARO", "IMU", "ATT", "RPM", "HELI", "MODE", "PARM"]


@contextlib.contextmanager
def _quiet_stderr():
    """DFReader prints 'bad header' floods straight to fd 2: keep them out of the console."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def read_log(path: str | Path, stream: str = "aircraft") -> AircraftLog:
    """Read a whole ``.tlog`` or ``.bin`` log into an aircraft-state block and a report."""
    path = Path(path)
    if path.is_dir():
        raise MavlinkSourceError(f"{path}: a folder, not a log file")
    if not path.is_file():
        raise MavlinkSourceError(f"{path}: no such log file")
    size = path.stat().st_size
    if size == 0:
        raise MavlinkSourceError(f"{path}: the file is empty")
    kind = log_format(path)
    if kind == "ulog":
        from .ulog import read_ulog

        return read_ulog(path, stream)
    log = _read_tlog(path, stream) if kind == "tlog" else _read_dataflash(path, stream, kind)
    real = log.report.messages - log.report.bad_data + log.report.recovered_messages
    if real <= 0:
        if kind == "tlog":
            text = " (it is text)" if _is_text(path) else ""
            raise MavlinkSourceError(f"{path}: no MAVLink, DataFlash or ULog messages in its "
                                     f"{size} bytes: not a flight log{text}")
        raise MavlinkSourceError(f"{path}: a DataFlash header, then no readable message in "
                                 f"its {size} bytes")
    return log


#: A file's first bytes → its format.
_ULOG_MAGIC = b"ULog\x01\x12\x35"
_DATAFLASH_MAGIC = b"\xa3\x95"


def log_format(path: Path) -> str:
    """``ulog``, ``dataflash`` (binary), ``dataflash-text`` or ``tlog``, from the content."""
    with path.open("rb") as f:
        head = f.read(64)
    if head.startswith(_ULOG_MAGIC):
        return "ulog"
    if head.startswith(_DATAFLASH_MAGIC):
        return "dataflash"
    if head.lstrip().startswith(b"FMT,"):
        return "dataflash-text"
    return "tlog"


def _is_text(path: Path) -> bool:
    with path.open("rb") as f:
        head = f.read(4096)
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True


#: A tlog record's timestamp is µs since 1970; one between 2000 and 2100 followed by a
#: MAVLink start byte is where the records begin.
_TLOG_EPOCH = (946684800e6, 4102444800e6)
_MAVLINK_MAGIC = (0xFE, 0xFD)


def _tlog_start(path: Path) -> int:
    """Where a tlog's first record begins.

    0, or past a few bytes some tools write first (pymavlink's file reader would read them as a
    timestamp and lose its footing).
    """
    with path.open("rb") as f:
        head = f.read(65536)
    for i in range(max(0, len(head) - 9)):
        (stamp,) = struct.unpack_from(">Q", head, i)
        if _TLOG_EPOCH[0] <= stamp <= _TLOG_EPOCH[1] and head[i + 8] in _MAVLINK_MAGIC:
            return i
    return 0


def _read_tlog(path: Path, stream: str) -> AircraftLog:
    from pymavlink import mavutil

    report = LogReport(str(path), size=path.stat().st_size)
    sb = StateBuilder()
    try:
        log = mavutil.mavlogfile(str(path))
    except Exception as exc:
        raise MavlinkSourceError(f"{path}: pymavlink cannot open it as a tlog ({exc})") from None
    start = _tlog_start(path)
    if start:
        log.f.seek(start)
        report.notes.append(f"{start} bytes before the first tlog record were skipped")
    after_bad = False
    last_offset = 0  # where the last message pymavlink gave us ended
    wanted = set(TLOG_TYPES)
    try:
        while True:
            # every message (not only the wanted ones): where the last one ended is the test
            # for the reader's silent early stop
            msg = log.recv_match(blocking=False)
            if msg is None:
                break
            last_offset = log.f.tell()
            report.messages += 1
            if msg.get_type() not in wanted:
                continue
            if msg.get_type() == "BAD_DATA":
                report.bad_data += 1
                after_bad = True
                continue
            if after_bad:
                from .state import FLAG_AFTER_BAD_DATA

                sb.pending_flags |= FLAG_AFTER_BAD_DATA
                after_bad = False
            apply_mavlink(sb, msg)
    except Exception as exc:  # a reader crash is a report, not a traceback
        report.notes.append(f"pymavlink stopped with {type(exc).__name__}: {exc}")
    # After a corrupt timestamp the reader scans to EOF byte by byte and yields nothing, so
    # the file position says "all read"; where the last message ended says what was read.
    report.bytes_read = last_offset
    log.close()
    if report.bytes_read < report.size - 64:
        report.notes.append(
            f"pymavlink's tlog reader stopped at byte {report.bytes_read} of {report.size} "
            "(a corrupt timestamp before a bad packet); the rest was parsed without the "
            "tlog timestamps, on vehicle time")
        _recover_tail(path, report, sb)
    elif report.bytes_read < report.size:
        report.notes.append(f"the log ends mid-record: {report.size - report.bytes_read} bytes "
                            "after the last whole message (a truncated file)")
    report.conclude(sb)
    return AircraftLog(state_block(sb, stream), sb.params, report)


def _recover_tail(path: Path, report: LogReport, sb: StateBuilder) -> None:
    """Parse the bytes pymavlink's tlog reader gave up on with a bare MAVLink parser."""
    from pymavlink.dialects.v20 import ardupilotmega as dialect

    with path.open("rb") as f:
        f.seek(report.bytes_read)
        tail = f.read()
    parser = dialect.MAVLink(None)
    parser.robust_parsing = True
    wanted = set(TLOG_TYPES) - {"BAD_DATA"}
    with contextlib.suppress(Exception):
        for msg in parser.parse_buffer(tail) or []:
            if msg.get_type() == "BAD_DATA":
                # the 8-byte timestamps between packets read as garbage to a bare parser
                continue
            if msg.get_type() in wanted:
                report.recovered_messages += 1
                apply_mavlink(sb, msg)


def _read_dataflash(path: Path, stream: str, kind: str = "dataflash") -> AircraftLog:
    from pymavlink import DFReader

    report = LogReport(str(path), size=path.stat().st_size)
    sb = StateBuilder()
    reader = DFReader.DFReader_text if kind == "dataflash-text" else DFReader.DFReader_binary
    try:
        with _quiet_stderr():
            log = reader(str(path), zero_time_base=True)
    except Exception as exc:
        raise MavlinkSourceError(
            f"{path}: pymavlink cannot open it as a DataFlash log "
            f"({type(exc).__name__}: {exc})") from None
    wanted = set(DATAFLASH_TYPES)
    end_of_last = 0
    unreadable: dict[str, int] = {}
    try:
        with _quiet_stderr():
            while True:
                # every message, not only the wanted ones: the reader's offset after the last
                # whole message is what tells a truncated file from a complete one
                msg = log.recv_match(blocking=False)
                if msg is None:
                    break
                end_of_last = int(getattr(log, "offset", 0))
                report.messages += 1
                if msg.get_type() in wanted:
                    try:
                        apply_dataflash(sb, msg)
                    except (ValueError, AttributeError, TypeError) as exc:
                        # one message type this reader cannot map costs that type, not the
                        # log; the report names it and how often
                        key = f"{msg.get_type()}: {exc}"
                        unreadable[key] = unreadable.get(key, 0) + 1
    except Exception as exc:
        report.notes.append(f"pymavlink stopped with {type(exc).__name__}: {exc}")
    report.bytes_read = end_of_last
    report.notes += [f"{n} message(s) not read — {why}" for why, n in unreadable.items()]
    if report.bytes_read < report.size:
        report.notes.append(f"the log ends mid-record: {report.size - report.bytes_read} "
                            f"bytes after the last whole message (a truncated file)")
    report.conclude(sb)
    return AircraftLog(state_block(sb, stream), sb.params, report)


def write_tlog_record(f, msg, timestamp: float) -> None:
    """Append one message to a tlog as pymavlink writes them: '>Q' µs, then the packet."""
    f.write(struct.pack(">Q", int(timestamp * 1e6)) + msg.get_msgbuf())
