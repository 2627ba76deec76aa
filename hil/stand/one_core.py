"""A lockstep stand on one core: its threads hand work to each other, they never run at once.

In lockstep the emulated stand is one chain of work: the control loop writes a command, the
Galil emulator's TCP thread answers it, the clock steps the servo and the cards, the loop
reads what they sent. The emulator threads exist because the links are real (a TCP server,
a UDP data-record socket, a CAN notifier), not to run in parallel. On a machine with two
cores the scheduler spreads those threads over both, and every hand-off then wakes a thread
on the other core and moves the control loop between cores, cold caches and all. On the
2-core VM the project is developed on, the stand ran 1.3–1.5 times faster with all of its
threads on one core (``benchmarks/stand.py``, same session, with and without).

So :func:`pin` puts the calling thread (and with it every thread it starts afterwards: Linux
threads inherit their creator's CPU set) on one core, and gives back a function that restores
the old set. Threads that already exist, such as the BLAS pool the prognoser's linear algebra
uses, keep theirs. Two lockstep stands in two processes (a campaign's workers) must not share
a core, so each core is claimed with an advisory lock on a file (``flock``, released by the
kernel even if the process dies); with every core claimed, the stand runs unpinned.

A process started from a pinned thread inherits its core as well, which is right for nothing
the bridge starts: such a process (the recorder's TDMS writer) works beside the stand, so it
asks :func:`unpinned` for the cores to go back to. A thread that is already on a single core
is left where it is. Linux only (``os.sched_setaffinity``); elsewhere
:func:`pin` does nothing.
"""

from __future__ import annotations

import contextlib
import logging
import os
import stat
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path

log = logging.getLogger(__name__)

def _claims_folder() -> Path:
    """The user's own folder for the per-core claim files.

    One per core, shared by every process of the user: ``$XDG_RUNTIME_DIR/hil-cores`` or
    ``hil-cores-UID`` in the temp folder, made 0700 and refused if it is a link or another user's —
    a world-writable folder would let anyone plant a link where the claim is opened.
    """
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    base = Path(runtime) if runtime and Path(runtime).is_dir() else Path(tempfile.gettempdir())
    folder = base / (f"hil-cores-{os.getuid()}" if not runtime else "hil-cores")
    with contextlib.suppress(FileExistsError):
        folder.mkdir(mode=0o700)
    st = os.lstat(folder)
    if stat.S_ISLNK(st.st_mode) or not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid():
        raise OSError(f"{folder} is not a folder of this user's own; not claiming cores there")
    if st.st_mode & 0o077:
        os.chmod(folder, 0o700)
    return folder


def _claim(core: int):
    """The open claim file of ``core`` if this process got it, else None."""
    import fcntl

    fd = os.open(_claims_folder() / f"core{core}.lock",
                 os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    handle = os.fdopen(fd, "r+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        return None
    return handle


def _current_core() -> int | None:
    """The core this thread last ran on (field 39 of /proc/thread-self/stat)."""
    try:
        stat = Path("/proc/thread-self/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()  # the name in () may hold spaces
    return int(fields[36])  # field 39 counted from 1, two fields before the split


#: This process's cores from before its pin (None while nothing is pinned).
_before: set[int] | None = None


def unpinned() -> set[int] | None:
    """The cores a child process should run on, if a pin would otherwise pass to it."""
    return _before


def pin() -> Callable[[], None]:
    """Put this thread and the threads it starts on one free core; returns the undo."""
    if not hasattr(os, "sched_setaffinity"):
        return lambda: None
    before = os.sched_getaffinity(0)
    if len(before) < 2:
        return lambda: None
    here = _current_core()
    order = sorted(before, key=lambda c: (c != here, c))  # stay where we are if it is free
    for core in order:
        try:
            handle = _claim(core)
        except OSError as exc:  # no temporary folder to claim in: run unpinned
            log.debug("cannot claim a core (%s); the stand runs unpinned", exc)
            return lambda: None
        if handle is not None:
            break
    else:
        return lambda: None  # every core has a lockstep stand on it already
    global _before
    thread = threading.get_native_id()  # so the undo is right from any thread
    try:
        os.sched_setaffinity(thread, {core})
    except OSError as exc:  # the core was taken away meanwhile (a cpuset changed)
        log.debug("cannot pin to core %d (%s); the stand runs unpinned", core, exc)
        handle.close()
        return lambda: None
    _before = before

    def release() -> None:
        global _before
        with contextlib.suppress(OSError):  # the thread may have ended
            os.sched_setaffinity(thread, before)
        _before = None
        handle.close()  # closing the file drops the flock

    return release
