"""Keyframe-triggered segmentation (the paper segments only the image nearest each keyframe):
a worker thread fed by a bounded queue, so tracking never waits for the network.

When keyframes arrive faster than the network runs, the oldest waiting keyframe is dropped
(its points keep the votes of other keyframes) and counted. ONNX Runtime releases the GIL,
and the fusion call into the core does too, so the worker shares the second core with local
mapping while tracking keeps the first.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from semnav.errors import SemnavError, describe
from semnav.stopping import join_or_leave

log = logging.getLogger("semnav.segmentation")


class Segmenter(Protocol):
    def segment(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Labels uint8 (H, W) (255 = none) and confidence float32 (H, W) for an RGB frame."""
        ...


# deliver(keyframe_id, labels, confidence) -> whether the keyframe still existed
Deliver = Callable[[int, np.ndarray, np.ndarray], bool]


@dataclass
class SegmentationStats:
    queued: int = 0
    labelled: int = 0
    dropped: int = 0
    gone: int = 0  # keyframes culled before their labels arrived
    failed: int = 0
    errors: list[str] = field(default_factory=list)
    lag_ms: list[float] = field(default_factory=list)  # keyframe queued -> labels fused
    segment_ms: list[float] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        def stat(values: list[float]) -> dict[str, float] | None:
            if not values:
                return None
            v = np.asarray(values)
            return {"median_ms": float(np.median(v)), "p95_ms": float(np.percentile(v, 95))}

        return {
            "keyframes_queued": self.queued,
            "keyframes_labelled": self.labelled,
            "keyframes_dropped": self.dropped,
            "keyframes_gone": self.gone,
            "segmentation_failures": self.failed,
            "errors": self.errors[:5],
            "lag": stat(self.lag_ms),
            "segment": stat(self.segment_ms),
        }


class KeyframeSegmentation:
    """Segments keyframe images on a worker thread and delivers labels to the map.

    `believed`: per class id, whether the class is believed in this scene; others are handed
    over as 255 (no vote). A segmenter that raises or returns the wrong shape is reported and
    the run goes on without that keyframe's labels; after `max_failures` in a row the worker
    stops segmenting (SLAM continues) and says so."""

    def __init__(
        self,
        segmenter: Segmenter,
        deliver: Deliver,
        believed: list[bool] | None = None,
        queue_size: int = 4,
        max_failures: int = 3,
    ) -> None:
        self._segmenter = segmenter
        self._deliver = deliver
        self._lut = np.full(256, 255, np.uint8)
        for class_id, ok in enumerate(believed or [True] * 255):
            if ok:
                self._lut[class_id] = class_id
        self._queue: deque[tuple[int, np.ndarray, float]] = deque()
        self._queue_size = queue_size
        self._max_failures = max_failures
        self._failures_in_a_row = 0
        self._lock = threading.Condition()
        self._closed = False
        self.stats = SegmentationStats()
        self._thread = threading.Thread(target=self._loop, name="semnav-segment", daemon=True)
        self._thread.start()

    def submit(self, keyframe_id: int, rgb: np.ndarray) -> None:
        """Queues a keyframe's image (never blocks; drops the oldest when full)."""
        with self._lock:
            if self._closed:
                return
            if len(self._queue) >= self._queue_size:
                dropped, _, _ = self._queue.popleft()
                self.stats.dropped += 1
                # Said once, and counted at the end: a line per keyframe drowns the log of a
                # long walk where keyframes come in bursts (a turn, a new room).
                log.log(
                    logging.WARNING if self.stats.dropped == 1 else logging.DEBUG,
                    "segmentation is behind: dropped keyframe %d (the oldest waiting; its "
                    "points keep other keyframes' votes)%s",
                    dropped,
                    "; later drops are counted in report.json" if self.stats.dropped == 1 else "",
                )
            self._queue.append((keyframe_id, rgb, time.perf_counter()))
            self.stats.queued += 1
            self._lock.notify()

    def close(self, wait: bool = True) -> None:
        """Stops the worker; with `wait`, after the queued keyframes are labelled."""
        with self._lock:
            if not wait:
                self.stats.dropped += len(self._queue)
                self._queue.clear()
            self._closed = True
            self._lock.notify_all()
        if not join_or_leave(self._thread, "keyframe segmentation"):
            self.stats.errors.append("the worker did not stop; later keyframes are unlabelled")
        if self.stats.dropped > 1:
            log.warning(
                "segmentation dropped %d of %d keyframes (the network is slower than keyframes "
                "came; their points keep other keyframes' votes)",
                self.stats.dropped,
                self.stats.queued,
            )

    def _loop(self) -> None:
        from semnav.navigation import background_priority

        background_priority()
        while True:
            with self._lock:
                while not self._queue and not self._closed:
                    self._lock.wait()
                if not self._queue:
                    return
                keyframe_id, rgb, queued_at = self._queue.popleft()
            self._label(keyframe_id, rgb, queued_at)

    def _label(self, keyframe_id: int, rgb: np.ndarray, queued_at: float) -> None:
        if self._failures_in_a_row >= self._max_failures:
            self.stats.dropped += 1
            return
        start = time.perf_counter()
        try:
            labels, confidence = self._segmenter.segment(rgb)
            labels = np.asarray(labels)
            if labels.shape != rgb.shape[:2] or labels.dtype != np.uint8:
                raise ValueError(
                    f"segmenter returned {labels.dtype} {labels.shape} for a "
                    f"{rgb.shape[1]}x{rgb.shape[0]} image"
                )
            self.stats.segment_ms.append((time.perf_counter() - start) * 1e3)
            still_there = self._deliver(keyframe_id, self._lut[labels], confidence)
        except Exception as error:  # noqa: BLE001 - a failing segmenter must not stop SLAM
            self.stats.failed += 1
            self._failures_in_a_row += 1
            what = (
                describe(error)
                if isinstance(error, SemnavError)
                else f"{type(error).__name__}: {error}"
            )
            message = f"keyframe {keyframe_id}: segmentation failed: {what}"
            self.stats.errors.append(message)
            log.warning("%s", message)
            if self._failures_in_a_row == self._max_failures:
                log.warning(
                    "segmentation failed %d times in a row; the run goes on without labels",
                    self._max_failures,
                )
            return
        self._failures_in_a_row = 0
        if still_there:
            self.stats.labelled += 1
            self.stats.lag_ms.append((time.perf_counter() - queued_at) * 1e3)
        else:
            self.stats.gone += 1
