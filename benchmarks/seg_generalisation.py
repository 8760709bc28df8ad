"""How the segmentation recipes do on streets they never saw: each training run (held out by
sequence, `train-seg --hold-out`) is exported at CamVid's 480x360 and scored with ONNX Runtime
on its held-out sequences and on the val folder; the shipped model is scored on the same
splits for comparison (it was trained on every sequence, so its held-out figure is not one).
The last epoch is scored, not the best: choosing the epoch on the held-out sequence would
tune on it. Writes benchmarks/results/seg_generalisation.md.

    .venv/bin/python benchmarks/seg_generalisation.py --run "A baseline=runs/seq-A-baseline" \\
        --run "B strong=runs/seq-B-strong" [--data ../shared/data/camvid]
"""

from __future__ import annotations

import argparse
import datetime
import math
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from slam import cpu_model  # noqa: E402

from semnav.segmentation.classes import load_class_table  # noqa: E402
from semnav.segmentation.datasets import split_by_sequence, train_and_val  # noqa: E402
from semnav.segmentation.export import export_onnx  # noqa: E402
from semnav.segmentation.metrics import score_segmenter  # noqa: E402
from semnav.segmentation.segmenter import OnnxSegmenter  # noqa: E402


def recipe(config: dict) -> str:
    parts = [f"{config['epochs']} epochs", f"crop {config['crop'][0]}x{config['crop'][1]}"]
    low, high = config.get("scale_range", (0.75, 1.5))
    parts.append(f"scale {low:g}-{high:g}")
    if config.get("strong_augmentation"):
        parts.append("strong augmentation")
    if config.get("rare_crop"):
        parts.append(f"rare-class crops {config['rare_crop']:g}")
    return ", ".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--run", action="append", default=[], help="LABEL=RUN_FOLDER")
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "camvid")
    parser.add_argument("--hold-out", default="0006R0")
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "seg_generalisation.md"
    )
    args = parser.parse_args()
    if not args.data.is_dir():
        sys.exit(f"{args.data} absent")
    classes = load_class_table("camvid")
    held_out = [s for s in args.hold_out.split(",") if s]
    _, held = split_by_sequence("camvid", args.data, classes, held_out)
    val = train_and_val("camvid", args.data, classes)[1]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        entries = [("shipped (all sequences)", None, ROOT / "models" / "enets_camvid.onnx")]
        for item in args.run:
            label, _, folder = item.partition("=")
            entries.append((label, Path(folder), None))
        for label, folder, model in entries:
            info = "trained on every sequence of the train folder (0006R0 included)"
            epochs = ""
            if folder is not None:
                checkpoint = folder / "last.pt"
                import torch

                ckpt = torch.load(checkpoint, map_location="cpu", weights_only=True)
                config = ckpt["config"]
                if list(config.get("hold_out", [])) != held_out:
                    sys.exit(f"{folder}: held out {config.get('hold_out')}, not {held_out}")
                info = recipe(config)
                epochs = f"{ckpt['epoch'] + 1}/{config['epochs']}"
                model = Path(tmp) / f"{folder.name}.onnx"
                export_onnx(checkpoint, model, height=360, width=480)
            segmenter = OnnxSegmenter(model, threads=2)
            h = score_segmenter(segmenter, held, classes.num_classes)
            v = score_segmenter(segmenter, val, classes.num_classes)
            rows.append((label, info, epochs, h, v))
            print(label, f"held-out {h.mean_iou:.3f} val {v.mean_iou:.3f}", flush=True)
    names = classes.classes
    lines = [
        "# Segmentation on unseen streets (benchmarks/seg_generalisation.py)",
        "",
        f"{datetime.date.today()}, {cpu_model()}. Held out: {', '.join(held_out)} "
        f"({len(held)} images, never trained on); val folder: {len(val)} images of 0016E5, a "
        "sequence the runs below trained on (train and val folders pooled, minus the held-out "
        "sequence). Models exported at 480x360 and run with ONNX Runtime; the last epoch of "
        "each run.",
        "",
        "| model | recipe | epochs | held-out mIoU % | held-out pixel acc. % | val folder mIoU % "
        "(frames every model here trained on) | gap (held-out - val) |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, info, epochs, h, v in rows:
        lines.append(
            f"| {label} | {info} | {epochs or '-'} | {100 * h.mean_iou:.1f} "
            f"| {100 * h.pixel_accuracy:.1f} | {100 * v.mean_iou:.1f} "
            f"| {100 * (h.mean_iou - v.mean_iou):+.1f} |"
        )
    lines += [
        "",
        "Per-class IoU on the held-out sequence (%):",
        "",
        "| model | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for label, _, _, h, _ in rows:
        cells = [f"{100 * x:.1f}" if math.isfinite(x) else "-" for x in h.iou]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    command = " ".join(f'--run "{r}"' for r in args.run)
    lines += ["", f"Command: `.venv/bin/python benchmarks/seg_generalisation.py {command}`", ""]
    args.out.write_text("\n".join(lines))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
