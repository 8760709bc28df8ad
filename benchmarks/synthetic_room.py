"""Tracker bias check on a rendered sequence with an exact camera model: a box room textured with
the sample's photographs, a camera that yaws, pitches, rolls and translates, perfect registered
depth. Runs semnav (deterministic) and reports ATE and the per-axis slope of estimated on true
increments (1 = unbiased); writes benchmarks/results/synthetic_room.md.

    .venv/bin/python benchmarks/synthetic_room.py [--frames 300] [--focal 520]

Used to tell a tracker bias from a camera-model mismatch of a real data set
(benchmarks/seven_scenes_calibration.py).
"""

from __future__ import annotations

import argparse
import datetime
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))
from seven_scenes_calibration import increment_slopes, pinhole_camera_yaml, read_poses  # noqa: E402

from semnav.eval.trajectory import evaluate_trajectory  # noqa: E402

TEXEL = 0.0025  # metres per texture pixel
# Room walls: (axis, coordinate, in-plane axes for texture u and v).
WALLS = [
    (2, 2.5, 0, 1),
    (0, -2.0, 2, 1),
    (0, 2.0, 2, 1),
    (1, -1.5, 0, 2),
    (1, 1.5, 0, 2),
    (2, -2.0, 0, 1),
]


# Furniture (the lights-off benchmark's room): boxes (lo, hi) in metres, y down, the floor at
# y = 1.5; a low cabinet front-left, a tall shelf front-right, a table-height box behind, a
# seat-height one by the right wall and a cupboard by the left: depth alone sees more than the
# walls and the floor in every direction.
FURNITURE = [
    ((-1.2, 0.75, 1.0), (-0.2, 1.5, 1.8)),
    ((0.6, 0.0, 1.2), (1.4, 1.5, 1.6)),
    ((0.3, 0.7, -1.6), (1.2, 1.5, -0.9)),
    ((1.0, 0.9, 0.3), (1.9, 1.5, 0.9)),
    ((-1.9, 0.5, -0.3), (-1.5, 1.5, 0.5)),
]


def _texture_at(texture: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear lookup at texel coordinates (wrapping)."""
    h, w = texture.shape[:2]
    x, y = x % w, y % h
    x0, y0 = np.floor(x).astype(int) % w, np.floor(y).astype(int) % h
    x1, y1 = (x0 + 1) % w, (y0 + 1) % h
    fx, fy = (x - np.floor(x))[:, None], (y - np.floor(y))[:, None]
    return (
        texture[y0, x0] * (1 - fx) * (1 - fy)
        + texture[y0, x1] * fx * (1 - fy)
        + texture[y1, x0] * (1 - fx) * fy
        + texture[y1, x1] * fx * fy
    )


def render(textures, rays_c: np.ndarray, R_w_c: np.ndarray, t_w_c: np.ndarray, boxes=()):
    """Colour, depth (along the optical axis) and index (into WALLS, then `boxes`) of the first
    surface each pixel's ray hits."""
    d = rays_c @ R_w_c.T
    nearest = np.full(len(d), np.inf)
    colour = np.zeros((len(d), 3), np.float32)
    wall = np.zeros(len(d), np.uint8)
    for index, (texture, (axis, value, ua, va)) in enumerate(zip(textures, WALLS, strict=True)):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (value - t_w_c[axis]) / d[:, axis]
        hit = (t > 0) & (t < nearest)
        p = t_w_c + t[hit, None] * d[hit]
        colour[hit] = _texture_at(texture, p[:, ua] / TEXEL, p[:, va] / TEXEL)
        nearest[hit] = t[hit]
        wall[hit] = index
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        for k, (lo, hi) in enumerate(boxes):
            t0, t1 = (np.array(lo) - t_w_c) * inv, (np.array(hi) - t_w_c) * inv
            entry = np.minimum(t0, t1)
            near, far = np.nanmax(entry, axis=1), np.nanmin(np.maximum(t0, t1), axis=1)
            hit = (far >= near) & (near > 0) & (near < nearest)
            p = t_w_c + near[hit, None] * d[hit]
            axis = np.nanargmax(entry[hit], axis=1)  # the face the ray enters by
            u = np.take_along_axis(p, ((axis + 1) % 3)[:, None], 1)[:, 0]
            v = np.take_along_axis(p, ((axis + 2) % 3)[:, None], 1)[:, 0]
            colour[hit] = _texture_at(textures[k % len(textures)], u / TEXEL + 97, v / TEXEL + 31)
            nearest[hit] = near[hit]
            wall[hit] = len(WALLS) + k
    return colour, nearest, wall  # rays have z = 1 in the camera, so t is the depth


def default_pose(s: float) -> tuple[Rotation, np.ndarray]:
    """The bias check's camera at time s: yaw, pitch, roll and translation, all smooth."""
    R_w_c = Rotation.from_euler(
        "yxz", [0.35 * np.sin(0.5 * s), 0.15 * np.sin(0.8 * s + 1), 0.08 * np.sin(0.6 * s)]
    )
    t_w_c = np.array([0.4 * np.sin(0.3 * s), 0.15 * np.sin(0.7 * s), 0.3 * np.sin(0.4 * s)])
    return R_w_c, t_w_c


def write_sequence(
    out: Path,
    frames: int,
    focal: float,
    pose: Callable[[float], tuple[Rotation, np.ndarray]] = default_pose,
    rate: float = 30.0,
    exposure: float = 0.0,
    blur_steps: int = 1,
    boxes=(),
) -> list[np.ndarray]:
    """Writes the rendered TUM folder; returns each frame's wall-index image (480, 640).
    `boxes` (e.g. FURNITURE) stand in the room.
    With `exposure` (seconds) each colour image averages `blur_steps` renders over the
    exposure ending at the frame's time: motion blur."""
    photos = sorted((ROOT / "data" / "sample" / "rgb").glob("*.jpg"))
    textures = [
        np.asarray(Image.open(photos[i * (len(photos) // 6)]).convert("RGB")).astype(np.float32)
        for i in range(6)
    ]
    (out / "rgb").mkdir(parents=True)
    (out / "depth").mkdir()
    u, v = np.meshgrid(np.arange(640.0), np.arange(480.0))
    rays_c = np.stack([(u - 320) / focal, (v - 240) / focal, np.ones_like(u)], -1).reshape(-1, 3)
    gt, assoc, walls = [], [], []
    for i in range(frames):
        s = i / rate
        R_w_c, t_w_c = pose(s)
        colour, depth, wall = render(textures, rays_c, R_w_c.as_matrix(), t_w_c, boxes)
        for k in range(1, blur_steps):
            R_k, t_k = pose(s - exposure * k / (blur_steps - 1))
            colour += render(textures, rays_c, R_k.as_matrix(), t_k, boxes)[0]
        colour /= blur_steps
        walls.append(wall.reshape(480, 640))
        stamp = f"{1000 + s:.6f}"
        Image.fromarray(np.clip(colour, 0, 255).astype(np.uint8).reshape(480, 640, 3)).save(
            out / "rgb" / f"{stamp}.png"
        )
        Image.fromarray(np.clip(depth * 5000, 0, 65535).astype(np.uint16).reshape(480, 640)).save(
            out / "depth" / f"{stamp}.png"
        )
        q = R_w_c.as_quat()
        gt.append(f"{stamp} {t_w_c[0]} {t_w_c[1]} {t_w_c[2]} {q[0]} {q[1]} {q[2]} {q[3]}")
        assoc.append(f"{stamp} rgb/{stamp}.png {stamp} depth/{stamp}.png")
    (out / "groundtruth.txt").write_text("\n".join(gt) + "\n")
    (out / "associations.txt").write_text("\n".join(assoc) + "\n")
    (out / "camera.yaml").write_text(pinhole_camera_yaml(focal))
    return walls


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--focal", type=float, default=520.0)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "synthetic_room.md"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        write_sequence(work / "room", args.frames, args.focal)
        (work / "config.yaml").write_text("deterministic: true\n")
        subprocess.run(
            [
                sys.executable,
                "-m",
                "semnav.cli",
                "run",
                str(work / "room"),
                "--out",
                str(work / "out"),
                "--config",
                str(work / "config.yaml"),
                "--no-evaluate",
                "--overwrite",
            ],
            check=True,
            capture_output=True,
        )
        gt = read_poses(work / "room" / "groundtruth.txt")
        est = read_poses(work / "out" / "trajectory.txt")
        rot, trans = increment_slopes(gt, est)
        ate = evaluate_trajectory(
            work / "room" / "groundtruth.txt", work / "out" / "trajectory.txt"
        ).ate_rmse
    lines = [
        "# Synthetic room: tracker bias with an exact camera model",
        "",
        f"{datetime.date.today().isoformat()}, {args.frames} rendered frames, focal {args.focal:.0f}, "
        "deterministic mode. Command: `.venv/bin/python benchmarks/synthetic_room.py`",
        "",
        "| tracked | ATE cm | pitch (x) | yaw (y) | roll (z) | t x | t y | t z |",
        "|---|---|---|---|---|---|---|---|",
        f"| {len(est)}/{args.frames} | {100 * ate:.2f} | "
        + " | ".join(f"{v:.3f}" for v in (*rot, *trans))
        + " |",
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
