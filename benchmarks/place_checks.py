"""Depth checks of recognised places: how much of the map the depth camera sees through at a
pose found by appearance alone (relocalisation, a map recognised for merging, a loop
candidate), on right and wrong recognitions. A share above 0.25 of the decided points is
refused (`DepthAgreement::refutes`). Cases: the atlas benchmark's redkitchen and cabinet
sequences, whose recognitions are right (their trajectories match the references), and the
rendered head turn in the dark with tracking by depth off, whose walls repeat their texture
every 1.6 m (it was relocalised 1.6 m from the truth before this check). Reads the system's
debug log. Writes benchmarks/results/place_checks.md.

    .venv/bin/python benchmarks/place_checks.py [--cases blackout,every10,...,turn]
"""

from __future__ import annotations

import argparse
import datetime
import logging
import platform
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import atlas  # noqa: E402
from head_turns import head  # noqa: E402
from lights_off import CASES as LIGHTS_OFF  # noqa: E402
from lights_off import looking_down  # noqa: E402
from slam import camera_file, cpu_model, load_note  # noqa: E402
from synthetic_room import FURNITURE, write_sequence  # noqa: E402

from semnav import _core  # noqa: E402
from semnav.config import SystemConfig, resolve_camera  # noqa: E402
from semnav.eval.trajectory import aligned_position_errors  # noqa: E402
from semnav.sources import open_source  # noqa: E402
from semnav.system import System  # noqa: E402

CHECK = re.compile(
    r"(\(relocalisation\)|\(reference keyframe\)|place check).*?depth confirms (\d+) .*?sees through (\d+)"
)
# A place check also looks from the match's side: the query side's points in its depth.
REVERSE = re.compile(r"place check.*from the match's side confirms (\d+) and sees through (\d+)")
KINDS = {"(relocalisation)": "reloc", "(reference keyframe)": "reference", "place check": "place"}
KITCHEN_CASES = ["full", "blackout", "every10", "jump", "revisit-merge", "cabinet"]


@dataclass
class Checks:
    """The checks one run's log reports."""

    shares: dict[str, list[float]] = field(
        default_factory=lambda: {k: [] for k in [*KINDS.values(), "place_reverse"]}
    )
    refused: dict[str, int] = field(default_factory=lambda: dict.fromkeys(KINDS.values(), 0))

    def handler(self) -> logging.Handler:
        checks = self

        class Collect(logging.Handler):
            def emit(self, record: logging.LogRecord) -> None:
                m = CHECK.search(record.getMessage())
                if not m:
                    return
                kind = KINDS[m.group(1)]
                confirmed, through = int(m.group(2)), int(m.group(3))
                if confirmed + through >= 20:
                    checks.shares[kind].append(through / (confirmed + through))
                if r := REVERSE.search(record.getMessage()):
                    confirmed, through = int(r.group(1)), int(r.group(2))
                    if confirmed + through >= 20:
                        checks.shares["place_reverse"].append(through / (confirmed + through))
                if "refused" in record.getMessage():
                    checks.refused[kind] += 1

        return Collect()


def system_with_checks(camera, config: SystemConfig, checks: Checks) -> System:
    logger = logging.getLogger("semnav.core")
    logger.setLevel(logging.DEBUG)
    for h in list(logger.handlers):
        if getattr(h, "place_checks", False):
            logger.removeHandler(h)
    handler = checks.handler()
    handler.place_checks = True  # type: ignore[attr-defined]
    logger.addHandler(handler)
    logger.propagate = False
    system = System(camera, config)
    _core.set_log_level(0)  # the checks that pass are logged at debug level
    return system


def run_kitchen(key: str, work: Path) -> tuple[str, dict, Checks]:
    case = atlas.cases()[key]
    camera = (
        camera_file(case.folder, case.preset, work) if case.preset else case.folder / "camera.yaml"
    )
    source = open_source(case.folder, camera)
    config = SystemConfig()
    config.semantics.segment = False
    for name, value in case.tracking.items():
        setattr(config.tracking, name, value)
    checks = Checks()
    system = system_with_checks(resolve_camera(camera), config, checks)
    own: dict[float, float] = {}
    for _, frame, stamp in atlas.feed(case, source):
        system.track(frame)
        own[frame.timestamp] = stamp
    system.finish()
    estimate = work / "trajectory.txt"
    system.save_trajectory(estimate)
    reference = (
        "groundtruth_sfm.txt" if "groundtruth_sfm.txt" in case.references else "groundtruth.txt"
    )
    truth = atlas.restamped_reference(case.folder / reference, own, work / "ref.txt")
    _, errors = aligned_position_errors(truth, estimate)
    stats = system.stats()
    return case.name, summary(stats, errors, len(own), reference), checks


def run_turn(work: Path) -> tuple[str, dict, Checks]:
    case = LIGHTS_OFF["turn"]
    folder = work / "seq"
    write_sequence(
        folder, case.frames, 520.0, looking_down(head(case.step_deg)), case.rate, boxes=FURNITURE
    )
    source = open_source(folder, None)
    config = SystemConfig()
    config.semantics.segment = False
    config.tracking.depth_tracking_max_s = 0.0
    checks = Checks()
    system = system_with_checks(source.camera, config, checks)
    frames = 0
    for i, frame in enumerate(source.frames()):
        if i in case.dark:
            frame = replace(frame, rgb=np.zeros_like(frame.rgb))
        system.track(frame)
        frames += 1
    system.finish()
    system.save_trajectory(work / "trajectory.txt")
    _, errors = aligned_position_errors(folder / "groundtruth.txt", work / "trajectory.txt")
    name = "rendered head turn, 150 degrees in the dark, tracking by depth off"
    return name, summary(system.stats(), errors, frames, "exact"), checks


def summary(stats: dict, errors: np.ndarray, frames: int, reference: str) -> dict:
    return {
        "frames": frames,
        "relocalisations": stats["relocalisations"],
        "maps": stats["maps_created"],
        "merged": stats["maps_merged"],
        "loops": stats["loops_closed"],
        "reference": reference.removeprefix("groundtruth").removesuffix(".txt").strip("_") or "gt",
        "ate_cm": 100 * float(np.sqrt(np.mean(errors**2))),
        "max_cm": 100 * float(errors.max()),
    }


def shares(values: list[float]) -> str:
    if not values:
        return "-"
    return f"{len(values)}: {100 * min(values):.1f}-{100 * max(values):.1f} % (median {100 * float(np.median(values)):.1f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", default=",".join([*KITCHEN_CASES, "turn"]))
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "place_checks.md"
    )
    args = parser.parse_args()
    start = time.perf_counter()
    rows = []
    for key in args.cases.split(","):
        with tempfile.TemporaryDirectory() as tmp:
            if key == "turn":
                row = run_turn(Path(tmp))
            elif not atlas.cases()[key].folder.is_dir():
                print(f"skipped {key}: {atlas.cases()[key].folder} is absent")
                continue
            else:
                row = run_kitchen(key, Path(tmp))
        print(row[0], row[1], row[2].shares, row[2].refused, flush=True)
        rows.append(row)
    lines = [
        "# Depth checks of recognised places (benchmarks/place_checks.py)",
        "",
        f"{datetime.date.today()}, {cpu_model()}, Python {platform.python_version()}, "
        f"{time.perf_counter() - start:.0f} s.{load_note()} Threaded system, shipped vocabulary, "
        "segmentation off. For each pose found by appearance (a relocalisation's, after its "
        "local-map search; tracking's fallback when the motion model fails: the reference "
        "keyframe matched by descriptors; a recognised place's, for a merge or a loop), the share of the map "
        "points the depth decides on that it sees through (reads free space in front of where "
        "the map has a surface); a place check also looks from the match's side (the query's "
        "neighbourhood's points in the match's neighbours' depth); above 25 % (of at least 20) "
        "either way the pose is refused. Checks: how "
        "many, the range and median of that share. ATE after one SE3 alignment of the main "
        "map's frames (redkitchen: the SfM colour reference; cabinet: its ground truth; rendered: "
        "the exact pose).",
        "",
        "| sequence | frames | relocalisation checks: share seen through | refused | reference-keyframe fallback checks | refused | place checks (merges, loops) | from the match's side | refused | relocalisations | maps made / merged | loops | ATE cm (max) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r, c in rows:
        lines.append(
            f"| {name} | {r['frames']} | {shares(c.shares['reloc'])} | {c.refused['reloc']} "
            f"| {shares(c.shares['reference'])} | {c.refused['reference']} "
            f"| {shares(c.shares['place'])} | {shares(c.shares['place_reverse'])} "
            f"| {c.refused['place']} | {r['relocalisations']} "
            f"| {r['maps']} / {r['merged']} | {r['loops']} | {r['ate_cm']:.2f} ({r['max_cm']:.2f}) vs {r['reference']} |"
        )
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
