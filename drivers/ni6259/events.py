"""DAQmx's Every-N-samples and Done events for a task on the CAN cards.

DAQmx calls these from its own thread while the program waits (NI's examples sit in
``input()`` and read inside the callback). Here a daemon thread per running task pumps the
bus, counts the scans acquired into the buffer and calls ``callback(task, event_type,
n_samples, callback_data)`` each time another ``n_samples`` are in, and ``callback(task,
status, callback_data)`` once when a finite acquisition has taken its scans; a callback that
raises is logged and the acquisition goes on, as a DAQmx callback's error stays in the
callback. Callbacks run outside the task's lock, so they may read and the program may stop
the task meanwhile.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

from .constants import DAQmxErrors, EveryNSamplesEventType
from .errors import DaqError

if TYPE_CHECKING:
    from .task import Task

log = logging.getLogger(__name__)

#: how often the thread looks at the bus (s); DAQmx's own events fire per DMA transfer
POLL = 0.002


class TaskEvents:
    """A task's registered callbacks and the thread that fires them while it runs."""

    def __init__(self, task: Task) -> None:
        self._task = task
        self.every_n: tuple[int, Callable] | None = None
        self.done: Callable | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def register_every_n(self, sample_interval: int, callback: Callable | None) -> None:
        """Call ``callback`` every ``sample_interval`` scans acquired; None unregisters."""
        task = self._task
        task._check_idle()
        if callback is None:
            self.every_n = None
            return
        if self.every_n is not None:
            raise DaqError("an Every N Samples Acquired Into Buffer event is registered "
                           "already: unregister it (callback None) first",
                           DAQmxErrors.EVERY_N_SAMPS_ACQ_INTO_BUFFER_EVENT_ALREADY_REGISTERED,
                           task.name)
        if int(sample_interval) <= 0:
            raise DaqError("the event interval must be at least one sample",
                           DAQmxErrors.EVERY_N_SAMPS_EVENT_INTERVAL_ZERO_NOT_SUPPORTED,
                           task.name)
        self.every_n = (int(sample_interval), callback)

    def register_done(self, callback: Callable | None) -> None:
        """Call ``callback`` when a finite acquisition is done; None unregisters."""
        task = self._task
        task._check_idle()
        if callback is not None and self.done is not None:
            raise DaqError("a Done event is registered already: unregister it first",
                           DAQmxErrors.DONE_EVENT_ALREADY_REGISTERED, task.name)
        self.done = callback

    # -- while the task runs ---------------------------------------------------------------

    def start(self) -> None:
        """Start the thread that delivers the registered events."""
        if self.every_n is None and self.done is None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"daqmx-events {self._task.name}",
                                        daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop delivering events (from any thread, the event thread included)."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)

    def _run(self) -> None:
        task = self._task
        told = 0
        while not self._stop.wait(POLL):
            with task._lock:
                if not task._running:
                    return
                task._collect()
                acquired = task.in_stream.total_samp_per_chan_acquired
                finished = task._window is not None and task.acquisition_done()
            every_n = self.every_n
            while every_n is not None and acquired - told >= every_n[0]:
                told += every_n[0]
                self._call(every_n[1], task, EveryNSamplesEventType.ACQUIRED_INTO_BUFFER.value,
                           every_n[0], None)
                if self._stop.is_set():
                    return
            if finished:
                if self.done is not None:
                    self._call(self.done, task, 0, None)
                return

    @staticmethod
    def _call(callback: Callable, *args) -> None:
        try:
            callback(*args)
        except Exception:  # a callback's error is the callback's, not the acquisition's
            log.exception("a DAQmx event callback raised")


__all__ = ["TaskEvents"]
