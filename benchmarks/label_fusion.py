"""Label fusion accuracy on a rendered room with known per-pixel classes.

The synthetic room (benchmarks/synthetic_room.py) is rendered with each wall its own class;
a keyframe's "segmentation" is the true class image inside the paper's 472x472 centre crop
with a share of its pixels (30 % by default) set to a random wrong class, independently per
keyframe. semnav tracks the sequence (deterministic mode) and fuses the labels of every
keyframe; a map point's label is right when it names the wall the point lies on (the
nearest wall plane). Writes benchmarks/results/label_fusion.md.

    .venv/bin/python benchmarks/label_fusion.py [--frames 150]
"""

from __future__ import annotations

import argparse
import datetime
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))
from synthetic_room import WALLS, write_sequence  # noqa: E402

import semnav  # noqa: E402
from semnav.config import SystemConfig  # noqa: E402
from semnav.sources import RGBDFrame  # noqa: E402

CROP = 472


def noisy_labels(walls: np.ndarray, wrong: float, rng: np.random.Generator) -> np.ndarray:
    """The true wall image in the centre crop, `wrong` of its pixels another class, 255 out."""
    h, w = walls.shape
    labels = np.full((h, w), 255, np.uint8)
    y0, x0 = (h - CROP) // 2, (w - CROP) // 2
    crop = walls[y0 : y0 + CROP, x0 : x0 + CROP].copy()
    flip = rng.random(crop.shape) < wrong
    shift = rng.integers(1, len(WALLS), crop.shape).astype(np.uint8)
    crop[flip] = (crop[flip] + shift[flip]) % len(WALLS)
    labels[y0 : y0 + CROP, x0 : x0 + CROP] = crop
    return labels


def true_wall(xyz: np.ndarray) -> np.ndarray:
    """Index of the wall plane nearest each point."""
    distance = np.stack([np.abs(xyz[:, axis] - value) for axis, value, _, _ in WALLS], axis=1)
    return distance.argmin(axis=1)


def fusion_accuracy(
    room: Path, walls: list[np.ndarray], wrong: float, config: SystemConfig, seed: int = 0
) -> dict[str, float]:
    """Tracks the rendered room, fuses noisy labels at every keyframe; accuracy of the map."""
    rng = np.random.default_rng(seed)
    source = semnav.open_source(room)
    system = semnav.System(source.camera, config)
    keyframes = 0
    for frame in source.frames():
        assert isinstance(frame, RGBDFrame)
        result = system.track(frame)
        if result.keyframe_id >= 0:
            system.add_labels(result.keyframe_id, noisy_labels(walls[frame.index], wrong, rng))
            keyframes += 1
    system.finish()
    points = system.map_points()
    # The map's world is the first camera's frame; the walls are in the room's.
    first = np.loadtxt(room / "groundtruth.txt", max_rows=1)
    R_room_map = Rotation.from_quat(first[4:8]).as_matrix()
    xyz_room = points["xyz"] @ R_room_map.T + first[1:4]
    labelled = points["label"] != 255
    right = points["label"][labelled] == true_wall(xyz_room[labelled])
    fusion = system.stats()["timings_ms"].get("label_fusion", [0.0])
    return {
        "keyframes": keyframes,
        "points": int(labelled.size),
        "labelled": int(labelled.sum()),
        "accuracy": float(right.mean()) if right.size else 0.0,
        "fusion_ms_median": float(np.median(fusion)),
        "fusion_ms_max": float(np.max(fusion)),
    }


def config(min_votes: float, confidence_weighted: bool = False) -> SystemConfig:
    c = SystemConfig(deterministic=True)
    c.semantics.min_votes = min_votes
    c.semantics.confidence_weighted = confidence_weighted
    return c


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "label_fusion.md"
    )
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        room = Path(tmp) / "room"
        walls = write_sequence(room, args.frames, 520.0)
        for wrong in (0.0, 0.3, 0.45):
            for votes in (1, 3):
                m = fusion_accuracy(room, walls, wrong, config(votes))
                rows.append(
                    f"| {wrong:.0%} | {votes} | {m['keyframes']} | {m['labelled']} / {m['points']} "
                    f"| **{m['accuracy']:.1%}** | {m['fusion_ms_median']:.2f} / "
                    f"{m['fusion_ms_max']:.2f} |"
                )
                print(rows[-1], flush=True)
    lines = [
        "# Label fusion on a rendered room with known classes",
        "",
        f"{datetime.date.today().isoformat()}, {args.frames} rendered frames (synthetic_room.py), "
        "each of the 6 walls its own class, labels inside the 472x472 centre crop, the given "
        "share of pixels set to a random wrong class independently per keyframe; deterministic "
        "mode, min_ratio 0.5. Command: `.venv/bin/python benchmarks/label_fusion.py`",
        "",
        "| pixels wrong | min votes | keyframes | labelled / map points | labelled points right "
        "| fusion ms per keyframe, median / max |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
        "A point is right when its label names the wall plane it lies nearest to. A single "
        "vote (min votes 1) keeps a point's first, possibly wrong, label until others outvote "
        "it; three votes and a majority make a wrong label need most of a point's views to be "
        "wrong.",
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
