"""Luxonis OAK-D cameras through DepthAI v3 (`pip install semnav[oak]`): the colour camera
(CAM_A) and stereo depth aligned to it on the device, paired by the device's Sync node,
intrinsics read from the device's calibration. A live source: the newest pair is kept.

Written against depthai 3.12's API (the calls checked against its signatures); it has not
been run on an OAK here: none is attached, and DepthAI builds no device pipeline without one.
"""

from __future__ import annotations

from datetime import timedelta
from typing import Any

import numpy as np

from semnav.config import CameraConfig
from semnav.errors import SourceError
from semnav.sources.frame import RGBDFrame
from semnav.sources.stream import Disconnected, StreamSource

NO_FRAME_S = 2.0


def import_depthai() -> Any:
    try:
        import depthai as dai
    except ImportError:
        raise SourceError(
            "OAK support needs Luxonis DepthAI: pip install 'semnav[oak]' (or pip install depthai)"
        ) from None
    return dai


class OakSource(StreamSource):
    """An OAK-D (`device_id`: its MX id or IP, or the first one found)."""

    name = "oak"
    live = True

    def __init__(
        self,
        device_id: str | None = None,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        reconnect: bool = False,
    ) -> None:
        self.dai = import_depthai()
        self.device_id = device_id
        self.size, self.fps = (width, height), fps
        self._pipeline: Any = None
        super().__init__(f"oak:{device_id or 'first'}", reconnect=reconnect)

    def open(self) -> CameraConfig:
        dai = self.dai
        found = dai.Device.getAllAvailableDevices()
        if self.device_id:
            found = [d for d in found if self.device_id in (d.getDeviceId(), d.name)]
        if not found:
            which = f" '{self.device_id}'" if self.device_id else ""
            raise SourceError(f"{self.root}: no OAK device{which} found (is it plugged in?)")
        device = dai.Device(found[0])
        w, h = self.size
        try:
            K = np.array(
                device.readCalibration().getCameraIntrinsics(dai.CameraBoardSocket.CAM_A, w, h)
            )
        except RuntimeError:
            K = np.zeros((3, 3))
        if K.shape != (3, 3) or not K[0, 0] > 0:
            device.close()
            raise SourceError(f"{self.root}: the device's calibration has no colour intrinsics")
        pipeline = dai.Pipeline(device)
        colour = pipeline.create(dai.node.Camera).build(dai.CameraBoardSocket.CAM_A)
        rgb = colour.requestOutput((w, h), dai.ImgFrame.Type.RGB888i, fps=self.fps)
        stereo = pipeline.create(dai.node.StereoDepth).build(
            autoCreateCameras=True, presetMode=dai.node.StereoDepth.PresetMode.DEFAULT, fps=self.fps
        )
        stereo.setDepthAlign(dai.CameraBoardSocket.CAM_A)
        stereo.setOutputSize(w, h)
        sync = pipeline.create(dai.node.Sync)
        rgb.link(sync.inputs["rgb"])
        stereo.depth.link(sync.inputs["depth"])
        self._queue = sync.out.createOutputQueue(maxSize=1, blocking=False)
        try:
            pipeline.start()
        except RuntimeError as error:
            device.close()
            raise SourceError(f"{self.root}: the device did not start ({error})") from None
        self._pipeline = pipeline
        # Stereo depth on the OAK is in millimetres, aligned to (and rectified like) CAM_A.
        return CameraConfig(
            width=w, height=h, fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2],
            depth_scale=1000.0, invalid_depth=[0],
        )  # fmt: skip

    def _next(self) -> RGBDFrame | None:
        try:
            group = self._queue.get(timedelta(seconds=NO_FRAME_S))
        except RuntimeError as error:  # the device went away (X_LINK_ERROR)
            raise Disconnected(str(error)) from None
        if group is None:
            raise Disconnected(f"no frame for {NO_FRAME_S:.0f} s")
        rgb, depth = group["rgb"], group["depth"]
        self.count_frame_number(group.getSequenceNum())
        return RGBDFrame(
            self.stats.captured,
            rgb.getTimestampDevice().total_seconds(),
            np.ascontiguousarray(rgb.getFrame(), dtype=np.uint8),
            depth.getFrame().astype(np.float32) / 1000.0,
        )

    def _close(self) -> None:
        if self._pipeline is not None:
            try:
                self._pipeline.stop()
            except RuntimeError:
                pass
            self._pipeline = None
