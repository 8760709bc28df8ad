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

from slam import camera_file, cpu_model  # noqa: E402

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
    stats = localiser.stats()
    return {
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
        "same frame in the mapping run (same map coordinates, no alignment).",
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
    out = ROOT / "benchmarks" / "results" / "map_reuse.md"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
