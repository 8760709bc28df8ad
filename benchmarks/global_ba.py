"""A loop correction's stages as the map grows to what a long walk makes: the global bundle
adjustment with dense and with sparse Schur (the reduced camera matrix factored dense, as the
local BA does, or sparse), the loop's pose graph, and the write under the map's exclusive
lock (the only stage that holds tracking up). Synthetic corridor walks of 25-800 keyframes
(cpp/bench/bench_global_ba.cpp); writes benchmarks/results/global_ba.md.

    .venv/bin/python benchmarks/global_ba.py
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from slam import cpu_model, load_note  # noqa: E402

SIZES = [25, 50, 100, 200, 300, 400, 800]


def bench_binary(name: str = "semnav_bench_global_ba") -> Path:
    found = sorted(ROOT.glob(f"build/cp3*/cpp/{name}"))  # not the sanitizer builds
    if not found:
        sys.exit(f"{name} not built: run `make setup` first")
    return found[0]


def run(bench: Path) -> dict[str, dict]:
    """Each Google Benchmark's median of three runs by name, e.g.
    'BM_GlobalBa/sparse_schur/400/iterations:1'."""
    out = subprocess.run(
        [
            str(bench),
            "--benchmark_format=json",
            "--benchmark_repetitions=3",
            "--benchmark_report_aggregates_only=true",
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return {
        b["run_name"]: b
        for b in json.loads(out)["benchmarks"]
        if b.get("aggregate_name") == "median"
    }


def instructions(bench: Path, keyframes: int, solver: str, work: Path) -> int:
    """Instructions callgrind counts inside one global BA (repeatable where wall time is not)."""
    out = work / f"callgrind.{keyframes}.{solver}"
    subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={out}",
            "--toggle-collect=*global_bundle_adjustment*",
            str(bench),
            "--once",
            str(keyframes),
            solver,
        ],
        check=True,
        capture_output=True,
    )
    for line in out.read_text().splitlines():
        if line.startswith("summary:") or line.startswith("totals:"):
            return int(line.split()[1])
    raise RuntimeError(f"{out}: no instruction total")


def check(bench: Path, keyframes: int) -> str:
    return subprocess.run(
        [str(bench), "--check", str(keyframes)], check=True, capture_output=True, text=True
    ).stdout.strip()


def write_table(
    runs: dict[str, dict],
    counts: dict[tuple[int, str], int],
    agreement: str,
    seconds: float,
    out: Path,
) -> None:
    def ms(name: str) -> float:
        return runs[name]["real_time"]  # every benchmark here reports in ms

    lines = [
        "# Loop correction at the size of a long walk (benchmarks/global_ba.py)",
        "",
        f"{datetime.date.today()}, {cpu_model()}, Python {platform.python_version()}, "
        f"{seconds:.0f} s.{load_note()} One thread, wall time, median of three runs. A synthetic walk down a corridor "
        "3 m wide, a keyframe every 0.25 m, each seeing the walls and floor 0.5-5 m ahead "
        "(about 300 points a keyframe, each point seen by 7-10 keyframes), half-pixel "
        "noise and depth; poses start 3 mm / 0.1 degree off, points 5 mm. The global BA is "
        "the loop's: 5 iterations, outliers out, then 10. The redkitchen map has 42 "
        "keyframes; a walk through a building at a keyframe every 0.25 m reaches 400 in "
        "100 m.",
        "",
        "| keyframes | points | observations | global BA, dense Schur ms | global BA, sparse "
        "Schur ms | dense / sparse | instructions, dense / sparse (callgrind) | chosen "
        "| pose graph ms (edges) | write under the lock ms |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n in SIZES:
        dense = f"BM_GlobalBa/dense_schur/{n}/iterations:1"
        sparse = f"BM_GlobalBa/sparse_schur/{n}/iterations:1"
        graph = runs[f"BM_PoseGraph/{n}"]
        chosen = "sparse" if runs[sparse]["automatic_sparse"] else "dense"  # solver_for()
        counted = (
            f"{counts[n, 'dense'] / 1e9:.2f} G / {counts[n, 'sparse'] / 1e9:.2f} G"
            if (n, "dense") in counts
            else "-"
        )
        lines.append(
            f"| {n} | {runs[sparse]['points']:.0f} | {runs[sparse]['observations']:.0f} "
            f"| {ms(dense):.0f} | {ms(sparse):.0f} | {ms(dense) / ms(sparse):.2f} | {counted} "
            f"| {chosen} "
            f"| {graph['real_time']:.1f} ({graph['edges']:.0f}) "
            f"| {ms(f'BM_CorrectionWrite/{n}'):.1f} |"
        )
    lines += [
        "",
        "Wall times vary from run to run here by up to 2x at the small sizes; the "
        "instruction counts do not, and break even near 100 keyframes; wall time between 100 "
        "and 200, hence the 150. "
        f"Both solvers reach the same poses (`semnav_bench_global_ba --check 150`: {agreement}). "
        "Bundle adjustments of more than 150 keyframes (the loop's global BA and the final one "
        "at the end of a run; a local window in a place visited many times) use sparse Schur "
        "('chosen'; before 2026-12-24 always dense); no map in the other benchmarks has that "
        "many, so their tables are unchanged. A corridor walk that never comes back is sparse "
        "Schur's best case (its reduced camera matrix is banded); the points a loop fuses link "
        "far keyframes and fill it in. The pose graph is solved with no lock held; the last "
        "column is the part of a loop correction's write under the exclusive map lock that "
        "grows with the map (every keyframe's corrected pose, every point moved with its "
        "oldest observer). The seam's fusion and the global BA's own write (outliers, poses, "
        "points) hold the lock too and are not timed here.",
        "",
    ]
    out.write_text("\n".join(lines))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "global_ba.md"
    )
    parser.add_argument(
        "--callgrind-sizes",
        default="25,50,100,200",
        help="map sizes to count instructions at (callgrind is ~50x slower); '' for none",
    )
    args = parser.parse_args()
    started = time.time()
    bench = bench_binary()
    agreement = check(bench, 150)
    runs = run(bench)
    counts: dict[tuple[int, str], int] = {}
    with tempfile.TemporaryDirectory() as work:
        for n in [int(v) for v in args.callgrind_sizes.split(",") if v]:
            for solver in ("dense", "sparse"):
                counts[n, solver] = instructions(bench, n, solver, Path(work))
    write_table(runs, counts, agreement, time.time() - started, args.out)
    print(args.out.read_text())


if __name__ == "__main__":
    main()
