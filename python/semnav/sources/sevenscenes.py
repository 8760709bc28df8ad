"""Microsoft 7-Scenes raw sequence folder: frame-XXXXXX.color.png / .depth.png / .pose.txt."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from semnav.config import CameraConfig
from semnav.errors import SourceError
from semnav.sources.frame import FrameFiles, Source

MAX_COORDINATE = 1e7  # metres; beyond any place a wearer walks (UTM northings are < 1e7)
FRAME_RATE = 30.0  # Hz; 7-Scenes has no timestamps, frames are consecutive Kinect frames
_NAME = re.compile(r"frame-(\d{6})\.color\.png$")


class SevenScenesSource(Source):
    """A 7-Scenes `seq-XX` folder. Depth is in millimetres (0 and 65535 invalid), so the
    camera config should be the `7scenes` preset or say the same; timestamps are index / 30 s."""

    name = "7scenes"

    def __init__(self, root: str | Path, camera: str | Path | CameraConfig | None = None) -> None:
        super().__init__(root, camera)
        indices = []
        for path in self.root.iterdir():
            match = _NAME.match(path.name)
            if match:
                indices.append(int(match.group(1)))
        if not indices:
            raise SourceError(
                f"{self.root}: no frame-XXXXXX.color.png files; not a 7-Scenes folder"
            )
        indices.sort()
        for index in indices:
            depth = self.root / f"frame-{index:06d}.depth.png"
            if not depth.is_file():
                raise SourceError(f"{depth}: depth image missing for frame {index}")
        self._files = [
            FrameFiles(
                index / FRAME_RATE,
                self.root / f"frame-{index:06d}.color.png",
                self.root / f"frame-{index:06d}.depth.png",
            )
            for index in indices
        ]
        self._indices = indices

    def groundtruth(self) -> list[tuple[float, np.ndarray]]:
        """(timestamp, T_w_c 4x4) from the pose files that exist."""
        out = []
        for index, files in zip(self._indices, self._files):
            path = self.root / f"frame-{index:06d}.pose.txt"
            if not path.is_file():
                continue
            if path.stat().st_size > 4096:
                raise SourceError(f"{path}: too large for a 4x4 pose matrix")
            try:
                pose = np.loadtxt(path, dtype=np.float64)
            except (ValueError, UnicodeDecodeError):
                raise SourceError(f"{path}: not a 4x4 matrix of numbers") from None
            if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
                raise SourceError(f"{path}: expected a finite 4x4 camera-to-world matrix")
            R = pose[:3, :3]
            if not np.allclose(pose[3], [0, 0, 0, 1]) or not np.allclose(
                R @ R.T, np.eye(3), atol=1e-2
            ):
                raise SourceError(f"{path}: not a rigid transform (rotation part not orthonormal)")
            if np.linalg.det(R) < 0:
                raise SourceError(f"{path}: not a rotation (determinant -1: a reflection)")
            if np.abs(pose[:3, 3]).max() > MAX_COORDINATE:
                raise SourceError(f"{path}: translation beyond {MAX_COORDINATE:g} m")
            out.append((files.timestamp, pose))
        return out

    def write_groundtruth(
        self, path: Path, poses: list[tuple[float, np.ndarray]] | None = None
    ) -> Path | None:
        """Writes the poses (read from the pose files unless given) as a TUM trajectory, for
        evaluation, atomically; None if there are none."""
        from semnav.outputs import tum_line, write_text_atomically

        poses = self.groundtruth() if poses is None else poses
        if not poses:
            return None
        header = "# timestamp tx ty tz qx qy qz qw (7-Scenes poses, camera to world)\n"
        write_text_atomically(path, header + "".join(tum_line(t, T) for t, T in poses))
        return path
