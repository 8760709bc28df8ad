"""The 3D-3D RANSAC that poses a frame against a keyframe (tracking after a jump in the view,
relocalisation, map merging): how often it finds a consensus of the tracker's 10 pairs, with
how many draws, and what a call costs, for the adaptive draws and the fixed 200 draws tracking
used before 2026-12-25. Synthetic pairs in a 3 m room with 5 mm noise, the false ones paired
at random (cpp/bench/bench_rigid_ransac.cpp, 100 pair sets per row); writes
benchmarks/results/rigid_ransac.md.

    .venv/bin/python benchmarks/rigid_ransac.py
"""

from __future__ import annotations

import argparse
import datetime
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from global_ba import bench_binary, run  # noqa: E402
from slam import cpu_model, load_note  # noqa: E402

CASES = [(40, 10), (80, 0), (80, 10), (80, 20), (100, 60), (200, 20)]


def write_table(runs: dict[str, dict], seconds: float, out: Path) -> None:
    lines = [
        "# Rigid RANSAC: adaptive against 200 fixed draws (benchmarks/rigid_ransac.py)",
        "",
        f"{datetime.date.today()}, {cpu_model()}, Python {platform.python_version()}, "
        f"{seconds:.0f} s.{load_note()} One thread, wall time per call, median of three runs. "
        "A consensus needs 10 pairs (the tracker's); a pair is an inlier within 3 cm + 2 % of "
        "its depth. Adaptive: at least 200 draws, and as many as give 99.9 % confidence of "
        "drawing one all-inlier triple of a consensus as large as the best found so far (and "
        "at least 10), up to 10,000; triples whose distances a rigid motion cannot keep are "
        "skipped before fitting.",
        "",
        "| pairs | of which right | draws | found (of 100 sets) | mean draws | us per call |",
        "|---|---|---|---|---|---|",
    ]
    for pairs, consensus in CASES:
        for adaptive, label in ((0, "200 fixed"), (1, "adaptive")):
            r = runs[f"BM_RigidRansac/adaptive:{adaptive}/pairs:{pairs}/consensus:{consensus}"]
            lines.append(
                f"| {pairs} | {consensus} | {label} | {100 * r['found']:.0f} "
                f"| {r['draws']:.0f} | {r['real_time']:.1f} |"
            )
    lines += [
        "",
        "The '200 fixed' rows skip triples by distance too: their found counts are those of "
        "the search before (the check never skips an all-inlier triple), their times lower "
        "(it fitted every draw). A row with no right pairs (or fewer than 10) has nothing to "
        "find: the adaptive "
        "search spends its whole bound there, which is the cost of a frame that cannot be "
        "posed. Where the consensus is strong the adaptive search stops at the 200 draws, as "
        "before (the rows of benchmarks/results/atlas.md that repeat run after run came out "
        "the same with it).",
        "",
    ]
    out.write_text("\n".join(lines))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "rigid_ransac.md"
    )
    args = parser.parse_args()
    started = time.time()
    runs = run(bench_binary("semnav_bench_rigid_ransac"))
    write_table(runs, time.time() - started, args.out)
    print(args.out.read_text())


if __name__ == "__main__":
    main()
