"""The process pool a campaign's stands run in, below the priority of a run in real time.

A campaign's scenarios run in lockstep: their results do not depend on how fast they run. A
run on the real-time clock on the same machine (a stand, a flight replay, the live view)
misses its deadlines when it waits for a CPU, and a campaign keeps every core busy. So the
workers lower their own priority: beside a live run they take what it leaves, alone they run
as fast as before.
"""

from __future__ import annotations

import contextlib
import os
from concurrent.futures import ProcessPoolExecutor

#: The niceness a campaign worker adds to its own (Linux: weight 110 against 1 024 at 0).
BATCH_NICENESS = 10


def _below_live_runs() -> None:
    with contextlib.suppress(OSError):  # a platform without nice keeps the worker as it is
        os.nice(BATCH_NICENESS)


def campaign_pool(workers: int | None) -> ProcessPoolExecutor:
    """A local pool of ``workers`` processes (None: one per core), each at a lower priority."""
    return ProcessPoolExecutor(max_workers=workers, initializer=_below_live_runs)
