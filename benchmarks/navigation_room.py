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
FOOTPRINTS = {  # kind: the true footprint (x0, x1, y0, y1), for "what is around me?"
    "obstacle": (1.5, 1.9, 0.6, 1.0),
    "table-height surface": (2.5, 3.3, 0.7, 1.5),
    "seat": (1.0, 1.8, -1.5, -1.1),
    "low ceiling": (3.0, 3.4, -0.6, 0.2),
    "doorway": (2.0, 2.9, -2.1, -2.0),
    "steps down": (4.0, 7.0, -2.0, 2.0),
}
STANDING = (  # where the wearer stands and asks: (x, y), heading (degrees from +x, left +)
    ((0.0, 0.0), 0.0),
    ((2.2, -0.4), 90.0),
    ((3.6, 0.2), 180.0),
    ((1.2, 0.2), -45.0),
)

RISE, TREAD = 0.17, 0.28  # a common stair (17 cm risers, 28 cm treads)


def flight(x0: float, y0: float, y1: float, steps: int, sign: int, landing: float) -> list[Box]:
    """Steps along +x from x0 (between y0 and y1), rising (sign +1) or falling (-1) by RISE;
    the last one is a landing `landing` metres deep."""
    boxes = []
    for i in range(steps):
        lo_x, hi_x = x0 + i * TREAD, x0 + (i + 1) * TREAD + (landing if i == steps - 1 else 0)
        top = sign * (i + 1) * RISE
        nav = "obstacle" if sign > 0 else "drop-off"
        boxes.append(Box((lo_x, y0, min(top, 0.0) - 0.1), (hi_x, y1, top), nav))
    return boxes


# A stairwell: a floor with a flight of four steps up (left) and one of four down (right),
# both along +x from x = 3.2, walled at the sides; the camera walks up to 0.2 m before them.
STAIRS_X = 3.2
STAIRWELL = [
    Box((-1.0, -2.0, -0.1), (STAIRS_X, 2.0, 0.0), "floor"),
    Box((STAIRS_X, -0.2, -0.1), (7.0, 0.2, 0.0), "floor"),  # between the flights
    *flight(STAIRS_X, 0.2, 1.4, 4, +1, 1.5),
    *flight(STAIRS_X, -1.4, -0.2, 4, -1, 1.5),
    Box((-1.0, 1.4, 0.0), (7.0, 1.5, 2.6), "wall"),
    Box((-1.0, -1.5, -0.8), (7.0, -1.4, 2.6), "wall"),
]
STAIRS = {  # kind: (centre of its treads (x, y), risers)
    "stairs up": ((STAIRS_X + 1.5 * TREAD, 0.8), 4),  # three treads; the landing is not a step
    "stairs down": ((STAIRS_X + 1.5 * TREAD, -0.8), 4),
}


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


def scans(frames: int, step: int = 4, boxes: list[Box] | None = None):
    """(camera position, world points, their true classes) of every frame, every `step`th
    pixel, for the room or `boxes`."""
    boxes = SCENE if boxes is None else boxes
    out = []
    for i in range(frames):
        R, t = camera_pose(i, frames)
        depth, which = render(R, t, step, boxes)
        u, v = np.meshgrid(np.arange(0, WIDTH, step) + 0.5, np.arange(0, HEIGHT, step) + 0.5)
        ok = np.isfinite(depth) & (which >= 0) & (depth < 6.0)
        p_c = np.stack(
            [(u - WIDTH / 2) / FOCAL * depth, (v - HEIGHT / 2) / FOCAL * depth, depth], -1
        )
        out.append((t, p_c[ok] @ R.T + t, np.array([boxes[k].nav for k in which[ok]])))
    return out


def scene_points(frames: int, step: int = 4, boxes: list[Box] | None = None):
    """World points of every frame (every `step`th pixel), their true classes, and the first
    camera's up axis and position (the only prior the floor fit gets)."""
    frames_seen = scans(frames, step, boxes)
    R0, t0 = camera_pose(0, frames)
    points = np.concatenate([p for _, p, _ in frames_seen])
    classes = np.concatenate([c for _, _, c in frames_seen])
    return points, classes, -R0[:, 1], t0


def octree_accuracy(frames: int, step: int, nav) -> dict:
    """The dense octree built from the scans (free space ray-cast from each camera, each
    occupied voxel voting for its points' navigation class), scored on its own: each occupied
    voxel's class against the class most of the true points in it have, and how many voxels
    that hold true points are occupied (per class)."""
    from semnav import _core

    # The room's faces lie on multiples of 5 cm, where a point's voxel depends on its last bit
    # and rays to one side clear the other: the tree is built 1-2 cm off that grid (real
    # surfaces are not aligned with it). Without the offset, 77 % of wall points were occupied.
    offset = np.array([0.0123, 0.0171, 0.0137])
    frames_seen = [(o + offset, p + offset, c) for o, p, c in scans(frames, step)]
    tree = _core.SemanticOctree(0.05, 6.0)
    for origin, points, _ in frames_seen:
        points = np.ascontiguousarray(points)
        tree.insert(list(origin), points, nav.classify_points(points - offset))
    points = np.concatenate([p for _, p, _ in frames_seen])
    truth = np.concatenate([c for _, _, c in frames_seen])
    keys = np.floor(points / 0.05).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    codes = np.array([NAV_GT.index(c) for c in truth])
    counts = np.zeros((len(first), len(NAV_GT)), np.int32)
    np.add.at(counts, (inverse, codes), 1)
    voxel_truth = counts.argmax(1)
    names = list(_core.NAV_CLASSES)
    per_class: dict[str, list[int]] = {c: [0, 0, 0] for c in NAV_GT}  # voxels, occupied, right
    for k, index in enumerate(first):
        centre = points[index]
        name = NAV_GT[voxel_truth[k]]
        per_class[name][0] += 1
        if not tree.occupied_at(list(centre)):
            continue
        label = tree.label_at(list(centre))
        per_class[name][1] += 1
        per_class[name][2] += int(label < len(names) and names[label] == name)
    stats = tree.stats()
    return {
        "voxels_with_points": len(first),
        "occupied": sum(o for _, o, _ in per_class.values()),
        "occupied_leaves": stats["occupied_leaves"],
        "memory_mb": stats["memory_bytes"] / 1e6,
        "per_class": {
            c: (n, o / n if n else float("nan"), r / o if o else float("nan"))
            for c, (n, o, r) in per_class.items()
        },
    }


def evaluate_stairs(frames: int = 40, step: int = 4) -> dict:
    """The stairwell: which stairs were found, their risers and centre errors, and any object
    that is not stairs (a flight must not read as a step, a seat and a table)."""
    from semnav import _core

    points, _, up, camera = scene_points(frames, step, STAIRWELL)
    floor = _core.fit_floor(points, up, camera)
    assert floor is not None, "no floor found in the stairwell"
    nav = _core.NavigationMap(*floor)
    nav.integrate(points)
    objects = nav.objects()
    found = {}
    for kind, (centre, risers) in STAIRS.items():
        candidates = [o for o in objects if o["kind"] == kind]
        if not candidates:
            found[kind] = None
            continue
        o = min(candidates, key=lambda o: np.linalg.norm(np.array(o["centroid"][:2]) - centre))
        error = float(np.linalg.norm(np.array(o["centroid"][:2]) - centre))
        found[kind] = {"error": error, "steps": o["steps"], "expected_steps": risers}
    others = [o["kind"] for o in objects if not o["kind"].startswith("stairs")]
    return {"stairs": found, "other_objects": others, "all_objects": objects}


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
        "octree": octree_accuracy(frames, step, nav),
        "around": asked_around(objects, {"normal": list(map(float, normal)), "d": float(d)}),
    }


def standing_pose(xy: tuple[float, float], heading_deg: float) -> np.ndarray:
    """A level chest camera 1.3 m up at `xy`, looking along `heading_deg` (world z up)."""
    h = np.radians(heading_deg)
    z_c = np.array([np.cos(h), np.sin(h), 0.0])
    y_c = np.array([0.0, 0.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([np.cross(y_c, z_c), y_c, z_c])
    T[:3, 3] = [xy[0], xy[1], 1.3]
    return T


def asked_around(nav_objects: list[dict], floor: dict) -> list[dict]:
    """`semnav ask RUN "what is around me?"` on the map's objects from each standing place,
    against the same question answered from the true footprints."""
    import tempfile

    from semnav.guidance import ask
    from semnav.guidance.ask import AROUND_M
    from semnav.navigation import write_objects
    from semnav.outputs import tum_line
    from semnav.wearer import WearerFrame, clock_hour

    rows = []
    for xy, heading in STANDING:
        T = standing_pose(xy, heading)
        with tempfile.TemporaryDirectory() as folder:
            write_objects(Path(folder), {"floor": floor, "objects": nav_objects})
            (Path(folder) / "trajectory.txt").write_text(tum_line(0.0, T) + "\n")
            answer = ask(folder, "what is around me?")
        wearer = WearerFrame.from_pose(T, np.array([0.0, 0.0, 1.0]))
        truth = {}
        for kind, (x0, x1, y0, y1) in FOOTPRINTS.items():
            o = {"centroid": [(x0 + x1) / 2, (y0 + y1) / 2, 0.0], "axis": [1.0, 0.0, 0.0]}
            bearing, distance = wearer.locate_object(o | {"extent": [x1 - x0, y1 - y0, 0.0]})
            truth[kind] = (distance, clock_hour(bearing))
        said = []
        for o in answer.objects:
            true = truth.get(o["class"])
            said.append(
                {
                    "kind": o["class"],
                    "distance_error": None if true is None else o["distance"] - true[0],
                    "hour_right": None if true is None else clock_hour(o["bearing_deg"]) == true[1],
                }
            )
        near = sorted((d, k) for k, (d, _) in truth.items() if d <= AROUND_M)
        rows.append(
            {
                "where": f"({xy[0]:.1f}, {xy[1]:.1f}) facing {heading:+.0f}°",
                "answer": answer.text,
                "said": said,
                "true_near": [k for _, k in near],
            }
        )
    return rows


def _listing(objects: list[dict]) -> str:
    return "; ".join(
        f"{o['kind']} at ({o['centroid'][0]:.2f}, {o['centroid'][1]:.2f}, {o['centroid'][2]:.2f})"
        for o in objects
    )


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
    stairs = evaluate_stairs(args.frames // 2)
    tree = r["octree"]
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
        "Every object the map reported: " + _listing(r["all_objects"]),
        "",
        "## The dense octree (OctoMap, 5 cm, free space ray-cast), scored on its own",
        "",
        f"{tree['occupied']} of the {tree['voxels_with_points']} voxels that hold true surface "
        f"points are occupied ({tree['occupied'] / tree['voxels_with_points']:.1%}); the tree "
        f"has {tree['occupied_leaves']} occupied leaves, {tree['memory_mb']:.1f} MB.",
        "",
        "| class (truth) | voxels with its points | occupied | occupied and labelled right |",
        "|---|---|---|---|",
        *[f"| {c} | {n} | {o:.1%} | {a:.1%} |" for c, (n, o, a) in tree["per_class"].items()],
        "",
        '## Asking the map: "what is around me?"',
        "",
        "`semnav ask` on this map's objects from four places in the room (a chest camera 1.3 m "
        "up), against the same question answered from the true footprints. It names the nearest "
        "object of each kind within 5 m, at most four kinds. Distance: to the footprint's "
        "nearest point.",
        "",
        "| standing at | answer | distance error cm (each) | clock hour right | the true nearest four kinds said |",
        "|---|---|---|---|---|",
        *[
            f"| {a['where']} | {a['answer']} | "
            + ", ".join(
                "-" if x["distance_error"] is None else f"{100 * x['distance_error']:+.0f}"
                for x in a["said"]
            )
            + f" | {sum(bool(x['hour_right']) for x in a['said'])} of {len(a['said'])} | "
            + f"{len(set(a['true_near'][:4]) & {x['kind'] for x in a['said']})} of "
            + f"{min(4, len(a['true_near']))} |"
            for a in r["around"]
        ],
        "",
        f"## Stairs: a rendered stairwell ({args.frames // 2} frames)",
        "",
        f"Four steps up and four down (rise {RISE * 100:.0f} cm, tread {TREAD * 100:.0f} cm), "
        "side by side along the walk.",
        "",
        "| staircase | found | risers (true) | centre error cm |",
        "|---|---|---|---|",
        *[
            f"| {k} | no | - | - |"
            if f is None
            else f"| {k} | yes | {f['steps']} ({f['expected_steps']}) | {100 * f['error']:.1f} |"
            for k, f in stairs["stairs"].items()
        ],
        "",
        "Other objects there: " + (", ".join(stairs["other_objects"]) or "none"),
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
