"""How much to believe depth: the camera's `depth_noise` (sigma_z / z^2) weighs the depth
residual of pose optimisation and bundle adjustment; 0 keeps ORB-SLAM's virtual right-image
residual, whitened like a keypoint (about 1 px of disparity, ten times a Kinect's). 7-Scenes
redkitchen (1000 frames, threaded, `7scenes` preset with the folder's depth units, segmentation
and guidance off), ATE against the dataset's ground truth and the SfM colour reference. The
rendered head turns are in benchmarks/head_turns.py. Writes benchmarks/results/depth_noise.md.

    .venv/bin/python benchmarks/depth_noise.py [--values 0,0.0014,0.0025,0.005] [--rounds 1]
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from slam import CALIBRATED, DATA, ROOT, camera_file  # noqa: E402

from semnav.eval import evaluate_trajectory  # noqa: E402


def run(folder: Path, noise: float, work: Path) -> dict:
    camera = camera_file(folder, CALIBRATED, work)
    camera.write_text(camera.read_text() + f"depth_noise: {noise}\n")
    config = work / "config.yaml"
    config.write_text("semantics: {segment: false}\nguidance: {enabled: false}\n")
    out = work / "out"
    command = [sys.executable, "-m", "semnav.cli", "run", str(folder), "--out", str(out),
               "--camera", str(camera), "--config", str(config), "--overwrite"]  # fmt: skip
    subprocess.run(command, check=True, capture_output=True, timeout=600)
    report = json.loads((out / "report.json").read_text())
    sfm = evaluate_trajectory(folder / "groundtruth_sfm.txt", out / "trajectory.txt")
    return {
        "noise": noise,
        "tracked": report["tracked"],
        "gt": 100 * report["evaluation"]["ate_rmse"],
        "sfm": 100 * sfm.ate_rmse,
        "track_ms": report["timings"]["track_total"]["median_ms"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--values", default="0,0.0014,0.0025,0.005")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "depth_noise.md"
    )
    args = parser.parse_args()
    folder = DATA / "7scenes-redkitchen"
    if not folder.is_dir():
        sys.exit(f"{folder} absent")
    rows = []
    for _ in range(args.rounds):
        for value in [float(v) for v in args.values.split(",")]:
            with tempfile.TemporaryDirectory() as tmp:
                r = run(folder, value, Path(tmp))
            rows.append(
                f"| {value:g} | {value * 0.08 * 525.505:.3f} | {r['tracked']} | {r['gt']:.2f} "
                f"| {r['sfm']:.3f} | {r['track_ms']:.1f} |"
            )
            print(rows[-1], flush=True)
    lines = [
        "# Depth weighting on real Kinect depth (redkitchen)",
        "",
        f"{datetime.date.today().isoformat()}, threaded runs, one each. Command: "
        "`.venv/bin/python benchmarks/depth_noise.py`",
        "",
        "| depth_noise (1/m) | disparity sigma px (0: ORB-SLAM's residual) | tracked "
        "| ATE vs dataset gt cm | ATE vs SfM cm | tracking ms median |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
