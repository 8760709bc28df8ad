"""`semnav record`: any source (a live camera, a recording, a folder) written as a TUM RGB-D
folder (rgb/, depth/, rgb.txt, depth.txt, associations.txt, camera.yaml), which `semnav run`
reads back unchanged and anyone can share.

Images are written as they come (colour PNG, depth 16-bit PNG at 5000 units per metre, TUM's
own); the lists and camera.yaml are rewritten atomically every second and at the end, so an
interrupted or crashed recording is a valid folder of the frames listed.
"""

from __future__ import annotations

import io
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from semnav.config import CameraConfig
from semnav.errors import OutputError
from semnav.outputs import write_text_atomically
from semnav.sources.frame import FrameError
from semnav.stopping import StopRequest

log = logging.getLogger("semnav.sources")

DEPTH_SCALE = 5000.0  # PNG units per metre, as TUM RGB-D: 0.2 mm steps up to 13.1 m
LISTS_EVERY_S = 1.0


@dataclass
class Recording:
    folder: Path
    frames: int = 0
    skipped: int = 0  # frames the source could not deliver
    clipped: int = 0  # depth pixels beyond 13.1 m, written as unknown
    stopped: str | None = None  # the signal that ended it early
    stamps: list[float] = field(default_factory=list)


def prepare_recording_folder(folder: Path, overwrite: bool) -> None:
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder}: exists and is not a folder")
    if folder.is_dir() and any(folder.iterdir()):
        if not overwrite:
            raise OutputError(
                f"{folder}: not empty; choose another --out or pass --overwrite to replace "
                "a recording there"
            )
        if not (folder / "associations.txt").is_file():
            raise OutputError(f"{folder}: not empty and not a recording; choose another --out")
        for sub in ("rgb", "depth"):
            for old in (folder / sub).glob("*.png"):
                old.unlink()
    try:
        (folder / "rgb").mkdir(parents=True, exist_ok=True)
        (folder / "depth").mkdir(exist_ok=True)
    except OSError as error:
        raise OutputError(f"{folder}: cannot create the recording ({error.strerror})") from None


def camera_yaml(camera: CameraConfig) -> str:
    data = {
        "width": camera.width,
        "height": camera.height,
        "fx": camera.fx,
        "fy": camera.fy,
        "cx": camera.cx,
        "cy": camera.cy,
        "distortion": list(camera.distortion),
        "depth_scale": DEPTH_SCALE,
        "invalid_depth": [0],
        # How far depth is believed: a replay must track as the source did.
        "baseline": camera.baseline,
        "depth_noise": camera.depth_noise,
        "depth_spread_noise": camera.depth_spread_noise,
    }
    header = "# written by semnav record; depth registered to colour, 16-bit PNG\n"
    return header + yaml.safe_dump(data, sort_keys=False)


def _png(array: np.ndarray) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(array).save(out, format="PNG", compress_level=1)
    return out.getvalue()


def record(
    source: Any,
    folder: str | Path,
    max_frames: int | None = None,
    overwrite: bool = False,
    progress: Callable[[int], None] | None = None,
    stop: StopRequest | None = None,
) -> Recording:
    """Writes every frame of `source` to `folder`. Stops at the source's end, after
    `max_frames`, once `stop` is requested (SIGINT / SIGTERM inside `stop_requests`: `stopped`
    says which; looked at between frames) or on an error, always leaving a valid folder of the
    frames written."""
    folder = Path(folder)
    prepare_recording_folder(folder, overwrite)
    rec = Recording(folder)
    _write_lists(folder, [])  # an --overwrite's old lists name images no longer there
    write_text_atomically(folder / "camera.yaml", camera_yaml(source.camera))
    last_lists = time.perf_counter()
    try:
        for item in source.frames(max_frames=max_frames):
            if stop is not None and stop.requested:
                rec.stopped = stop.signal_name
                break
            if isinstance(item, FrameError):
                rec.skipped += 1
                log.warning("frame %d not recorded: %s", item.index, item.message)
                continue
            if rec.stamps and item.timestamp <= rec.stamps[-1]:
                rec.skipped += 1
                log.warning("frame %d not recorded: timestamp not after the last", item.index)
                continue
            name = f"{item.timestamp:.6f}.png"
            units = np.rint(item.depth.astype(np.float64) * DEPTH_SCALE)
            far = units > 65535
            rec.clipped += int(far.sum())
            units[far | ~np.isfinite(units)] = 0
            # Plain writes (an fsync per image would drop a camera's frames on an SD card): an
            # image is listed only after it was written, and the lists are written atomically.
            (folder / "rgb" / name).write_bytes(_png(item.rgb))
            (folder / "depth" / name).write_bytes(_png(units.astype(np.uint16)))
            rec.stamps.append(item.timestamp)
            rec.frames += 1
            if progress:
                progress(rec.frames)
            if time.perf_counter() - last_lists >= LISTS_EVERY_S:
                _write_lists(folder, rec.stamps)
                last_lists = time.perf_counter()
    finally:
        _write_lists(folder, rec.stamps)
    stream = getattr(source, "stats", None)
    if stop is not None and getattr(stream, "ended", None) == "stopped":
        rec.stopped = stop.signal_name  # it came while the source waited for a frame
    return rec


def _write_lists(folder: Path, stamps: list[float]) -> None:
    names = [f"{t:.6f}" for t in stamps]
    header = "# written by semnav record\n# timestamp filename\n"
    write_text_atomically(folder / "rgb.txt", header + "".join(f"{n} rgb/{n}.png\n" for n in names))
    write_text_atomically(
        folder / "depth.txt", header + "".join(f"{n} depth/{n}.png\n" for n in names)
    )
    write_text_atomically(
        folder / "associations.txt",
        "".join(f"{n} rgb/{n}.png {n} depth/{n}.png\n" for n in names),
    )
