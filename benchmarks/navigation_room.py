"""Navigation classes and objects from depth on a rendered room with known geometry.

A room of boxes (world z up): a floor that steps down 0.25 m beyond x = 4, two walls (one with
a door-wide gap), a box on the floor, a table, a seat-height bench and a shelf at head height
(1.45-1.55 m, nothing under it). A chest-height camera (1.3 m) walks forward, looking around;
its depth images are unprojected with the true poses, the floor is fitted (RANSAC with the first
camera's up as the only prior) and the navigation map classifies voxels and finds objects.
Scored: floor normal error, per-class voxel accuracy, each object's centroid error. Writes
benchmarks/results/navigation_room.md.

    .venv/bin/python benchmarks/navigation_room.py [--frames 80]

This measures the geometry stage with exact poses; `semnav run` feeds it SLAM keyframe poses.
"""

from __future__ import annotations

import argparse
import datetime
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
WIDTH, HEIGHT, FOCAL = 640, 480, 525.0


@dataclass(frozen=True)
class Box:
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    nav: str  # the navigation class its surface is (ground truth)


def leg_boxes(x0, x1, y0, y1, top):
    s = 0.05
    return [
        Box((x, y, 0.0), (x + s, y + s, top), "obstacle")
        for x in (x0, x1 - s)
        for y in (y0, y1 - s)
    ]


SCENE = [
    Box((-1.0, -2.0, -0.1), (4.0, 2.0, 0.0), "floor"),
    Box((4.0, -2.0, -0.35), (7.0, 2.0, -0.25), "drop-off"),  # a step down 0.25 m
    Box((-1.0, 2.0, 0.0), (7.0, 2.1, 2.6), "wall"),
    Box((-1.0, -2.1, 0.0), (2.0, -2.0, 2.6), "wall"),  # a door-wide gap at x 2.0-2.9
    Box((2.9, -2.1, 0.0), (7.0, -2.0, 2.6), "wall"),
    Box((2.0, -2.1, 2.05), (2.9, -2.0, 2.6), "wall"),  # lintel
    Box((1.5, 0.6, 0.0), (1.9, 1.0, 0.3), "obstacle"),  # a box on the floor
    Box((2.5, 0.7, 0.72), (3.3, 1.5, 0.76), "obstacle"),  # table top
    *leg_boxes(2.5, 3.3, 0.7, 1.5, 0.72),
    Box((1.0, -1.5, 0.42), (1.8, -1.1, 0.46), "obstacle"),  # bench seat
    *leg_boxes(1.0, 1.8, -1.5, -1.1, 0.42),
    Box((3.0, -0.6, 1.45), (3.4, 0.2, 1.55), "overhang"),  # a shelf at head height
]
OBJECTS = {  # kind: expected centroid (surfaces: top middle; others: box middle)
    "obstacle": (1.7, 0.8, 0.15),
    "table-height surface": (2.9, 1.1, 0.76),
    "seat": (1.4, -1.3, 0.46),
    "low ceiling": (3.2, -0.2, 1.5),
    "doorway": (2.45, -2.05, 1.0),  # the gap's middle at 1 m
}
NAV_GT = ("floor", "wall", "obstacle", "overhang", "drop-off")


def render(
    R_w_c: np.ndarray, t_w_c: np.ndarray, step: int = 1, boxes: list[Box] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Depth (along the optical axis) and index of the box each ray hits first, for every
    `step`th pixel of the 640x480 image; `boxes` default to this room."""
    u, v = np.meshgrid(np.arange(0, WIDTH, step) + 0.5, np.arange(0, HEIGHT, step) + 0.5)
    rays_c = np.stack([(u - WIDTH / 2) / FOCAL, (v - HEIGHT / 2) / FOCAL, np.ones_like(u)], -1)
    d = rays_c.reshape(-1, 3) @ R_w_c.T
    nearest = np.full(len(d), np.inf)
    which = np.full(len(d), -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        for index, box in enumerate(SCENE if boxes is None else boxes):
            t0 = (np.array(box.lo) - t_w_c) * inv
            t1 = (np.array(box.hi) - t_w_c) * inv
            near = np.nanmax(np.minimum(t0, t1), axis=1)
            far = np.nanmin(np.maximum(t0, t1), axis=1)
            hit = (far >= near) & (near > 0) & (near < nearest)
            nearest[hit] = near[hit]
            which[hit] = index
    return nearest.reshape(u.shape), which.reshape(u.shape)


def camera_pose(i: int, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Walks from x = -0.5 to 3.0 at chest height, looking forward and around."""
    s = i / max(frames - 1, 1)
    yaw = 0.6 * np.sin(2 * np.pi * 2 * s)
    tilt = np.radians(22 + 13 * np.sin(2 * np.pi * 3 * s))
    f = np.array([np.cos(tilt) * np.cos(yaw), np.cos(tilt) * np.sin(yaw), -np.sin(tilt)])
    right = np.cross(f, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(f, right)
    return np.stack([right, down, f], axis=1), np.array([-0.5 + 3.5 * s, 0.1 * np.sin(7 * s), 1.3])


def scene_points(frames: int, step: int = 4):
    """World points of every frame (every `step`th pixel), their true classes, and the first
    camera's up axis and position (the only prior the floor fit gets)."""
    points, classes = [], []
    for i in range(frames):
        R, t = camera_pose(i, frames)
        depth, which = render(R, t, step)
        u, v = np.meshgrid(np.arange(0, WIDTH, step) + 0.5, np.arange(0, HEIGHT, step) + 0.5)
        ok = np.isfinite(depth) & (which >= 0) & (depth < 6.0)
        p_c = np.stack(
            [(u - WIDTH / 2) / FOCAL * depth, (v - HEIGHT / 2) / FOCAL * depth, depth], -1
        )
        points.append(p_c[ok] @ R.T + t)
        classes.append(np.array([SCENE[k].nav for k in which[ok]]))
    R0, t0 = camera_pose(0, frames)
    return np.concatenate(points), np.concatenate(classes), -R0[:, 1], t0


def evaluate(frames: int = 80, step: int = 4) -> dict:
    from semnav import _core

    points, truth, up, camera = scene_points(frames, step)
    floor = _core.fit_floor(points, up, camera)
    assert floor is not None, "no floor found"
    normal, d = floor
    tilt = np.degrees(np.arccos(np.clip(np.dot(normal, [0, 0, 1.0]), -1, 1)))
    nav = _core.NavigationMap(normal, d)
    nav.integrate(points)
    voxels = nav.voxels()
    names = np.array(_core.NAV_CLASSES)[voxels["cls"]]
    # Ground truth per voxel: the class most of its points have.
    size = 0.05

    def keys(p: np.ndarray) -> np.ndarray:
        f = nav.to_floor(np.ascontiguousarray(p))
        return np.column_stack(
            [np.floor(f[:, :2] / size).astype(int), np.floor(f[:, 2] / size + 0.5).astype(int)]
        )

    codes = {c: i for i, c in enumerate(NAV_GT)}
    key_p, key_v = keys(points), keys(voxels["xyz"])
    flat_p = np.ravel_multi_index((key_p - key_p.min(0)).T, key_p.max(0) - key_p.min(0) + 1)
    counts = np.zeros((flat_p.max() + 1, len(NAV_GT)), np.int32)
    np.add.at(counts, (flat_p, np.array([codes[c] for c in truth])), 1)
    inside = np.all((key_v >= key_p.min(0)) & (key_v <= key_p.max(0)), axis=1)
    flat_v = np.ravel_multi_index(
        (np.clip(key_v, key_p.min(0), key_p.max(0)) - key_p.min(0)).T,
        key_p.max(0) - key_p.min(0) + 1,
    )
    gt = np.where(
        inside & (counts[flat_v].sum(1) > 0), np.array(NAV_GT)[counts[flat_v].argmax(1)], ""
    )
    per_class = {}
    for c in NAV_GT:
        mask = gt == c
        per_class[c] = (
            float((names[mask] == c).mean()) if mask.any() else float("nan"),
            int(mask.sum()),
        )
    objects = nav.objects()
    found = {}
    for kind, centre in OBJECTS.items():
        candidates = [o for o in objects if o["kind"] == kind]
        errors = [np.linalg.norm(np.array(o["centroid"]) - centre) for o in candidates]
        found[kind] = min(errors) if errors else None
    drops = [o for o in objects if o["kind"] == "steps down"]
    edge = None
    if drops:  # the drop-off's near edge: the lowest x of its footprint, true edge at x = 4.0
        o = max(drops, key=lambda o: o["cells"])
        edge = (
            o["centroid"][0] - o["extent"][0] / 2
            if abs(o["axis"][0]) > 0.7
            else o["centroid"][0] - o["extent"][1] / 2
        )
    return {
        "frames": frames,
        "points": len(points),
        "floor_tilt_deg": float(tilt),
        "floor_height_error": float(abs(d)),
        "per_class": per_class,
        "objects": found,
        "drop_edge_x": edge,
        "all_objects": objects,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=80)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "navigation_room.md"
    )
    args = parser.parse_args()
    r = evaluate(args.frames)
    lines = [
        "# Navigation classes and objects on a rendered room",
        "",
        f"{datetime.date.today().isoformat()}, {r['frames']} rendered 640x480 depth frames with "
        f"the true poses, every 4th pixel ({r['points']} points), 5 cm voxels. Command: "
        "`.venv/bin/python benchmarks/navigation_room.py`",
        "",
        f"Floor: normal {r['floor_tilt_deg']:.2f}° from the true one, height error "
        f"{100 * r['floor_height_error']:.1f} cm (the fit knew only the first camera's up axis, "
        "22° off vertical).",
        "",
        "| class | voxels (truth) | right |",
        "|---|---|---|",
        *[f"| {c} | {n} | {a:.1%} |" for c, (a, n) in r["per_class"].items()],
        "",
        "| object | centroid error cm |",
        "|---|---|",
        *[
            f"| {k} | {'not found' if e is None else f'{100 * e:.1f}'} |"
            for k, e in r["objects"].items()
        ],
        "| steps down (near edge, true x = 4.00 m) | "
        + ("not found" if r["drop_edge_x"] is None else f"edge at x = {r['drop_edge_x']:.2f} m")
        + " |",
        "",
        "Every object the map reported: "
        + "; ".join(
            f"{o['kind']} at ({o['centroid'][0]:.2f}, {o['centroid'][1]:.2f}, {o['centroid'][2]:.2f})"
            for o in r["all_objects"]
        ),
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
