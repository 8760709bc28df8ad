"""Save, reload, localise: redkitchen is mapped (threaded, as `semnav run` does), the map saved,
then reloaded in localisation-only mode and every 2nd frame of the same sequence tracked
against it. Reports frames localised, the pose difference to the mapping run, map size and
save / load times; a run of the sample too. Writes benchmarks/results/map_reuse.md.

    .venv/bin/python benchmarks/map_reuse.py
"""

from __future__ import annotations

import datetime
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from slam import camera_file, cpu_model, load_note  # noqa: E402

from semnav.config import SystemConfig, resolve_camera  # noqa: E402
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
    out = ROOT / "benchmarks" / "results" / "map_reuse.md"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
