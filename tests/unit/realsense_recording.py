"""Writes a RealSense recording without a camera: librealsense's software device, fed the
frames of a folder, recorded by rs.recorder (librealsense 2.59 writes rosbag2 .db3)."""

from __future__ import annotations

import gc
from pathlib import Path

import numpy as np


def write_recording(
    source,
    path: Path,
    frames: int,
    depth_units: float = 1 / 5000,
    streams=("depth", "color"),
    unregistered: bool = False,
) -> Path:
    """Records the first `frames` frames of `source` (a semnav Source) to `path`: colour rgb8
    and depth z16 in `depth_units` metres, the source camera's intrinsics on both streams.
    `unregistered`: the depth images as the depth camera took them (its own intrinsics,
    `camera.depth_camera`), with identity extrinsics to colour, for the SDK to align."""
    import pyrealsense2 as rs

    from semnav import _core

    cam = source.camera
    device = rs.software_device()

    def intrinsics(own=None):
        i = rs.intrinsics()
        i.width, i.height = cam.width, cam.height
        k = own or cam
        i.ppx, i.ppy, i.fx, i.fy = k.cx, k.cy, k.fx, k.fy
        i.model, i.coeffs = rs.distortion.none, [0.0] * 5
        return i

    def stream(kind, fmt, bpp, uid, own=None):
        v = rs.video_stream()
        v.type, v.index, v.uid = kind, 0, uid
        v.width, v.height, v.fps, v.bpp, v.fmt = cam.width, cam.height, 30, bpp, fmt
        v.intrinsics = intrinsics(own)
        return v

    sensors = []
    if "depth" in streams:
        depth = device.add_sensor("Depth")
        own = cam.depth_camera if unregistered else None
        profile = depth.add_video_stream(stream(rs.stream.depth, rs.format.z16, 2, 1, own))
        depth.add_read_only_option(rs.option.depth_units, depth_units)
        sensors.append(("depth", depth, profile, 2))
    if "color" in streams:
        colour = device.add_sensor("Color")
        profile = colour.add_video_stream(stream(rs.stream.color, rs.format.rgb8, 3, 2))
        sensors.append(("color", colour, profile, 3))
    if unregistered:
        identity = rs.extrinsics()
        identity.rotation, identity.translation = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], [0.0] * 3
        sensors[0][2].register_extrinsics_to(sensors[1][2], identity)
    recorder = rs.recorder(str(path), device)
    queue = rs.frame_queue(100)
    for _, sensor, profile, _ in sensors:
        sensor.open(profile)
        sensor.start(queue)
    for k, f in enumerate(source.frames(max_frames=frames)):
        metres = f.depth
        if unregistered:  # the file as the depth camera wrote it
            raw = _core.read_depth_raw(str(source._files[k].depth))
            metres = raw.astype(np.float64) / cam.depth_scale
        images = {
            "depth": np.rint(np.asarray(metres, np.float64) / depth_units).astype(np.uint16),
            "color": np.ascontiguousarray(f.rgb),
        }
        for name, sensor, profile, bpp in sensors:
            frame = rs.software_video_frame()
            frame.pixels = images[name]
            frame.stride, frame.bpp = cam.width * bpp, bpp
            frame.timestamp = f.timestamp * 1000.0
            frame.domain = rs.timestamp_domain.hardware_clock
            frame.frame_number = f.index
            frame.profile = profile.as_video_stream_profile()
            sensor.on_video_frame(frame)
        while queue.poll_for_frame():
            pass
    for _, sensor, _, _ in sensors:
        sensor.stop()
        sensor.close()
    del recorder, device, sensors
    gc.collect()  # the recorder writes the file out when it is destroyed
    return path
