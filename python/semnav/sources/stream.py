"""Sources whose frames arrive rather than wait in a folder: live cameras, and recordings
played back through a vendor SDK.

A live source never queues: a capture thread keeps only the newest frame, so when processing
falls behind, older frames are dropped (counted) and the pose and the guidance stay current.
A recording is read frame by frame as the run asks, so nothing is dropped. A camera that stops
delivering ends the stream with a clear reason (`stats.ended`), or, with `reconnect`, is waited
for and reopened.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

from semnav.config import CameraConfig
from semnav.errors import SourceError
from semnav.sources.frame import FrameError, RGBDFrame
from semnav.stopping import SLICE_S, sleep_unless

log = logging.getLogger("semnav.sources")


class Disconnected(SourceError):
    """The camera stopped delivering frames (unplugged, powered off, cable fault)."""


@dataclass
class StreamStats:
    """What a stream delivered; report.json's `source_stream`."""

    live: bool = False  # a camera (or a replay as one), not a recording read frame by frame
    captured: int = 0  # frames the camera or recording gave
    delivered: int = 0  # frames handed to the run
    dropped: int = 0  # live: older frames replaced by a newer one before the run took them
    missing: int = 0  # gaps in the device's frame numbers (frames it never delivered)
    disconnects: int = 0
    reconnects: int = 0
    max_waiting: int = 0  # live: most newer frames captured when the run took one (0: newest)
    max_behind: int = 0  # live: most frames captured after the one the run finished last
    median_behind: float = 0.0  # live: the same, typical
    ended: str | None = None  # why the stream ended

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


class StreamSource:
    """Base of sources that stream. Subclasses set `camera` on `open()` and implement
    `_next()` (the next frame, None at the end of a recording; raises Disconnected) and
    `_close()`; `live` sources are read on a capture thread (newest frame only)."""

    name = "stream"
    live = False
    groundtruth_path: Path | None = None

    def __init__(self, root: str | Path, reconnect: bool = False, reconnect_wait_s: float = 1.0):
        self.root = Path(str(root))
        self.reconnect = reconnect
        self.reconnect_wait_s = reconnect_wait_s
        self.stats = StreamStats(live=self.live)
        self._stopping = False  # a plain flag: stop() may be called from a signal handler
        self._stop_asked = False  # stop() was called (not just the end of the stream)
        self._last_frame_number: int | None = None
        self._last_stamp: float | None = None
        self._clock_offset = 0.0
        self._behind: dict[int, int] = {}
        self.camera: CameraConfig = self.open()

    # -- what a device implements -------------------------------------------------------
    def open(self) -> CameraConfig:
        raise NotImplementedError

    def _next(self) -> RGBDFrame | None:
        raise NotImplementedError

    def _close(self) -> None:
        pass

    # -- shared ---------------------------------------------------------------------------
    def __len__(self) -> int:
        """Frames in a recording when the SDK says; 0 when unknown (a live camera)."""
        return 0

    def count_frame_number(self, number: int) -> None:
        """Counts gaps in a device's frame numbers as missing frames."""
        if self._last_frame_number is not None and number > self._last_frame_number + 1:
            self.stats.missing += number - self._last_frame_number - 1
        self._last_frame_number = number

    def stop(self) -> None:
        """Ends frames() at the next frame (from another thread or a signal handler: it only
        sets a flag, which every wait here looks at within `SLICE_S`)."""
        self._stop_asked = True
        self._stopping = True

    @property
    def stopping(self) -> bool:
        return self._stopping

    def _wait(self, seconds: float) -> bool:
        """Sleeps up to `seconds`, less once stopped; True if stopped."""
        return sleep_unless(lambda: self._stopping, seconds)

    def behind(self, index: int) -> int:
        """Frames captured after frame `index` (a live run's lag, in frames)."""
        lag = max(0, self.stats.captured - 1 - index)
        self.stats.max_behind = max(self.stats.max_behind, lag)
        self._behind[lag] = self._behind.get(lag, 0) + 1  # a histogram: lags are small
        half, seen = sum(self._behind.values()) / 2, 0
        for value in sorted(self._behind):
            seen += self._behind[value]
            if seen >= half:
                self.stats.median_behind = float(value)
                break
        return lag

    def frames(self, max_frames: int | None = None) -> Iterator[RGBDFrame | FrameError]:
        try:
            if self.live:
                yield from self._live(max_frames)
            else:
                yield from self._pulled(max_frames)
        finally:
            if self._stop_asked:  # not "end of the recording" or a disconnect seen while stopping
                self.stats.ended = "stopped"
            self._close()

    def _pulled(self, max_frames: int | None) -> Iterator[RGBDFrame | FrameError]:
        while max_frames is None or self.stats.delivered < max_frames:
            if self._stopping:  # frames() reports it as "stopped"
                return
            frame = self._read_or_reconnect()
            if frame is None:
                return
            self.stats.captured += 1
            self.stats.delivered += 1
            yield frame

    def _read_or_reconnect(self) -> RGBDFrame | None:
        while True:
            try:
                frame = self._next()
                if frame is None:
                    self.stats.ended = self.stats.ended or "end of the recording"
                    return None
                return self._increasing(frame)
            except Disconnected as error:
                self.stats.disconnects += 1
                if not self.reconnect:
                    self.stats.ended = f"disconnected: {error}"
                    log.warning("%s: %s; the outputs so far are kept", self.root, error)
                    return None
                log.warning("%s: %s; waiting for it to come back (--reconnect)", self.root, error)
                if not self._wait_and_reopen():
                    self.stats.ended = "stopped while waiting for the camera"
                    return None

    def _increasing(self, frame: RGBDFrame) -> RGBDFrame:
        """The frame with a timestamp after the last one: a camera that rebooted (an OAK's
        device clock restarts) continues the run's time instead of going back in it."""
        stamp = frame.timestamp + self._clock_offset
        if self._last_stamp is not None and stamp <= self._last_stamp:
            self._clock_offset += self._last_stamp - stamp + 1.0 / 30
            stamp = frame.timestamp + self._clock_offset
        self._last_stamp = stamp
        if stamp == frame.timestamp:
            return frame
        return RGBDFrame(frame.index, stamp, frame.rgb, frame.depth)

    def _wait_and_reopen(self) -> bool:
        while not self._wait(self.reconnect_wait_s):
            try:
                self._close()
                camera = self.open()
            except Exception as error:  # noqa: BLE001 - SDKs raise their own while re-enumerating
                log.info("%s: not back yet (%s)", self.root, error)
                continue
            if camera != self.camera:
                log.warning(
                    "%s: came back as another camera (intrinsics differ); not used", self.root
                )
                self._close()
                continue
            self.stats.reconnects += 1
            self._last_frame_number = None
            log.warning("%s: back; tracking relocalises in the map", self.root)
            return True
        return False

    def _live(self, max_frames: int | None) -> Iterator[RGBDFrame | FrameError]:
        newest = NewestFrame()

        def capture() -> None:
            try:
                while not self._stopping:
                    frame = self._read_or_reconnect()
                    if frame is None:
                        break
                    self.stats.captured += 1
                    if newest.put(frame):
                        self.stats.dropped += 1
            except Exception as error:  # noqa: BLE001 - ends the stream with the reason
                self.stats.ended = f"capture failed: {error}"
                log.warning("%s: capture failed: %s", self.root, error)
            finally:
                newest.close()

        thread = threading.Thread(target=capture, name="semnav-capture", daemon=True)
        thread.start()
        try:
            while max_frames is None or self.stats.delivered < max_frames:
                frame = newest.take(lambda: self._stopping)
                if frame is None:
                    break
                waiting = self.stats.captured - 1 - frame.index
                self.stats.max_waiting = max(self.stats.max_waiting, waiting)
                self.stats.delivered += 1
                yield frame
            if self.stats.ended is None and max_frames is not None:
                self.stats.ended = f"stopped after {max_frames} frames"
        finally:
            self._stopping = True
            thread.join(timeout=5.0)
            if thread.is_alive():  # stuck in the SDK: closing under it would crash it
                log.warning("%s: the capture thread did not stop; left to exit", self.root)
                self._close = lambda: None  # type: ignore[method-assign]


class NewestFrame:
    """A one-frame slot between a capture thread and the run: `put` replaces a frame the run
    has not taken yet (returns True: one dropped), `take` waits for a frame (None once closed
    and empty)."""

    def __init__(self) -> None:
        self._frame: RGBDFrame | None = None
        self._closed = False
        self._ready = threading.Condition()

    def put(self, frame: RGBDFrame) -> bool:
        with self._ready:
            dropped = self._frame is not None
            self._frame = frame
            self._ready.notify()
            return dropped

    def take(self, stopping: Callable[[], bool] = lambda: False) -> RGBDFrame | None:
        """The newest frame, waiting for one; None once closed and empty or once `stopping()`
        (looked at every `SLICE_S`: a capture stuck in a driver cannot hold the run)."""
        with self._ready:
            while self._frame is None and not self._closed:
                if stopping():
                    return None
                self._ready.wait(SLICE_S)
            frame, self._frame = self._frame, None
            return frame

    def close(self) -> None:
        with self._ready:
            self._closed = True
            self._ready.notify_all()


class ReplayCamera(StreamSource):
    """A folder or recording replayed as a live camera: frames released at their timestamps
    by a capture thread (the newest kept, older dropped when the run is behind). For trying
    device mode (`semnav serve`) without a camera, and for tests. `disconnect_after`: the
    camera 'is unplugged' after that many frames."""

    name = "replay"
    live = True

    def __init__(
        self,
        inner: object,
        disconnect_after: int | None = None,
        reconnect: bool = False,
        speed: float = 1.0,
    ) -> None:
        self.inner = inner
        self.disconnect_after = disconnect_after
        self.speed = speed
        super().__init__(getattr(inner, "root", "replay"), reconnect=reconnect)

    def open(self) -> CameraConfig:
        if not hasattr(self, "_frames"):  # plugged back in: it goes on where it was
            self._frames = iter(self.inner.frames())  # type: ignore[attr-defined]
            self._given = 0
        self._start: float | None = None  # paced from the next frame on
        self._first_stamp = 0.0
        return self.inner.camera  # type: ignore[attr-defined]

    def _next(self) -> RGBDFrame | None:
        if self.disconnect_after is not None and self._given >= self.disconnect_after:
            self.disconnect_after = None  # unplugged once
            raise Disconnected(f"no frame for 2 s after frame {self._given - 1}")
        for item in self._frames:
            if isinstance(item, FrameError):
                self.stats.missing += 1
                continue
            if self._start is None:
                self._start, self._first_stamp = time.perf_counter(), item.timestamp
            due = self._start + (item.timestamp - self._first_stamp) / self.speed
            wait = due - time.perf_counter()
            if wait > 0 and self._wait(wait):
                return None
            self._given += 1
            return item
        return None

    def __len__(self) -> int:
        return len(self.inner)  # type: ignore[arg-type]
