"""Stopping a run on SIGINT / SIGTERM by a flag the loop checks between frames.

A handler that raised wherever the main thread happened to be left other threads' queues and
conditions half-updated (an item put but its waiter never woken): a `semnav serve` once ignored
SIGTERM for ever, joining a guidance thread that waited for that wake-up. Here the handler only
sets attributes, which is safe at any bytecode, and the code that owns the loop decides where to
stop: between two frames, with every worker in a consistent state.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

SLICE_S = 0.05  # how often a sleeping loop looks at the flag
# How long the write-out waits for a worker (segmentation, the navigation scene, guidance) to
# finish: far beyond their normal work (a few keyframes or sentences), short of systemd's 90 s
# stop timeout, after which the map would be lost with the process.
WORKER_STOP_S = 20.0

log = logging.getLogger("semnav")


class StopRequest:
    """Set once by a signal (or by `request`, from any thread); `signal_name` says which.

    `on_request` callbacks run inside the signal handler: they must only set flags (no locks,
    no I/O), e.g. `StreamSource.stop`."""

    def __init__(self) -> None:
        self.signal_name: str | None = None
        self._callbacks: list[Callable[[], None]] = []

    @property
    def requested(self) -> bool:
        return self.signal_name is not None

    def request(self, signal_name: str) -> None:
        if self.signal_name is None:  # the first signal names the stop
            self.signal_name = signal_name
        for callback in self._callbacks:
            callback()

    def on_request(self, callback: Callable[[], None]) -> None:
        self._callbacks.append(callback)

    def sleep(self, seconds: float) -> bool:
        """Sleeps up to `seconds`, less once a stop is requested; True if one was."""
        return sleep_unless(lambda: self.requested, seconds)


def sleep_unless(stopped: Callable[[], bool], seconds: float) -> bool:
    """Sleeps up to `seconds`, looking at `stopped()` every SLICE_S; True once it is."""
    end = time.monotonic() + seconds
    while not stopped():
        left = end - time.monotonic()
        if left <= 0:
            return False
        time.sleep(min(SLICE_S, left))
    return True


@contextmanager
def handling_signals(handler: Callable[[int, object], None] | int) -> Iterator[None]:
    """`handler` for SIGINT and SIGTERM while inside, the previous ones restored after;
    outside the main thread (which alone may set handlers) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


@contextmanager
def stop_requests(source: object = None) -> Iterator[StopRequest]:
    """Inside, SIGINT and SIGTERM set the returned request instead of raising; the caller
    checks `requested` where stopping is safe. A `source` with a `stop()` (a stream: it only
    sets a flag) is stopped too, so a camera that delivers nothing cannot hold the run."""
    stop = StopRequest()
    stop_source = getattr(source, "stop", None)
    if callable(stop_source):
        stop.on_request(stop_source)

    def handler(number: int, _frame: object) -> None:
        stop.request(signal.Signals(number).name)

    with handling_signals(handler):
        yield stop


def ignoring_signals() -> Iterator[None]:
    """SIGINT and SIGTERM ignored inside: what a run has must be written out whole."""
    return handling_signals(signal.SIG_IGN)  # type: ignore[return-value]


def join_or_leave(thread: threading.Thread, what: str) -> bool:
    """Waits up to WORKER_STOP_S for a worker thread; True if it ended. A worker stuck in a
    library call is left to exit with the process (the threads are daemons), so the run's map
    and outputs are still written."""
    thread.join(WORKER_STOP_S)
    if thread.is_alive():
        log.warning("%s did not stop within %.0f s; the run is written without it", what,
                    WORKER_STOP_S)  # fmt: skip
        return False
    return True
