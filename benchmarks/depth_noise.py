"""How much to believe depth: the camera's `depth_noise` (sigma_z / z^2) weighs the depth
residual of pose optimisation and bundle adjustment (0 keeps ORB-SLAM's virtual right-image
residual, whitened like a keypoint: about 1 px of disparity, ten times a Kinect's; the default
is 0.0025 with a spread of 3), and
`depth_spread_noise` adds the keypoint's 5x5 depth range to sigma_z (near depth edges a reading
may come from either side). Scored on 7-Scenes redkitchen (Kinect depth resampled onto the
colour camera) as four sequences: all 1000 frames, every 2nd frame from frame 0 and from frame
1, every 3rd; deterministic runs (one result per setting, no thread timing in it), `7scenes`
preset with the folder's depth units, segmentation and guidance off. ATE against the SfM colour
reference and the dataset's ground truth. The rendered head turns are in
benchmarks/head_turns.py. Writes benchmarks/results/depth_noise.md.

    .venv/bin/python benchmarks/depth_noise.py [--settings 0:0,0.0025:3,0.0025:2] [--threaded-only]
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from slam import CALIBRATED, DATA, ROOT, camera_file, cpu_model, load_note  # noqa: E402

from semnav.eval import evaluate_trajectory  # noqa: E402

SUBSEQUENCES = (("all", 1, 0), ("every 2nd", 2, 0), ("every 2nd from 1", 2, 1), ("every 3rd", 3, 0))
LISTS = ("associations.txt", "rgb.txt", "depth.txt")


def subsequence(folder: Path, stride: int, offset: int, out: Path) -> Path:
    """Every `stride`-th frame of `folder` from `offset`, as a TUM folder of links."""
    out.mkdir(parents=True)
    for name in ("rgb", "depth"):
        (out / name).symlink_to(folder / name)
    for name in ("camera.yaml", "groundtruth.txt", "groundtruth_sfm.txt"):
        (out / name).write_bytes((folder / name).read_bytes())
    for name in LISTS:
        lines = (folder / name).read_text().splitlines()
        comments = [line for line in lines if line.startswith("#")]
        frames = [line for line in lines if line.strip() and not line.startswith("#")]
        (out / name).write_text("\n".join(comments + frames[offset::stride]) + "\n")
    return out


def run(
    folder: Path,
    camera: Path,
    work: Path,
    camera_extra: str = "",
    config_extra: str = "",
    threaded: bool = False,
) -> dict:
    """One `semnav run` of `folder` (segmentation and guidance off) with `camera` plus
    `camera_extra` YAML lines and `config_extra` config lines; ATE against both references."""
    camera_yaml = work / "camera_run.yaml"
    camera_yaml.write_text(camera.read_text() + camera_extra)
    config = work / "config.yaml"
    config.write_text(
        ("" if threaded else "deterministic: true\n")
        + "semantics: {segment: false}\nguidance: {enabled: false}\n"
        + config_extra
    )
    out = work / "out"
    command = [sys.executable, "-m", "semnav.cli", "run", str(folder), "--out", str(out),
               "--camera", str(camera_yaml), "--config", str(config), "--overwrite"]  # fmt: skip
    subprocess.run(command, check=True, capture_output=True, timeout=900)
    report = json.loads((out / "report.json").read_text())
    sfm = (
        evaluate_trajectory(folder / "groundtruth_sfm.txt", out / "trajectory.txt")
        if (folder / "groundtruth_sfm.txt").is_file()
        else None
    )
    timings = report["timings"]
    return {
        "tracked": report["tracked"],
        "frames": report["frames"],
        "keyframes": report["keyframes"],
        "gt": 100 * report["evaluation"]["ate_rmse"],
        "gt_max": 100 * report["evaluation"]["ate_max"],
        "sfm": 100 * sfm.ate_rmse if sfm else None,
        "track_ms": timings["track_total"]["median_ms"],
        "track_p95_ms": timings["track_total"]["p95_ms"],
        "orb_ms": timings["orb"]["median_ms"],
        "out": out,
    }


def noise_lines(noise: float, spread: float) -> str:
    return f"depth_noise: {noise}\ndepth_spread_noise: {spread}\n"


def run_setting(
    sequence: Path, folder: Path, setting: str, work: Path, threaded: bool = False
) -> tuple[float, float, dict]:
    """`run` of `sequence` (frames of redkitchen `folder`) with "noise:spread" `setting`."""
    noise, spread = (float(v) for v in setting.split(":"))
    work.mkdir()
    camera = camera_file(folder, CALIBRATED, work)
    return noise, spread, run(sequence, camera, work, noise_lines(noise, spread), threaded)


def threaded_rounds(folder: Path, settings: list[str], rounds: int, out: Path) -> None:
    """All frames threaded (as semnav runs), the settings alternated round by round so that a
    change in the machine's load hits each alike; writes its own table to `out`."""
    start = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(rounds):
            for setting in settings:
                work = Path(tmp) / f"threaded-{setting}-{k}"
                noise, spread, r = run_setting(folder, folder, setting, work, threaded=True)
                rows.append(
                    f"| {noise:g} | {spread:g} | {k + 1} | {r['tracked']}/{r['frames']} "
                    f"| {r['keyframes']} | {r['sfm']:.3f} | {r['gt']:.2f} | {r['track_ms']:.1f} |"
                )
                print(rows[-1], flush=True)
    lines = [
        "# Depth weighting, threaded runs of all 1000 redkitchen frames",
        "",
        f"{datetime.date.today().isoformat()}, {cpu_model()}, {time.perf_counter() - start:.0f} s; "
        "frames fed as fast as they decode, settings alternated round by round."
        + load_note()
        + " Command: `.venv/bin/python benchmarks/depth_noise.py --threaded-only`",
        "",
        "| depth_noise | depth_spread_noise | round | tracked | keyframes | ATE vs SfM cm "
        "| ATE vs gt cm | tracking ms median |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
    ]
    out.write_text("\n".join(lines))
    print("\n".join(lines))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--settings", default="0:0,0.0025:3,0.0025:2")
    parser.add_argument(
        "--sparse-rounds", type=int, default=3, help="threaded runs of every 10th frame each"
    )
    parser.add_argument(
        "--threaded-only",
        action="store_true",
        help="only threaded runs of all frames (--rounds each), to depth_noise_threaded.md",
    )
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    folder = DATA / "7scenes-redkitchen"
    if not folder.is_dir():
        sys.exit(f"{folder} absent")
    results_dir = ROOT / "benchmarks" / "results"
    if args.threaded_only:
        out = args.out or results_dir / "depth_noise_threaded.md"
        threaded_rounds(folder, args.settings.split(","), args.rounds, out)
        return
    args.out = args.out or results_dir / "depth_noise.md"
    start = time.perf_counter()
    rows, sparse = [], []
    with tempfile.TemporaryDirectory() as tmp:
        sequences = [
            (name, folder if stride == 1 else subsequence(folder, stride, offset, Path(tmp) / name))
            for name, stride, offset in SUBSEQUENCES
        ]
        for setting in args.settings.split(","):
            noise, spread = (float(v) for v in setting.split(":"))
            results = [
                run_setting(sequence, folder, setting, Path(tmp) / f"run-{setting}-{k}")[2]
                for k, (_, sequence) in enumerate(sequences)
            ]
            sfm = [r["sfm"] for r in results]
            gt = [r["gt"] for r in results]
            rows.append(
                f"| {noise:g} | {spread:g} | {noise * 0.08 * 525.505:.3f} | "
                + " | ".join(f"{v:.3f}" for v in sfm)
                + f" | **{sum(sfm) / len(sfm):.3f}** | {sum(gt) / len(gt):.2f} "
                f"| {sum(r['keyframes'] for r in results)} "
                f"| {'all' if all(r['tracked'] == r['frames'] for r in results) else 'no'} "
                f"| {results[0]['track_ms']:.1f} |"
            )
            print(rows[-1], flush=True)
        # Sparse frames (3 Hz), threaded as a wearer's run is: the case that failed on a loaded
        # machine (benchmarks/atlas.py's every10, README) before frames waited for the mapper.
        sparse_folder = subsequence(folder, 10, 0, Path(tmp) / "every 10th")
        for setting in args.settings.split(","):
            for k in range(args.sparse_rounds):
                work = Path(tmp) / f"sparse-{setting}-{k}"
                noise, spread, r = run_setting(sparse_folder, folder, setting, work, threaded=True)
                sparse.append(
                    f"| {noise:g} | {spread:g} | {k + 1} | {r['tracked']}/{r['frames']} "
                    f"| {r['sfm']:.2f} | {r['gt']:.2f} |"
                )
                print(sparse[-1], flush=True)
    names = " | ".join(f"SfM cm, {name}" for name, _, _ in SUBSEQUENCES)
    lines = [
        "# Depth weighting on real Kinect depth (redkitchen)",
        "",
        f"{datetime.date.today().isoformat()}, {cpu_model()}, {time.perf_counter() - start:.0f} s; "
        "deterministic runs (one result per setting and sequence, free of thread timing)."
        + load_note()
        + " Command: `.venv/bin/python benchmarks/depth_noise.py`",
        "",
        f"| depth_noise (1/m) | depth_spread_noise | disparity sigma px on flat depth (0: ORB-SLAM's "
        f"residual) | {names} | mean SfM cm | mean gt cm | keyframes (4 runs) | every frame "
        "tracked | tracking ms median, all frames |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "Mean over the four sequences; the spread between settings within a few hundredths of a "
        "centimetre is the chaos of one deterministic run (a different frame subset moves a "
        "result by 0.1 cm), not a difference.",
        "",
        "Every 10th frame (3 Hz, 100 frames), threaded runs:",
        "",
        "| depth_noise | depth_spread_noise | run | tracked | ATE vs SfM cm | ATE vs gt cm |",
        "|---|---|---|---|---|---|",
        *sparse,
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
