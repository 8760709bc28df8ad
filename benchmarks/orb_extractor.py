"""ORB extractor speed stage by stage beside OpenCV's ORB (Google Benchmark, wall time, and
callgrind instruction counts), and the tracking time and accuracy of the whole system measured
back to back against a baseline build of an earlier commit in the same run.
Writes benchmarks/results/orb_extractor.md.

    .venv/bin/python benchmarks/orb_extractor.py [--baseline-rev 904004e] [--rounds 2]

The baseline is built from `git worktree` of the given revision into a temporary folder (its
C++ core and Python package, ~4 min on 2 cores); `--baseline-rev none` skips it.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
KITCHEN = DATA / "7scenes-redkitchen"
sys.path.insert(0, str(ROOT / "benchmarks"))

from slam import camera_file, cpu_model  # noqa: E402

from semnav.eval import evaluate_trajectory  # noqa: E402

STAGES = [  # (benchmark, callgrind function, what it is)
    ("BM_Pyramid", "semnav::build_pyramid", "pyramid (8 levels, each resized from the one below)"),
    (
        "BM_FastGrid",
        "semnav::FastGridDetector::detect",
        "FAST per cell with the fallback threshold",
    ),
    ("BM_Distribution", "semnav::QuadtreeDistributor::distribute", "quadtree distribution"),
    ("BM_Orientation", "semnav::intensity_centroid_angle", "orientation (intensity centroid)"),
    ("BM_Blur", "semnav::blur_levels", "Gaussian blur of the levels"),
    ("BM_Descriptors", "semnav::compute_orb_descriptors", "rBRIEF descriptors"),
    ("BM_Undistortion", None, "undistortion of the keypoints (TUM fr1 model)"),
]
WHOLE = ("BM_Extract", "semnav::OrbExtractor::extract", "**whole extractor**")
OPENCV = ("BM_OpenCvOrb", "opencv_orb_frame", "OpenCV's ORB (detectAndCompute, same settings)")
CALLGRIND_FRAMES = 20
BASELINE_STAGES = [  # the baseline's extractor (904004e): per-cell FAST, OpenCV's compute
    ("", "cv::FAST", "FAST, one call per 30 px cell and threshold"),
    ("", "cv::Feature2D::compute", "OpenCV's compute: its own pyramid, blur and descriptors"),
    ("", "semnav::OrbExtractor::orientation", "orientation (scalar)"),
    ("", "semnav::distribute_quadtree", "quadtree distribution (a vector per node)"),
    ("", "semnav::OrbExtractor::extract", "**whole extractor**"),
]


def build_dir() -> Path:
    found = sorted(ROOT.glob("build/cp3*/cpp/semnav_bench_orb"))  # not the sanitizer builds
    if not found:
        sys.exit("semnav_bench_orb not built: run `make setup` first")
    return found[0].parent


def micro_benchmarks(bench: Path, folder: Path) -> dict[str, float]:
    """Median over 5 repetitions of each stage's mean time per frame, ms."""
    out = subprocess.run(
        [
            str(bench),
            str(folder),
            "--benchmark_format=json",
            "--benchmark_repetitions=5",
            "--benchmark_report_aggregates_only=true",
            "--benchmark_min_time=0.5",
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    result = {}
    for b in json.loads(out)["benchmarks"]:
        if b.get("aggregate_name") == "median":
            result[b["run_name"]] = b["real_time"]  # the benchmarks report in ms
    return result


def instruction_counts(bench: Path, folder: Path, work: Path) -> dict[str, float]:
    """Inclusive instructions per frame of each stage (callgrind, CALLGRIND_FRAMES frames)."""
    # inside the two extractors only (not the start-up check of the ORB tests)
    return callgrind_counts(
        [str(bench), str(folder), "--profile", str(CALLGRIND_FRAMES)],
        ["OrbExtractor::extract", "opencv_orb_frame"],
        [f for _, f, _ in STAGES + [WHOLE, OPENCV] if f],
        work / "callgrind.out",
    )


def callgrind_counts(
    command: list[str],
    collect_in: list[str],
    functions: list[str],
    out: Path,
    env: dict[str, str] | None = None,
) -> dict[str, float]:
    """Runs `command` under callgrind, collecting only inside the functions `collect_in`,
    and returns the inclusive instructions per frame (CALLGRIND_FRAMES) of `functions`."""
    toggles = [f"--toggle-collect=*{name}*" for name in collect_in]
    subprocess.run(
        ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", *toggles, *command],
        check=True,
        capture_output=True,
        env=env,
    )
    text = subprocess.run(
        ["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    counts: dict[str, float] = {}
    for line in text.splitlines():
        m = re.match(r"\s*([\d,]+)\s+(?:\([^)]*\)\s+)?\*?\s*(\S.*?)\s*(?:\[.*\])?$", line)
        if not m:
            continue
        name = m.group(2).split(":", 1)[-1] if m.group(2).startswith("?") else m.group(2)
        for function in functions:
            if function not in counts and re.search(
                rf"(^|[\s:]){re.escape(function)}\(", name + "("
            ):
                counts[function] = int(m.group(1).replace(",", "")) / CALLGRIND_FRAMES
    return counts


def importing(package: Path | None, code: str) -> str:
    """Python source that runs `code` with `package`'s semnav (None: this checkout's). The
    editable install's import hook would win over PYTHONPATH, so the baseline drops it."""
    return (
        "import sys\n"
        f"package = {str(package) if package else ''!r}\n"
        "if package:\n"
        "    sys.meta_path[:] = [f for f in sys.meta_path if not type(f).__module__.startswith('_editable')]\n"
        "    sys.path.insert(0, package)\n"
        f"{code}\n"
    )


def baseline_instruction_counts(package: Path, folder: Path, work: Path) -> dict[str, float]:
    """The baseline's extractor under the same callgrind, through its Python module (which
    extracts an image file's features to compute its bag of words)."""
    frames = [
        line.split()[1]
        for line in (folder / "rgb.txt").read_text().splitlines()
        if line and line[0] != "#"
    ]
    paths = [str(folder / f) for f in frames[:CALLGRIND_FRAMES]]
    code = (
        "from semnav import _core\n"
        "v = _core.Vocabulary.load(sys.argv[1])\n"
        "for path in sys.argv[2:]:\n"
        "    v.image_bow(path, _core.OrbConfig())\n"
    )
    vocabulary = package / "semnav" / "models" / "orb_vocabulary.bin"
    return callgrind_counts(
        [sys.executable, "-c", importing(package, code), str(vocabulary), *paths],
        ["OrbExtractor::extract"],
        [function for _, function, _ in BASELINE_STAGES],
        work / "callgrind.baseline.out",
        env=dict(os.environ, OPENCV_FOR_THREADS_NUM="1"),  # one thread, as the bench
    )


def build_baseline(rev: str, work: Path) -> Path:
    """Checks out `rev`, builds its Python module and returns a folder to put on PYTHONPATH."""
    tree = work / "baseline-src"
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "-f", "--detach", str(tree), rev],
        check=True,
        capture_output=True,
    )
    try:
        build = work / "baseline-build"
        subprocess.run(
            [
                "cmake",
                "-S",
                str(tree),
                "-B",
                str(build),
                "-DCMAKE_BUILD_TYPE=Release",
                "-DSEMNAV_BUILD_TESTS=OFF",
                "-DSEMNAV_BUILD_PYTHON=ON",
                "-DSEMNAV_BUILD_BENCH=OFF",
                f"-DPython_EXECUTABLE={sys.executable}",
            ],
            check=True,
            capture_output=True,
        )
        subprocess.run(
            ["cmake", "--build", str(build), "-j2", "--target", "_core"],
            check=True,
            capture_output=True,
        )
        package = work / "baseline-package"
        shutil.copytree(tree / "python" / "semnav", package / "semnav")
        shutil.copytree(tree / "configs", package / "semnav" / "configs")
        shutil.copytree(tree / "models", package / "semnav" / "models")
        for so in (build / "python" / "bindings").glob("_core*.so"):
            shutil.copy(so, package / "semnav")
        return package
    finally:
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
            capture_output=True,
        )


def run_system(package: Path | None, config: dict, work: Path) -> dict:
    """One run of `semnav run` on redkitchen (7scenes preset, segmentation and guidance off)."""
    import yaml

    work.mkdir(parents=True, exist_ok=True)
    (work / "config.yaml").write_text(yaml.safe_dump(config))
    out = work / "out"
    cli = [
        sys.executable,
        "-c",
        importing(
            package,
            "import runpy\nsys.argv[0] = 'semnav'\nrunpy.run_module('semnav.cli', run_name='__main__')",
        ),
        "run",
        str(KITCHEN),
        "--out",
        str(out),
        "--config",
        str(work / "config.yaml"),
        "--camera",
        str(camera_file(KITCHEN, "7scenes", work)),
        "--overwrite",
        "--no-segment",
        "--no-guidance",
    ]
    subprocess.run(cli, check=True, capture_output=True, text=True)
    report = json.loads((out / "report.json").read_text())
    timings = report["timings"]
    result = {
        "track_median": timings["track_total"]["median_ms"],
        "track_p95": timings["track_total"]["p95_ms"],
        "orb_median": timings["orb"]["median_ms"],
        "tracked": report["tracked"],
    }
    for reference in ("groundtruth.txt", "groundtruth_sfm.txt"):
        result[reference] = evaluate_trajectory(
            KITCHEN / reference, out / "trajectory.txt"
        ).ate_rmse
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "orb_extractor.md"
    )
    parser.add_argument("--baseline-rev", default="904004e", help="commit to compare with, or none")
    parser.add_argument(
        "--baseline-package",
        type=Path,
        help="an already built baseline (what --baseline-rev builds)",
    )
    parser.add_argument("--rounds", type=int, default=2, help="interleaved runs of each build")
    args = parser.parse_args()
    started = time.time()
    folder = KITCHEN if KITCHEN.is_dir() else ROOT / "data" / "sample"
    bench = build_dir() / "semnav_bench_orb"
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        print("micro-benchmarks ...", flush=True)
        wall = micro_benchmarks(bench, folder)
        print("callgrind ...", flush=True)
        instructions = instruction_counts(bench, folder, work)
        systems: dict[str, list[dict]] = {}
        baseline: tuple[str, dict[str, float]] | None = None
        if KITCHEN.is_dir():
            builds: list[tuple[str, Path | None]] = [("this build", None)]
            if args.baseline_rev != "none":
                package = args.baseline_package
                if package is None:
                    print(f"building the baseline {args.baseline_rev} ...", flush=True)
                    package = build_baseline(args.baseline_rev, work)
                builds.insert(0, (f"baseline {args.baseline_rev}", package))
                print("callgrind of the baseline ...", flush=True)
                baseline = (args.baseline_rev, baseline_instruction_counts(package, folder, work))
            configs = {"threaded": {}, "deterministic": {"deterministic": True}}
            for round_ in range(args.rounds):
                for name, package in builds:
                    for label, config in configs.items():
                        print(f"round {round_ + 1}: {name}, {label} ...", flush=True)
                        r = run_system(
                            package, config, work / f"{name}-{label}-{round_}".replace(" ", "_")
                        )
                        systems.setdefault(f"{name}|{label}", []).append(r)
    write_table(args.out, folder, wall, instructions, baseline, systems, time.time() - started)
    print(args.out.read_text())


def write_table(
    path: Path,
    folder: Path,
    wall: dict[str, float],
    instructions: dict[str, float],
    baseline: tuple[str, dict[str, float]] | None,
    systems: dict[str, list[dict]],
    seconds: float,
) -> None:
    opencv = wall[OPENCV[0]]
    lines = [
        "# ORB extractor and tracking speed (benchmarks/orb_extractor.py)",
        "",
        f"{datetime.date.today()}, {cpu_model()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, {seconds:.0f} s. Frames: the first 100 of "
        f"`{folder.name}` (640x480), 1000 features, 8 levels, one thread.",
        "",
        "## Extractor, stage by stage",
        "",
        "Wall time: Google Benchmark (`semnav_bench_orb`, OpenCV limited to one thread), each "
        "stage's mean per frame, median of 5 repetitions; every stage gets the input it gets "
        "inside the extractor. Instructions: callgrind, inclusive, per frame over "
        f"{CALLGRIND_FRAMES} frames, collected inside the extractors only (repeatable where wall "
        "times on a shared machine are not).",
        "",
        "| stage | ms per frame | instructions per frame (M) |",
        "|---|---|---|",
    ]

    def row(entry: tuple[str, str | None, str]) -> str:
        name, function, what = entry
        count = instructions.get(function) if function else None
        millions = "–" if count is None else f"{count / 1e6:.2f}"
        return f"| {what} | {wall[name]:.3f} | {millions} |"

    lines += [row(s) for s in STAGES] + [row(WHOLE), row(OPENCV)]
    lines += [
        "",
        f"Whole extractor / OpenCV's ORB: **{wall[WHOLE[0]] / opencv:.2f}x** (bar: <= 1.3x, "
        f"and <= 6 ms: {wall[WHOLE[0]]:.2f} ms). Undistortion is done by the frame builder "
        "after extraction and is not part of the whole extractor's time.",
    ]
    if baseline is not None:
        rev, counts = baseline
        lines += [
            "",
            f"The baseline ({rev}) under the same callgrind (through its Python module, same "
            "frames), for the profile the work started from:",
            "",
            "| baseline stage | instructions per frame (M) |",
            "|---|---|",
        ]
        lines += [
            f"| {what} | {counts[function] / 1e6:.2f} |"
            for _, function, what in BASELINE_STAGES
            if function in counts
        ]
    if systems:
        lines += [
            "",
            "## Whole system on redkitchen, back to back with the baseline",
            "",
            "`semnav run` on all 1000 frames (7scenes camera preset, segmentation and guidance "
            "off), unpaced; the builds alternate, each run in its own process. Track ms: "
            "`track_total` per frame (extraction included). ATE: RMSE after SE3 alignment, "
            "against the dataset's ground truth (gt) and the SfM colour reference (sfm).",
            "",
            "| build | mapping | runs | track ms median | track ms p95 | ORB ms median | ATE gt cm | ATE sfm cm |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for key, runs in systems.items():
            build, label = key.split("|")

            def mean(field: str, runs: list[dict] = runs) -> float:
                return float(np.mean([r[field] for r in runs]))

            lines.append(
                f"| {build} | {label} | {len(runs)} | {mean('track_median'):.2f} | {mean('track_p95'):.2f} | "
                f"{mean('orb_median'):.2f} | {100 * mean('groundtruth.txt'):.2f} | "
                f"{100 * mean('groundtruth_sfm.txt'):.2f} |"
            )
        lines += [
            "",
            "Reference (issue 13, same machine type): ORB-SLAM3 RGB-D tracking 17.6-18.6 ms "
            "median; the bar is <= 0.5x of it, <= 9 ms.",
        ]
    lines += ["", "Command: `.venv/bin/python benchmarks/orb_extractor.py`", ""]
    path.write_text("\n".join(lines))


if __name__ == "__main__":
    main()
