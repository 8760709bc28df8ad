"""A run's output folder: refused when it holds an earlier run, written atomically, and
streamed while tracking so an interrupted or killed run keeps what it had tracked."""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from semnav.errors import OutputError

# Everything a run may write. A run records what it wrote in MANIFEST; `--overwrite` removes
# exactly the files an earlier run's manifest lists, never a file semnav did not write.
RUN_FILES = (
    "trajectory.txt",
    "keyframes.txt",
    "config.yaml",
    "report.json",
    "groundtruth.txt",
    "top_view.png",
    "semantic_points.ply",
    "objects.json",
    "navigation_voxels.ply",
    "semantic_top_view.png",
    "octomap.ot",
)
MANIFEST = ".semnav-run"
# Without a manifest (a run of an older version) these alone mark a run's folder.
_RUN_MARKERS = ("report.json", "trajectory.txt", "keyframes.txt")
TRAJECTORY_HEADER = "# timestamp tx ty tz qx qy qz qw (camera to world, metres)\n"


def write_bytes_atomically(path: Path, *parts: bytes) -> None:
    """Writes through a temporary file, fsync and a rename: a crash or a full disk never
    leaves half a file, and the previous file stays until the new one is complete."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with tmp.open("wb") as file:
            for part in parts:
                file.write(part)
            file.flush()
            os.fsync(file.fileno())
        tmp.replace(path)
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write ({error.strerror or error})") from None


def check_output_file(path: Path) -> None:
    """A file semnav is about to write: not a folder, in a folder that exists."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; name the file to write")
    if not path.parent.is_dir():
        raise OutputError(f"{path}: folder {path.parent} does not exist")


def write_text_atomically(path: Path, text: str) -> None:
    write_bytes_atomically(path, text.encode())


def _finite(value: Any) -> Any:
    """JSON has no NaN or infinity (strict parsers reject them): they become null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def write_json(path: Path, data: dict[str, Any]) -> None:
    text = json.dumps(_finite(data), indent=2, allow_nan=False)
    write_text_atomically(Path(path), text + "\n")


def _earlier_run(folder: Path) -> list[str]:
    """Files of an earlier run in `folder` (from its manifest), or [] if there is none."""
    manifest = folder / MANIFEST
    if manifest.is_file():
        listed = manifest.read_text().split()
        return [name for name in listed if name in RUN_FILES and (folder / name).is_file()]
    if any((folder / name).is_file() for name in _RUN_MARKERS):
        return [name for name in _RUN_MARKERS + ("top_view.png",) if (folder / name).is_file()]
    return []


def prepare_run_folder(folder: Path, overwrite: bool, source: Path | None = None) -> Path:
    """Creates `folder`, refuses one that holds an earlier run unless `overwrite` (which
    removes that run's files first), and checks it is writable before any work is done."""
    folder = Path(folder)
    if str(folder) == "":
        raise OutputError("--out is empty; name an output folder")
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder}: exists and is not a folder")
    if source is not None and folder.resolve() == Path(source).resolve():
        raise OutputError(f"{folder}: is the input sequence's folder; choose another --out")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"{folder}: cannot create the output folder ({error.strerror})") from None
    earlier = _earlier_run(folder)
    foreign = [n for n in RUN_FILES if (folder / n).exists() and n not in earlier]
    if foreign:
        raise OutputError(
            f"{folder}: holds {', '.join(foreign)}, which semnav did not write and a run "
            "would replace; choose another --out"
        )
    if earlier and not overwrite:
        raise OutputError(
            f"{folder}: holds an earlier run ({', '.join(earlier)}); "
            "choose another --out or pass --overwrite to replace it"
        )
    for name in earlier:
        try:
            (folder / name).unlink()
        except OSError as error:
            raise OutputError(f"{folder / name}: cannot remove ({error.strerror})") from None
    try:
        # Written first: whatever this run leaves behind, the next one knows it as a run.
        write_text_atomically(folder / MANIFEST, "\n".join(RUN_FILES) + "\n")
    except OutputError as error:
        raise OutputError(f"{folder}: output folder is not writable ({error})") from None
    return folder


def tum_line(timestamp: float, T_w_c: np.ndarray) -> str:
    """One TUM trajectory line (timestamp tx ty tz qx qy qz qw)."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(T_w_c[:3, :3]).as_quat()
    t = T_w_c[:3, 3]
    return (
        f"{timestamp:.6f} {t[0]:.7f} {t[1]:.7f} {t[2]:.7f} "
        f"{q[0]:.7f} {q[1]:.7f} {q[2]:.7f} {q[3]:.7f}\n"
    )


class LiveTrajectory:
    """trajectory.txt written as frames are tracked: each pose as tracking reported it,
    flushed at once and synced to disk every `sync_every_s`, so a run that is killed or
    loses power keeps every frame it tracked. The finished run replaces it atomically with
    the mapped (bundle-adjusted) trajectory."""

    def __init__(self, path: Path, sync_every_s: float = 1.0) -> None:
        self.path = path
        self._sync_every_s = sync_every_s
        self._last_sync = time.monotonic()
        try:
            self._file: TextIO | None = path.open("w")
            self._file.write(TRAJECTORY_HEADER)
            self._file.flush()
        except OSError as error:
            raise OutputError(f"{path}: cannot write ({error.strerror})") from None

    def append(self, timestamp: float, T_w_c: np.ndarray) -> None:
        if self._file is None:
            return
        self._file.write(tum_line(timestamp, T_w_c))
        self._file.flush()
        now = time.monotonic()
        if now - self._last_sync >= self._sync_every_s:
            os.fsync(self._file.fileno())
            self._last_sync = now

    def close(self) -> None:
        if self._file is not None:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            self._file = None


def ply_record(extra: str) -> np.dtype:
    """Vertex record of semnav's binary PLY files: x y z float32, red green blue and `extra`
    uchar."""
    return np.dtype(
        [
            ("x", "<f4"),
            ("y", "<f4"),
            ("z", "<f4"),
            ("red", "u1"),
            ("green", "u1"),
            ("blue", "u1"),
            (extra, "u1"),
        ]  # fmt: skip
    )


def write_ply(
    path: Path, xyz: np.ndarray, rgb: np.ndarray, extra: str, values: np.ndarray, comment: str
) -> Path:
    """Binary little-endian PLY of points with colours and one uchar property, atomically."""
    data = np.empty(len(xyz), ply_record(extra))
    data["x"], data["y"], data["z"] = np.asarray(xyz, np.float32).reshape(-1, 3).T
    data["red"], data["green"], data["blue"] = np.asarray(rgb, np.uint8).reshape(-1, 3).T
    data[extra] = values
    header = (
        f"ply\nformat binary_little_endian 1.0\ncomment {comment}\n"
        f"element vertex {len(data)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"property uchar red\nproperty uchar green\nproperty uchar blue\n"
        f"property uchar {extra}\nend_header\n"
    )
    write_bytes_atomically(path, header.encode(), data.tobytes())
    return path


def read_ply(path: Path, extra: str) -> dict[str, np.ndarray]:
    """Reads back what write_ply wrote: xyz (N, 3), rgb (N, 3) and `extra` (N,)."""
    raw = Path(path).read_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    data = np.frombuffer(raw[end:], ply_record(extra))
    return {
        "xyz": np.stack([data["x"], data["y"], data["z"]], axis=1),
        "rgb": np.stack([data["red"], data["green"], data["blue"]], axis=1),
        extra: data[extra].copy(),
    }
