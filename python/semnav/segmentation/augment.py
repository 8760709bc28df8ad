"""Training augmentation on numpy samples: random scale, crop, horizontal flip, colour jitter."""

from __future__ import annotations

import numpy as np

from semnav.segmentation.classes import UNCLASSIFIED


def resize(image: np.ndarray, label: np.ndarray | None, width: int, height: int):
    from PIL import Image

    out_image = np.asarray(Image.fromarray(image).resize((width, height), Image.BILINEAR))
    out_label = (
        None
        if label is None
        else np.asarray(Image.fromarray(label).resize((width, height), Image.NEAREST))
    )
    return out_image, out_label


def augment(
    image: np.ndarray,
    label: np.ndarray,
    crop: tuple[int, int],
    rng: np.random.Generator,
    base_scale: float = 1.0,
    scale_range: tuple[float, float] = (0.75, 1.5),
) -> tuple[np.ndarray, np.ndarray]:
    """A random (height, width) `crop` of the sample scaled by base_scale x U(scale_range),
    padded with ignore where the scaled image is smaller."""
    scale = base_scale * rng.uniform(*scale_range)
    h, w = image.shape[:2]
    image, label = resize(image, label, max(1, round(w * scale)), max(1, round(h * scale)))
    ch, cw = crop
    pad_h, pad_w = max(0, ch - image.shape[0]), max(0, cw - image.shape[1])
    if pad_h or pad_w:
        image = np.pad(image, ((0, pad_h), (0, pad_w), (0, 0)))
        label = np.pad(label, ((0, pad_h), (0, pad_w)), constant_values=UNCLASSIFIED)
    y = rng.integers(0, image.shape[0] - ch + 1)
    x = rng.integers(0, image.shape[1] - cw + 1)
    image, label = image[y : y + ch, x : x + cw], label[y : y + ch, x : x + cw]
    if rng.random() < 0.5:
        image, label = image[:, ::-1], label[:, ::-1]
    # Colour jitter: brightness, contrast, saturation.
    f = image.astype(np.float32)
    f = f * rng.uniform(0.75, 1.25)
    mean = f.mean()
    f = (f - mean) * rng.uniform(0.75, 1.25) + mean
    grey = f.mean(axis=2, keepdims=True)
    f = (f - grey) * rng.uniform(0.75, 1.25) + grey
    return np.clip(f, 0, 255).astype(np.uint8), np.ascontiguousarray(label)
