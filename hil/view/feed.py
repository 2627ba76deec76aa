"""The bridge's side of the live view: a tap on the recorder, a sender thread, the stop.

The loop's only cost is the tap: each block it records replaces its stream's newest, and ten
times a second of stand time a reference to the newest of each goes on a deque (no copy,
no lock), as do the events. A sender thread wakes five times a second, runs the view's model
over what came, and writes the new rows, events and predictions to the view's process; if
that process stops reading (a browser that hangs it, a crash), the writes fail or the deque
is cut to its newest part, and the run goes on. The view's stop button comes back on the
process's stdout as ``stop`` and becomes a stop request of the run's guard, which the loop
answers with the one safe stop, as it answers Ctrl-C.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import pickle
import subprocess
import sys
import threading
import time
from collections import deque

from drivers.streams import Stream
from hil.view.model import ROW_RATE, ViewConfig, ViewModel

log = logging.getLogger(__name__)

#: seconds between the sender's hand-overs (wall time)
SEND_PERIOD = 0.2
#: hand-overs kept for the sender at most: beyond, the oldest go (the view is a copy)
MAX_QUEUED = 100000
START_TIMEOUT = 60.0
#: the view's process yields the CPU to the stand: on a machine with fewer cores than the
#: stand, its server and a page build take what the loop leaves, not a share of it
VIEW_NICENESS = 10


class ViewFeed:
    """The live view's process and what feeds it; :meth:`close` when the run has ended."""

    def __init__(self, address: str, config: ViewConfig, request_stop) -> None:
        from hil.stand.one_core import unpinned

        cores = unpinned()
        # its own session (a Ctrl-C at the terminal is the bridge's to answer), the cores
        # the stand does not use, and a lower priority than the stand's
        self._process = subprocess.Popen(
            [sys.executable, "-m", "hil.view.server", "live", address],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, start_new_session=True,
            preexec_fn=lambda: _yield_to_stand(cores))
        self.url = self._read_url()
        self._queue: deque = deque(maxlen=MAX_QUEUED)
        self._latest: dict = {}
        self._next_row = -math.inf
        self._cores = cores
        self._model = ViewModel(config)
        self._sent = [0, 0, 0]
        self._closed = threading.Event()
        self._request_stop = request_stop
        self._write(("config", config.as_dict()))
        self._sender = threading.Thread(target=self._send_loop, name="view-sender",
                                        daemon=True)
        self._sender.start()
        self._listener = threading.Thread(target=self._listen, name="view-stop", daemon=True)
        self._listener.start()

    def _read_url(self) -> str:
        import select

        fd = self._process.stdout.fileno()
        deadline = time.monotonic() + START_TIMEOUT
        line = b""
        while not line.endswith(b"\n"):
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                self._process.kill()
                raise RuntimeError("the live view's server did not start")
            chunk = self._process.stdout.read1(256)
            if not chunk:
                raise RuntimeError("the live view's server ended before it started")
            line += chunk
        text = line.decode().strip()
        if not text.startswith("view "):
            raise RuntimeError(f"the live view's server said {text!r}")
        return text.split(" ", 1)[1]

    # -- the loop's side -----------------------------------------------------------------

    def block(self, block) -> None:
        """The loop's cost: keep the stream's newest block.

        At a row time of the 1 kHz card, queue a reference to the newest of each (the model's rows
        need no more).
        """
        stream = block.stream
        if stream == "prognosis":  # every prediction is shown
            self._queue.append(("block", block))
            return
        self._latest[stream] = block
        if stream == Stream.DAQ_LOW and block.t_last >= self._next_row:
            self._queue.append(("rows", block.t_last, dict(self._latest)))
            self._next_row = (math.floor(block.t_last * ROW_RATE) + 1) / ROW_RATE

    def event(self, t: float, kind: str, text: str) -> None:
        """Queue an event for the view."""
        self._queue.append(("event", (t, kind, text)))

    # -- the sender ------------------------------------------------------------------------

    def _drain(self) -> None:
        model = self._model
        while self._queue:
            item = self._queue.popleft()
            if item[0] == "rows":
                model.rows_at(item[1], item[2])
            elif item[0] == "block":
                model.add(item[1])
            else:
                model.event(*item[1])
        rows, events, preds = self._sent
        update = ("update", model.rows[rows:], model.events[events:],
                  model.predictions[preds:], model.state())
        self._sent = [len(model.rows), len(model.events), len(model.predictions)]
        # the view keeps the history; the bridge need not
        del model.rows[:-1]
        self._sent[0] = len(model.rows)
        self._write(update)

    def _write(self, message) -> None:
        stdin = self._process.stdin
        if stdin is None or stdin.closed:
            return
        try:
            pickle.dump(message, stdin, protocol=pickle.HIGHEST_PROTOCOL)
            stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            with contextlib.suppress(OSError, ValueError):
                stdin.close()

    def _send_loop(self) -> None:
        # off the stand's core: a thread starts where its starter was pinned
        if self._cores:
            with contextlib.suppress(OSError, AttributeError):
                os.sched_setaffinity(0, self._cores)
        while not self._closed.wait(SEND_PERIOD):
            try:
                self._drain()
            except Exception:  # the view is a copy: its failure is never the run's
                log.exception("live view: an update was lost")

    def _listen(self) -> None:
        for line in self._process.stdout:
            if line.strip() == b"stop":
                self._request_stop()

    def close(self) -> None:
        """Send what is left, end the view's input (the page shows the end), let it go."""
        self._closed.set()
        self._sender.join(timeout=5.0)
        with contextlib.suppress(Exception):
            self._drain()
        with contextlib.suppress(OSError, ValueError):
            self._process.stdin.close()
        try:
            self._process.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait(timeout=5.0)


def _yield_to_stand(cores: set[int]) -> None:
    """In the view's process before it runs: the stand's spare cores and a niceness.

    The cores the stand leaves, if it pinned any, and a niceness that gives the stand the CPU
    whenever both want it.
    """
    if cores:
        with contextlib.suppress(OSError, AttributeError):
            os.sched_setaffinity(0, cores)
    with contextlib.suppress(OSError):
        os.nice(VIEW_NICENESS)


class ViewTap:
    """The recorder as the run sees it, with the view fed from what it records."""

    def __init__(self, recorder, feed: ViewFeed) -> None:
        self._recorder = recorder
        self._feed = feed

    def __getattr__(self, name: str):
        return getattr(self._recorder, name)

    def add(self, block) -> None:
        """Give a block to the view and the recorder."""
        self._feed.block(block)
        self._recorder.add(block)

    def event(self, t: float, kind: str, text: str, candidates: tuple[str, ...] = ()) -> None:
        """Give an event to the view and the recorder."""
        self._feed.event(t, kind, text)
        self._recorder.event(t, kind, text, candidates)

    def close_view(self) -> None:
        """Stop feeding the view."""
        self._feed.close()


__all__ = ["ViewFeed", "ViewTap"]
