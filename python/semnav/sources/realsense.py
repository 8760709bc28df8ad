"""Intel RealSense cameras (D415 / D435 / D455 ...) and their recordings, through
librealsense's Python binding (pyrealsense2, `pip install semnav[realsense]`).

Depth is aligned to colour by the SDK's own `rs.align`; the intrinsics come from the colour
stream and the depth units from the depth sensor, never typed in. Timestamps are the device's
(hardware clock, milliseconds) in seconds. A recording (.bag from older SDKs, .db3 / rosbag2
from librealsense 2.59, which writes only that) is played back frame by frame in the SDK's
non-real-time mode, which waits for the run, so no frame is dropped; a live camera keeps only
its newest frame.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from semnav.config import CameraConfig
from semnav.errors import SourceError
from semnav.sources.frame import RGBDFrame
from semnav.sources.open import RECORDING_SUFFIXES
from semnav.sources.stream import Disconnected, StreamSource

log = logging.getLogger("semnav.sources")

NO_FRAME_S = 2.0  # a live camera silent this long is taken as gone


def import_realsense() -> Any:
    try:
        import pyrealsense2 as rs
    except ImportError:
        raise SourceError(
            "RealSense support needs librealsense's Python binding: "
            "pip install 'semnav[realsense]' (or pip install pyrealsense2)"
        ) from None
    return rs


def camera_from_intrinsics(
    rs: Any, intrinsics: Any, depth_units: float, where: str
) -> CameraConfig:
    """A CameraConfig from a colour stream's rs.intrinsics and the depth units (metres)."""
    if intrinsics.width <= 0 or intrinsics.height <= 0 or intrinsics.fx <= 0 or intrinsics.fy <= 0:
        raise SourceError(f"{where}: the colour stream reports no intrinsics")
    if not depth_units > 0:
        raise SourceError(f"{where}: the depth sensor reports no depth units")
    coeffs = [float(c) for c in intrinsics.coeffs]
    # Brown-Conrady is OpenCV's k1 k2 p1 p2 k3; "none" and the inverse model of colour
    # streams whose images are already rectified carry zeros or a near-identity.
    if intrinsics.model not in (rs.distortion.brown_conrady, rs.distortion.none) or not any(coeffs):
        coeffs = [0.0] * 5
    return CameraConfig(
        width=int(intrinsics.width),
        height=int(intrinsics.height),
        fx=float(intrinsics.fx),
        fy=float(intrinsics.fy),
        cx=float(intrinsics.ppx),
        cy=float(intrinsics.ppy),
        distortion=coeffs[:5],
        depth_scale=1.0 / depth_units,
        invalid_depth=[0],
    )


def _needs_alignment(rs: Any, streams: dict[Any, Any]) -> bool:
    """Whether depth must be aligned to colour: always, unless the two streams have the same
    intrinsics and no extrinsics between them (a recording of depth already registered, as
    `semnav record` and other tools write). rs.align would still reproject such depth and
    leave holes at edges (~3 % of the pixels), for nothing."""
    depth = streams[rs.stream.depth].as_video_stream_profile()
    colour = streams[rs.stream.color].as_video_stream_profile()
    try:
        depth.get_extrinsics_to(colour)
        return True
    except RuntimeError:
        pass
    a, b = depth.get_intrinsics(), colour.get_intrinsics()
    same = (a.width, a.height, a.fx, a.fy, a.ppx, a.ppy) == (
        b.width,
        b.height,
        b.fx,
        b.fy,
        b.ppx,
        b.ppy,
    )
    return not same


class RealSenseSource(StreamSource):
    """A RealSense camera (`serial`, or the first one found) or a recording (`path`)."""

    name = "realsense"

    def __init__(
        self,
        path: str | Path | None = None,
        serial: str | None = None,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        reconnect: bool = False,
    ) -> None:
        self.rs = import_realsense()
        self.path = Path(path) if path is not None else None
        self.serial = serial
        self.size, self.fps = (width, height), fps
        self.live = self.path is None
        if self.path is not None:
            if self.path.suffix.lower() not in RECORDING_SUFFIXES:
                raise SourceError(f"{self.path}: not a RealSense recording (.bag or .db3)")
            if not self.path.is_file():
                raise SourceError(f"{self.path}: recording not found")
        root = self.path if self.path is not None else f"realsense:{serial or 'first'}"
        self._pipe: Any = None
        super().__init__(root, reconnect=reconnect and self.live)

    def open(self) -> CameraConfig:
        rs = self.rs
        config = rs.config()
        where = str(self.root)
        if self.path is not None:
            config.enable_device_from_file(str(self.path), repeat_playback=False)
        else:
            if self.serial:
                config.enable_device(self.serial)
            w, h = self.size
            config.enable_stream(rs.stream.color, w, h, rs.format.rgb8, self.fps)
            config.enable_stream(rs.stream.depth, w, h, rs.format.z16, self.fps)
        pipe = rs.pipeline()
        try:
            profile = pipe.start(config)
        except RuntimeError as error:
            what = "cannot play the recording" if self.path else "no RealSense camera"
            raise SourceError(f"{where}: {what} ({error})") from None
        self._pipe = pipe
        device = profile.get_device()
        self._playback = device.as_playback() if self.path is not None else None
        if self._playback is not None:
            # Paused at once (playing starts with the pipeline, in real time, and would drop
            # the first frames), then resumed in non-real-time mode on the first read: the
            # SDK then waits for the run to take each frameset. Pausing between frames as well
            # (done before) is not needed, and pause() in this mode can wait for an internal
            # timeout (librealsense #12518): a 60-frame replay took up to 450 s on a busy
            # machine instead of 3 s, and once hung in resume().
            self._playback.pause()
            self._playback.set_real_time(False)
        streams = {s.stream_type(): s for s in profile.get_streams()}
        for kind, name in ((rs.stream.color, "colour"), (rs.stream.depth, "depth")):
            if kind not in streams:
                self._close()
                raise SourceError(
                    f"{where}: the {'recording' if self.path else 'camera'} has no {name} stream"
                )
        try:
            units = float(device.first_depth_sensor().get_depth_scale())
        except RuntimeError:
            units = 0.0
        colour = streams[rs.stream.color].as_video_stream_profile()
        if colour.format() not in (rs.format.rgb8, rs.format.bgr8):
            self._close()
            raise SourceError(f"{where}: colour is {colour.format()}; semnav reads rgb8 or bgr8")
        self._bgr = colour.format() == rs.format.bgr8
        try:
            intrinsics = colour.get_intrinsics()
        except RuntimeError:
            self._close()
            raise SourceError(f"{where}: the colour stream reports no intrinsics") from None
        try:
            camera = camera_from_intrinsics(rs, intrinsics, units, where)
        except SourceError:
            self._close()
            raise
        self._units = np.float32(units)
        self._period_ms = 1000.0 / max(1, colour.fps())
        self._align = rs.align(rs.stream.color) if _needs_alignment(rs, streams) else None
        if self._align is None:
            log.info("%s: depth is already on the colour pixels; not re-aligned", where)
        self._last_colour: int | None = None
        return camera

    def _next(self) -> RGBDFrame | None:
        import time

        rs = self.rs
        playback = self._playback
        deadline = time.monotonic() + NO_FRAME_S
        while True:
            if self.stopping or self._pipe is None:
                return None
            if playback is None and time.monotonic() > deadline:
                # Framesets come but never a colour image with its depth: as good as gone.
                raise Disconnected(f"no colour image with its depth for {NO_FRAME_S:.0f} s")
            if playback is not None and playback.current_status() == rs.playback_status.paused:
                playback.resume()
            ok, frames = self._pipe.try_wait_for_frames(int(NO_FRAME_S * 1000))
            if not ok:
                if playback is not None:
                    if playback.current_status() == rs.playback_status.stopped:
                        return None
                    continue
                raise Disconnected(f"no frame for {NO_FRAME_S:.0f} s")
            frame = self._pair(frames)
            if frame is not None:
                return frame

    def _pair(self, frames: Any) -> RGBDFrame | None:
        """The frameset as a frame when it holds a new colour image and the depth taken with it
        (the SDK's syncer also hands out a new depth with the previous colour)."""
        colour, depth = frames.get_color_frame(), frames.get_depth_frame()
        if not colour or not depth:
            return None
        number = colour.get_frame_number()
        if self._last_colour is not None and number <= self._last_colour:
            return None
        if abs(colour.get_timestamp() - depth.get_timestamp()) > self._period_ms / 2:
            return None
        if self._align is not None:
            depth = self._align.process(frames).get_depth_frame()
        rgb = np.asanyarray(colour.get_data())
        if self._bgr:
            rgb = rgb[:, :, ::-1]
        z16 = np.asanyarray(depth.get_data())
        c = self.camera
        if rgb.shape[:2] != (c.height, c.width) or z16.shape != (c.height, c.width):
            raise SourceError(
                f"{self.root}: colour {rgb.shape[1]}x{rgb.shape[0]} and aligned depth "
                f"{z16.shape[1]}x{z16.shape[0]} do not match the {c.width}x{c.height} camera"
            )
        self._last_colour = number
        self.count_frame_number(number)
        return RGBDFrame(
            self.stats.captured,
            colour.get_timestamp() / 1000.0,
            np.array(rgb, dtype=np.uint8, copy=True),
            z16.astype(np.float32) * self._units,
        )

    def _close(self) -> None:
        if self._pipe is not None:
            try:
                self._pipe.stop()
            except RuntimeError:
                pass
            self._pipe = None
