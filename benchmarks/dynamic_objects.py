"""Moving objects kept out of tracking (DS-SLAM's idea): ATE with and without.

The sample's first frames get a "pedestrian": a textured panel 1.1 m from the camera, a third
of the image wide, that slides across the view as the camera moves (so its points agree with
no static map). A known-answer segmenter labels the panel's pixels CamVid "pedestrian" (a
dynamic class) in each keyframe. semnav runs in deterministic mode, outdoors (so the label is
believed), with exclusion on and off; ATE against the sample's ground truth. Writes
benchmarks/results/dynamic_objects.md.

    .venv/bin/python benchmarks/dynamic_objects.py [--frames 120]
"""

from __future__ import annotations

import argparse
import datetime
import shutil
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "data" / "sample"
PANEL_W, PANEL_DEPTH = 220, 1.1  # pixels, metres


def panel_x(i: int) -> int:
    """Left edge of the panel in frame i: it walks right 3 px per frame, then back."""
    span = 640 - PANEL_W
    x = (60 + 3 * i) % (2 * span)
    return x if x < span else 2 * span - x


def write_sequence(out: Path, frames: int) -> dict[bytes, tuple[int, int]]:
    """The sample with the panel pasted in; returns a key of each frame's image -> panel x0."""
    (out / "rgb").mkdir(parents=True)
    (out / "depth").mkdir()
    lines = (SAMPLE / "associations.txt").read_text().splitlines()[:frames]
    texture = np.asarray(Image.open(SAMPLE / lines[-1].split()[1]))[:, ::-1]  # another view
    keys = {}
    for i, line in enumerate(lines):
        _, rgb_name, _, depth_name = line.split()
        rgb = np.asarray(Image.open(SAMPLE / rgb_name)).copy()
        depth = np.asarray(Image.open(SAMPLE / depth_name)).copy()
        x0 = panel_x(i)
        rgb[40:440, x0 : x0 + PANEL_W] = texture[40:440, 200 : 200 + PANEL_W]
        depth[40:440, x0 : x0 + PANEL_W] = int(PANEL_DEPTH * 5000)
        Image.fromarray(rgb).save(out / rgb_name.replace(".jpg", ".png"))
        Image.fromarray(depth).save(out / depth_name)
        keys[rgb[0:2].tobytes()] = (x0, i)
    (out / "associations.txt").write_text(
        "\n".join(line.replace(".jpg", ".png") for line in lines) + "\n"
    )
    stamps = {line.split()[0] for line in lines}
    gt = [
        g
        for g in (SAMPLE / "groundtruth.txt").read_text().splitlines()
        if g and not g.startswith("#") and g.split()[0] in stamps
    ]
    (out / "groundtruth.txt").write_text("\n".join(gt) + "\n")
    # Depth pasted at colour pixels: the folder's depth counts as registered.
    camera = (SAMPLE / "camera.yaml").read_text().replace("depth_camera:", "# depth_camera:")
    (out / "camera.yaml").write_text(camera)
    return keys


class PanelSegmenter:
    """Labels the panel "pedestrian" (CamVid id 9) and nothing else."""

    def __init__(self, keys: dict[bytes, tuple[int, int]]) -> None:
        self.keys = keys

    def segment(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        labels = np.full(rgb.shape[:2], 255, np.uint8)
        x0, _ = self.keys[rgb[0:2].tobytes()]
        labels[40:440, x0 : x0 + PANEL_W] = 9
        return labels, np.ones(rgb.shape[:2], np.float32)


def run(folder: Path, keys, exclude: bool, out: Path) -> dict:
    import semnav
    from semnav.config import SystemConfig
    from semnav.pipeline import run_sequence
    from semnav.segmentation.classes import load_class_table
    from semnav.semantic_map import Segmentation

    config = SystemConfig(deterministic=True)
    config.semantics.exclude_dynamic = exclude
    config.semantics.min_votes = 1
    config.semantics.navigation = False
    segmentation = Segmentation(
        PanelSegmenter(keys), load_class_table("camvid"), "outdoor", Path("oracle")
    )
    outputs = run_sequence(
        semnav.open_source(folder), out, config, segmentation=segmentation, overwrite=True
    )
    return outputs.summary


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "dynamic_objects.md"
    )
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "seq"
        keys = write_sequence(folder, args.frames)
        for exclude in (False, True):
            s = run(folder, keys, exclude, Path(tmp) / f"out{int(exclude)}")
            e = s.get("evaluation", {})
            rows.append(
                f"| {'on' if exclude else 'off'} | {s['tracked']} / {s['frames']} | "
                f"{100 * e.get('ate_rmse', float('nan')):.2f} | {100 * e.get('ate_max', float('nan')):.2f} | "
                f"{s['semantics']['points_by_class'].get('pedestrian', 0)} |"
            )
            print(rows[-1], flush=True)
        shutil.rmtree(folder, ignore_errors=True)
    lines = [
        "# Moving objects kept out of tracking",
        "",
        f"{datetime.date.today().isoformat()}, the sample's first {args.frames} frames with a "
        f"textured panel {PANEL_DEPTH} m away sliding across a third of the view, labelled "
        "pedestrian by a known-answer segmenter; deterministic mode, outdoors. Command: "
        "`.venv/bin/python benchmarks/dynamic_objects.py`",
        "",
        "| dynamic points excluded | tracked | ATE RMSE cm | ATE max cm | pedestrian points |",
        "|---|---|---|---|---|",
        *rows,
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
