"""Shared fixtures: tiny generated RGB-D folders and the path to the shared real data."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
SAMPLE = ROOT / "data" / "sample"

# The smallest frame the default 8-level pyramid accepts (its top level keeps 40 px).
WIDTH, HEIGHT = 192, 144
CAMERA_YAML = """width: 192
height: 144
fx: 150.0
fy: 150.0
cx: 96.0
cy: 72.0
distortion: [0.0, 0.0, 0.0, 0.0, 0.0]
depth_scale: 5000.0
"""


def write_png(path: Path, image: np.ndarray) -> None:
    """Minimal PNG writer (8-bit grey/RGB, 16-bit grey) so tests need no imaging library."""
    if image.dtype == np.uint16 and image.ndim == 2:
        colour, depth, rows = 0, 16, image.astype(">u2")
    elif image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3:
        colour, depth, rows = 2, 8, image
    elif image.dtype == np.uint8 and image.ndim == 2:
        colour, depth, rows = 0, 8, image
    else:
        raise ValueError(f"unsupported {image.dtype} {image.shape}")
    height, width = image.shape[:2]
    raw = b"".join(b"\x00" + rows[r].tobytes() for r in range(height))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    header = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw))
        + chunk(b"IEND", b"")
    )


def make_tum_folder(
    root: Path,
    stamps: list[float],
    depth_stamps: list[float] | None = None,
    associations: bool = True,
    camera: bool = True,
    groundtruth: bool = True,
) -> Path:
    """A TUM-layout folder of 192x144 frames: rgb/, depth/, lists, optional associations,
    camera.yaml and ground truth."""
    rng = np.random.default_rng(0)
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    depth_stamps = stamps if depth_stamps is None else depth_stamps
    for t in stamps:
        write_png(
            root / "rgb" / f"{t:.6f}.png", rng.integers(0, 255, (HEIGHT, WIDTH, 3), dtype=np.uint8)
        )
    for t in depth_stamps:
        depth = np.full((HEIGHT, WIDTH), 10000, dtype=np.uint16)  # 2 m
        depth[0, 0] = 0
        write_png(root / "depth" / f"{t:.6f}.png", depth)
    (root / "rgb.txt").write_text("# rgb\n" + "".join(f"{t:.6f} rgb/{t:.6f}.png\n" for t in stamps))
    (root / "depth.txt").write_text(
        "# depth\n" + "".join(f"{t:.6f} depth/{t:.6f}.png\n" for t in depth_stamps)
    )
    if associations:
        (root / "associations.txt").write_text(
            "".join(f"{t:.6f} rgb/{t:.6f}.png {t:.6f} depth/{t:.6f}.png\n" for t in stamps)
        )
    if camera:
        (root / "camera.yaml").write_text(CAMERA_YAML)
    if groundtruth:
        (root / "groundtruth.txt").write_text(
            "# gt\n" + "".join(f"{t:.6f} {0.1 * i:.4f} 0 0 0 0 0 1\n" for i, t in enumerate(stamps))
        )
    return root


@pytest.fixture
def tum_folder(tmp_path: Path) -> Path:
    return make_tum_folder(tmp_path / "seq", [1.0 + i / 30 for i in range(5)])


def shared(name: str) -> Path:
    path = SHARED_DATA / name
    if not path.is_dir():
        pytest.skip(f"{path} not present")
    return path
