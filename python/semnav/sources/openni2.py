"""Structured-light sensors through OpenNI2 (Kinect v1 via its driver, Asus Xtion, Orbbec
Astra): the `openni` Python binding (`pip install openni`) over the OpenNI2 runtime (Debian:
`apt install libopenni2-0`). Depth is registered to colour by the device
(IMAGE_REGISTRATION_DEPTH_TO_COLOR); OpenNI2 gives no calibration, so the focal length comes
from the colour stream's field of view. A live source: the newest pair is kept.

Not run here: neither the runtime nor a sensor is on this machine; `semnav run openni2` says
which is missing.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from semnav.config import CameraConfig
from semnav.errors import SourceError
from semnav.sources.frame import RGBDFrame
from semnav.sources.stream import Disconnected, StreamSource


def import_openni2() -> Any:
    try:
        from openni import openni2
    except ImportError:
        raise SourceError(
            "OpenNI2 support needs its Python binding and runtime: pip install openni, "
            "and the OpenNI2 library (Debian: apt install libopenni2-0)"
        ) from None
    return openni2


class OpenNI2Source(StreamSource):
    name = "openni2"
    live = True

    def __init__(self, uri: str | None = None, reconnect: bool = False) -> None:
        self.ni = import_openni2()
        self.uri = uri
        self._device: Any = None
        super().__init__(f"openni2:{uri or 'first'}", reconnect=reconnect)

    def open(self) -> CameraConfig:
        ni = self.ni
        try:
            ni.initialize()
        except Exception as error:  # noqa: BLE001 - the binding raises its own types
            raise SourceError(
                f"{self.root}: the OpenNI2 runtime did not load ({error}); "
                "Debian: apt install libopenni2-0"
            ) from None
        try:
            device = ni.Device.open_file(self.uri.encode()) if self.uri else ni.Device.open_any()
        except Exception as error:  # noqa: BLE001
            raise SourceError(f"{self.root}: no OpenNI2 sensor ({error})") from None
        self._device = device
        self._colour, self._depth = device.create_color_stream(), device.create_depth_stream()
        device.set_image_registration_mode(ni.IMAGE_REGISTRATION_DEPTH_TO_COLOR)
        device.set_depth_color_sync_enabled(True)
        self._colour.start()
        self._depth.start()
        mode = self._colour.get_video_mode()
        w, h = mode.resolutionX, mode.resolutionY
        fov = self._colour.get_horizontal_fov()
        if not (w > 0 and h > 0 and 0 < fov < math.pi):
            raise SourceError(f"{self.root}: the colour stream reports no field of view")
        f = w / 2 / math.tan(fov / 2)
        return CameraConfig(
            width=w, height=h, fx=f, fy=f, cx=w / 2 - 0.5, cy=h / 2 - 0.5, depth_scale=1000.0
        )

    def _next(self) -> RGBDFrame | None:
        ni = self.ni
        try:
            ready = ni.wait_for_any_stream([self._depth], 2.0)
        except Exception as error:  # noqa: BLE001
            raise Disconnected(str(error)) from None
        if ready is None:
            raise Disconnected("no frame for 2 s")
        depth = self._depth.read_frame()
        colour = self._colour.read_frame()
        c = self.camera
        rgb = np.frombuffer(colour.get_buffer_as_uint8(), np.uint8).reshape(c.height, c.width, 3)
        mm = np.frombuffer(depth.get_buffer_as_uint16(), np.uint16)
        if mm.size != c.width * c.height:
            raise SourceError(f"{self.root}: depth and colour resolutions differ")
        self.count_frame_number(colour.frameIndex)
        return RGBDFrame(
            self.stats.captured,
            colour.timestamp / 1e6,  # microseconds
            rgb.copy(),
            mm.reshape(c.height, c.width).astype(np.float32) / 1000.0,
        )

    def _close(self) -> None:
        if self._device is not None:
            for stream in (self._colour, self._depth):
                try:
                    stream.stop()
                except Exception:  # noqa: BLE001, S110 - closing a gone device
                    pass
            self._device = None
