"""Save, reload, localise: redkitchen is mapped (threaded, as `semnav run` does), the map saved,
then reloaded in localisation-only mode and every 2nd frame of the same sequence tracked
against it. Reports frames localised, the pose difference to the mapping run, map size and
save / load times; a run of the sample too. Then, as `semnav run --map-out` and
`--map-in --localize` do it, the navigation map of a localised walk (built from frames' depth,
since that mode makes no keyframes) against the mapping run's. Writes
benchmarks/results/map_reuse.md.

    .venv/bin/python benchmarks/map_reuse.py
"""

from __future__ import annotations

import datetime
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from slam import camera_file, cpu_model, load_note  # noqa: E402

from semnav.config import SystemConfig, resolve_camera  # noqa: E402
from semnav.navigation import map_depth_path  # noqa: E402
from semnav.outputs import read_ply  # noqa: E402
from semnav.pipeline import run_sequence  # noqa: E402
from semnav.sources import open_source  # noqa: E402
from semnav.system import System  # noqa: E402

SEQUENCES = [
    ("7scenes-redkitchen", ROOT.parent / "shared" / "data" / "7scenes-redkitchen", "7scenes"),
    ("sample (redkitchen 0-149)", ROOT / "data" / "sample", None),
]


def measure(folder: Path, preset: str | None, work: Path) -> dict:
    camera = resolve_camera(camera_file(folder, preset, work) if preset else folder / "camera.yaml")
    source = open_source(folder, camera)
    config = SystemConfig()
    config.semantics.segment = False
    mapper = System(camera, config)
    for frame in source.frames():
        mapper.track(frame)
    saved = mapper.save_map(work / "map.bin")
    stamps, poses = mapper.trajectory()
    original = dict(zip(np.round(stamps, 6), poses, strict=True))

    config.localization_only = True
    localiser = System(camera, config)
    loaded = localiser.load_map(work / "map.bin")
    tried = localised = 0
    errors, times = [], []
    relocated: dict[float, np.ndarray] = {}
    for i in range(0, len(source), 2):
        frame = source.read(i)
        tried += 1
        start = time.perf_counter()
        result = localiser.track(frame)
        times.append(1000 * (time.perf_counter() - start))
        if result.state != "ok":
            continue
        localised += 1
        reference = original.get(round(frame.timestamp, 6))
        if reference is not None:
            errors.append(float(np.linalg.norm(result.T_w_c[:3, 3] - reference[:3, 3])))
            relocated[round(frame.timestamp, 6)] = result.T_w_c
    stats = localiser.stats()
    against_sfm = _against_reference(folder / "groundtruth_sfm.txt", original, relocated, errors)
    return {
        **against_sfm,
        "frames": tried,
        "localised": localised,
        "error_median_cm": 100 * float(np.median(errors)),
        "error_max_cm": 100 * float(np.max(errors)),
        "keyframes": saved["keyframes"],
        "points": saved["points"],
        "mb": saved["bytes"] / 1e6,
        "save_ms": saved["save_ms"],
        "load_ms": loaded["load_ms"],
        "keyframes_after": stats["keyframes"],
        "track_ms": float(np.median(times)),
    }


NAVIGATION_CLASSES = ("floor", "wall", "obstacle")
NEAR_M = 0.1  # two voxels: the two maps' floors, and so their voxel grids, differ a little


LOCALISED_WALKS = (  # (name, frames of the walk or None for all, the map's depth file kept)
    ("the whole walk, the map's depth loaded", None, True),
    ("the whole walk, its own frames only", None, False),
    ("its first 100 frames, the map's depth loaded", 100, True),
    ("its first 100 frames, its own frames only", 100, False),
)


def navigation_in_localised_run(folder: Path, preset: str | None, work: Path) -> list[dict]:
    """The mapping run's navigation map against those of walks localised in its saved map,
    through the pipeline: with the depth clouds saved beside the map, and without them (a map
    saved before they were, or the file lost: the walk's own frames' clouds only)."""
    from scipy.spatial import cKDTree

    camera = resolve_camera(camera_file(folder, preset, work) if preset else folder / "camera.yaml")
    config = SystemConfig()
    config.semantics.segment = False
    config.guidance.enabled = False
    saved = work / "walk.map"
    depth = map_depth_path(saved)

    def navigation(name: str, **extra: Any) -> tuple[dict, dict] | str:
        out = run_sequence(
            open_source(folder, camera), work / name, config, evaluate=False, **extra
        )
        nav = out.summary["navigation"]
        if not nav["enabled"]:
            return f"{name} run: {nav['reason']}"
        return nav, read_ply(work / name / "navigation_voxels.ply", "nav_class")

    first = navigation("mapped", map_out=saved)
    if isinstance(first, str):
        return [{"walk": "-", "failed": first}]
    mapped, mapped_voxels = first
    class_names = _nav_class_names(work / "mapped" / "navigation_voxels.ply")
    config.localization_only = True
    rows = []
    for k, (walk, frames, with_depth) in enumerate(LOCALISED_WALKS):
        if not with_depth and depth.exists():
            depth.rename(work / "depth.kept")
        if with_depth and not depth.exists():
            (work / "depth.kept").rename(depth)
        result = navigation(f"localised{k}", map_in=saved, max_frames=frames)
        if isinstance(result, str):
            rows.append({"walk": walk, "failed": result})
            continue
        localised, localised_voxels = result
        tilt = np.degrees(
            np.arccos(
                np.clip(np.dot(mapped["floor"]["normal"], localised["floor"]["normal"]), -1, 1)
            )
        )
        agreement = {}
        for cls in NAVIGATION_CLASSES:
            c = class_names.index(cls)
            a = mapped_voxels["xyz"][mapped_voxels["nav_class"] == c]
            b = localised_voxels["xyz"][localised_voxels["nav_class"] == c]
            if not len(a) or not len(b):
                agreement[cls] = (len(a), len(b), 0.0, 0.0)
                continue
            found = cKDTree(b).query(a, distance_upper_bound=NEAR_M)[0] <= NEAR_M
            kept = cKDTree(a).query(b, distance_upper_bound=NEAR_M)[0] <= NEAR_M
            agreement[cls] = (len(a), len(b), float(found.mean()), float(kept.mean()))
        rows.append(
            {
                "walk": walk,
                "keyframes": mapped["keyframes"],
                "clouds": (localised["keyframes"], localised["frames"]),
                "tilt_deg": float(tilt),
                # both floors in the map's frame: their heights at its origin, n.0 + d = d
                "height_cm": 100 * (localised["floor"]["d"] - mapped["floor"]["d"]),
                "agreement": agreement,
                "objects": (len(mapped["objects"]), len(localised["objects"])),
            }
        )
    return rows


def _nav_class_names(path: Path) -> list[str]:
    """The class names a navigation_voxels.ply's comment lists (index = nav_class)."""
    import json

    for line in path.read_bytes().split(b"end_header")[0].decode().splitlines():
        if line.startswith("comment") and "index into" in line:
            return json.loads(line.split("index into", 1)[1])
    raise ValueError(f"{path}: no class names in the header")


def _against_reference(
    path: Path, original: dict, relocated: dict, differences: list[float]
) -> dict:
    """Which run is right where they differ: both trajectories in the mapping run's alignment
    to an independent reference (the SfM colour poses), errors per frame; the frames where the
    two runs differ most, and how far each is from the reference there."""
    if not path.is_file():
        return {}
    from semnav.eval.trajectory import read_trajectory

    reference = read_trajectory(path)
    ref = {
        round(t, 6): p for t, p in zip(reference.timestamps, reference.positions_xyz, strict=True)
    }
    stamps = [t for t in relocated if t in ref and t in original]
    mapped = np.array([original[t][:3, 3] for t in stamps])
    local = np.array([relocated[t][:3, 3] for t in stamps])
    truth = np.array([ref[t] for t in stamps])
    # Umeyama (rotation and translation) of the mapping run onto the reference.
    mu_m, mu_t = mapped.mean(0), truth.mean(0)
    u, _, vt = np.linalg.svd((truth - mu_t).T @ (mapped - mu_m))
    d = np.diag([1, 1, np.sign(np.linalg.det(u @ vt))])
    rotation = u @ d @ vt
    mapped_error = np.linalg.norm((mapped - mu_m) @ rotation.T + mu_t - truth, axis=1)
    local_error = np.linalg.norm((local - mu_m) @ rotation.T + mu_t - truth, axis=1)
    difference = np.linalg.norm(local - mapped, axis=1)
    worst = np.argsort(difference)[::-1][:5]
    return {
        "sfm_ate_mapping_cm": 100 * float(np.sqrt(np.mean(mapped_error**2))),
        "sfm_ate_localised_cm": 100 * float(np.sqrt(np.mean(local_error**2))),
        "sfm_max_mapping_cm": 100 * float(mapped_error.max()),
        "sfm_max_localised_cm": 100 * float(local_error.max()),
        # Frames more than 2 cm apart: the mapping run's pose is the one nearer the reference.
        "apart": int((difference > 0.02).sum()),
        "apart_mapping_nearer": int(((difference > 0.02) & (mapped_error < local_error)).sum()),
        "worst": [
            (
                float(stamps[k]),
                100 * float(difference[k]),
                100 * float(mapped_error[k]),
                100 * float(local_error[k]),
            )
            for k in worst
        ],
    }


def main() -> None:
    rows = []
    start = time.perf_counter()
    for name, folder, preset in SEQUENCES:
        if not folder.is_dir():
            print(f"skipped {name}: {folder} absent")
            continue
        with tempfile.TemporaryDirectory() as work:
            r = measure(folder, preset, Path(work))
        print(name, r, flush=True)
        rows.append((name, r))
    lines = [
        "# Save, reload, localise (benchmarks/map_reuse.py)",
        "",
        f"{datetime.date.today()}, {cpu_model()}, Python {platform.python_version()}, "
        f"{time.perf_counter() - start:.0f} s. The map of a threaded run (segmentation off) is "
        "saved, reloaded with `localization_only`, and every 2nd frame of the same sequence is "
        "tracked against it. Pose difference: position of each localised frame against the "
        "same frame in the mapping run (same map coordinates, no alignment)." + load_note(),
        "",
        "| sequence | frames tried | localised | pose difference median / max cm | keyframes / points | file MB | save ms | load ms | keyframes after | track ms median |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in rows:
        lines.append(
            f"| {name} | {r['frames']} | {r['localised']} ({100 * r['localised'] / r['frames']:.1f} %) "
            f"| {r['error_median_cm']:.2f} / {r['error_max_cm']:.2f} | {r['keyframes']} / {r['points']} "
            f"| {r['mb']:.1f} | {r['save_ms']:.0f} | {r['load_ms']:.0f} | {r['keyframes_after']} "
            f"| {r['track_ms']:.1f} |"
        )
    checked = [(name, r) for name, r in rows if "worst" in r]
    if checked:
        lines += [
            "",
            "Which run is right where the two differ: both trajectories are put in the mapping "
            "run's alignment (Umeyama, rotation and translation) to the SfM colour reference "
            "(`groundtruth_sfm.txt`, independent of both), and each frame's distance to it is "
            "measured. The bar's reference (the mapping run's own pose of a frame) is itself a "
            "tracked estimate, made once against a map that was still being built.",
            "",
            "| sequence | ATE vs SfM, mapping run / localised cm | largest error vs SfM, mapping "
            "run / localised cm | frames > 2 cm apart (mapping run nearer SfM) |",
            "|---|---|---|---|",
        ]
        for name, r in checked:
            lines.append(
                f"| {name} | {r['sfm_ate_mapping_cm']:.2f} / {r['sfm_ate_localised_cm']:.2f} "
                f"| {r['sfm_max_mapping_cm']:.2f} / {r['sfm_max_localised_cm']:.2f} "
                f"| {r['apart']} ({r['apart_mapping_nearer']}) |"
            )
        lines += [
            "",
            "The five frames where the runs differ most (redkitchen):",
            "",
            "| timestamp | apart cm | mapping run vs SfM cm | localised vs SfM cm |",
            "|---|---|---|---|",
            *(
                f"| {t:.3f} | {apart:.2f} | {mapped:.2f} | {local:.2f} |"
                for t, apart, mapped, local in checked[0][1]["worst"]
            ),
        ]
    navigation = []
    for name, folder, preset in SEQUENCES:
        if folder.is_dir():
            with tempfile.TemporaryDirectory() as work:
                walks = navigation_in_localised_run(folder, preset, Path(work))
            print(name, "navigation", walks, flush=True)
            navigation.append((name, walks))
    lines += [
        "",
        "The navigation map of walks localised in the saved map (`semnav run --map-in FILE "
        "--localize`, threaded) against the mapping run's. That mode makes no keyframes: the "
        "depth clouds of the map's keyframes are loaded from the file saved beside it "
        "(MAP.depth.npz), and frames' clouds are kept at their tracked poses where no kept "
        "view is within 0.1 m and 10 degrees; 'its own frames only' is a walk without that "
        "file. Floor: the angle between the two floors and the height between them at the "
        "map's origin. Voxels found: the share of one map's voxels of a class with a voxel of "
        f"that class in the other within {NEAR_M * 100:.0f} cm (mapping run's found in the "
        "localised map / localised map's found in the mapping run's).",
        "",
        "| sequence | localised walk | keyframes (mapping) / clouds (localised: map keyframes, "
        "frames) | floor tilt deg | floor height cm | "
        + " | ".join(f"{c} voxels mapping / localised, found %" for c in NAVIGATION_CLASSES)
        + " | objects mapping / localised |",
        "|---|---|---|---|---|" + "---|" * len(NAVIGATION_CLASSES) + "---|",
    ]
    for name, walks in navigation:
        for r in walks:
            if "failed" in r:
                lines.append(
                    f"| {name} | {r['walk']} | {r['failed']} |"
                    + " |" * (3 + len(NAVIGATION_CLASSES))
                )
                continue
            cells = " | ".join(
                f"{a} / {b}, {100 * found:.0f} / {100 * kept:.0f}"
                for a, b, found, kept in (r["agreement"][c] for c in NAVIGATION_CLASSES)
            )
            lines.append(
                f"| {name} | {r['walk']} | {r['keyframes']} / {r['clouds'][0]}, {r['clouds'][1]} "
                f"| {r['tilt_deg']:.2f} | {r['height_cm']:+.1f} | {cells} "
                f"| {r['objects'][0]} / {r['objects'][1]} |"
            )
    out = ROOT / "benchmarks" / "results" / "map_reuse.md"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
