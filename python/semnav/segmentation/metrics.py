"""Segmentation metrics from a confusion matrix: per-class IoU, mIoU and pixel accuracy.

The paper's Eq. 4 averages IoU over classes; done right, IoU_c = TP_c / (TP_c + FP_c + FN_c)
is accumulated over the whole data set (not per image), ignored pixels are excluded, and the
mean is over the classes that occur in the ground truth or the predictions.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


def score_segmenter(segmenter, samples, num_classes: int) -> SegmentationMetrics:
    """Metrics of `segmenter` (an OnnxSegmenter) over every sample of a data set, each image
    segmented at the model's size and the labels resized back (`segment_resized`)."""
    confusion = ConfusionMatrix(num_classes)
    for i in range(len(samples)):
        sample = samples[i]
        confusion.update(sample.label, segmenter.segment_resized(sample.image))
    return confusion.metrics()


class ConfusionMatrix:
    """Counts (true class, predicted class); an extra last column holds pixels predicted as
    unclassified or out of range, which count as misses of their true class."""

    def __init__(self, num_classes: int) -> None:
        self.num_classes = num_classes
        self.matrix = np.zeros((num_classes, num_classes + 1), dtype=np.int64)

    def update(self, truth: np.ndarray, prediction: np.ndarray) -> None:
        if truth.shape != prediction.shape:
            raise ValueError(
                f"truth {truth.shape} and prediction {prediction.shape} differ in shape"
            )
        n = self.num_classes
        valid = truth < n  # ignored and unclassified ground truth (255) drop out
        t = truth[valid].astype(np.int64)
        p = np.minimum(prediction[valid].astype(np.int64), n)
        self.matrix += np.bincount(t * (n + 1) + p, minlength=n * (n + 1)).reshape(n, n + 1)

    def metrics(self) -> SegmentationMetrics:
        n = self.num_classes
        tp = np.diag(self.matrix[:, :n]).astype(np.float64)
        fn = self.matrix.sum(axis=1) - tp
        fp = self.matrix[:, :n].sum(axis=0) - tp
        denominator = tp + fp + fn
        present = denominator > 0
        iou = np.where(present, tp / np.maximum(denominator, 1), np.nan)
        total = self.matrix.sum()
        return SegmentationMetrics(
            iou=iou,
            mean_iou=float(np.nanmean(iou)) if present.any() else float("nan"),
            pixel_accuracy=float(tp.sum() / total) if total else float("nan"),
            confusion=self.matrix[:, :n].copy(),
        )


@dataclass
class SegmentationMetrics:
    iou: np.ndarray  # per class, nan where the class never occurs
    mean_iou: float
    pixel_accuracy: float
    confusion: np.ndarray

    def table(self, class_names: list[str]) -> str:
        lines = ["| class | IoU % |", "|---|---|"]
        for name, value in zip(class_names, self.iou):
            lines.append(f"| {name} | {'–' if np.isnan(value) else f'{value * 100:.1f}'} |")
        return "\n".join(lines)


def plot_confusion(metrics: SegmentationMetrics, class_names: list[str], out: str | Path) -> Path:
    """Row-normalised confusion matrix as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = metrics.confusion.astype(np.float64)
    m = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(7, 6), dpi=100)
    im = ax.imshow(m, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(class_names)), class_names, rotation=60, ha="right")
    ax.set_yticks(range(len(class_names)), class_names)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    fig.colorbar(im, ax=ax)
    ax.set_title(
        f"mIoU {metrics.mean_iou * 100:.1f}%, pixel accuracy {metrics.pixel_accuracy * 100:.1f}%"
    )
    out = Path(out)
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out
