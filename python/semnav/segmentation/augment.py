"""Training augmentation on numpy samples: random scale, crop, horizontal flip, colour jitter;
`strong` adds a wider scale range, rotation, white balance, gamma, blur and noise (other streets,
cameras and light), and `rare_crop` centres crops on pixels of thin, rare classes."""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True)
class Augmentation:
    scale_range: tuple[float, float] = (0.75, 1.5)
    strong: bool = False  # rotation, white balance, gamma, blur, noise
    rare_crop: float = 0.0  # chance that a crop is centred on a pixel of a `rare` class
    rare: tuple[int, ...] = ()


def _crop_origin(label: np.ndarray, crop: tuple[int, int], rng, augmentation) -> tuple[int, int]:
    ch, cw = crop
    max_y, max_x = label.shape[0] - ch, label.shape[1] - cw
    if augmentation.rare_crop > 0 and augmentation.rare and rng.random() < augmentation.rare_crop:
        ys, xs = np.nonzero(np.isin(label, augmentation.rare))
        if len(ys):
            k = rng.integers(len(ys))
            return (
                int(np.clip(ys[k] - ch // 2, 0, max_y)),
                int(np.clip(xs[k] - cw // 2, 0, max_x)),
            )
    return int(rng.integers(0, max_y + 1)), int(rng.integers(0, max_x + 1))


def _rotate(image: np.ndarray, label: np.ndarray, degrees: float):
    from PIL import Image

    image = np.asarray(Image.fromarray(image).rotate(degrees, Image.BILINEAR))
    label = np.asarray(
        Image.fromarray(label).rotate(degrees, Image.NEAREST, fillcolor=UNCLASSIFIED)
    )
    return image, label


def _photometric(image: np.ndarray, rng, strong: bool) -> np.ndarray:
    f = image.astype(np.float32)
    spread = 0.4 if strong else 0.25
    f = f * rng.uniform(1 - spread, 1 + spread)  # brightness
    mean = f.mean()
    f = (f - mean) * rng.uniform(1 - spread, 1 + spread) + mean  # contrast
    grey = f.mean(axis=2, keepdims=True)
    f = (f - grey) * rng.uniform(1 - spread - 0.1 * strong, 1 + spread + 0.1 * strong) + grey
    if not strong:
        return np.clip(f, 0, 255).astype(np.uint8)
    f = f * rng.uniform(0.9, 1.1, size=3)  # white balance
    f = 255.0 * (np.clip(f, 0, 255) / 255.0) ** rng.uniform(0.7, 1.4)  # gamma (dusk, glare)
    if rng.random() < 0.3:
        from PIL import Image, ImageFilter

        blurred = Image.fromarray(np.clip(f, 0, 255).astype(np.uint8)).filter(
            ImageFilter.GaussianBlur(rng.uniform(0.5, 1.5))
        )
        f = np.asarray(blurred).astype(np.float32)
    if rng.random() < 0.3:
        f = f + rng.normal(0.0, rng.uniform(2, 8), size=f.shape)
    return np.clip(f, 0, 255).astype(np.uint8)


def augment(
    image: np.ndarray,
    label: np.ndarray,
    crop: tuple[int, int],
    rng: np.random.Generator,
    base_scale: float = 1.0,
    augmentation: Augmentation = Augmentation(),
) -> tuple[np.ndarray, np.ndarray]:
    """A random (height, width) `crop` of the sample scaled by base_scale x U(scale_range),
    padded with ignore where the scaled image is smaller."""
    scale = base_scale * rng.uniform(*augmentation.scale_range)
    h, w = image.shape[:2]
    image, label = resize(image, label, max(1, round(w * scale)), max(1, round(h * scale)))
    if augmentation.strong and rng.random() < 0.5:
        image, label = _rotate(image, label, rng.uniform(-10, 10))
    ch, cw = crop
    pad_h, pad_w = max(0, ch - image.shape[0]), max(0, cw - image.shape[1])
    if pad_h or pad_w:
        image = np.pad(image, ((0, pad_h), (0, pad_w), (0, 0)))
        label = np.pad(label, ((0, pad_h), (0, pad_w)), constant_values=UNCLASSIFIED)
    y, x = _crop_origin(label, crop, rng, augmentation)
    image, label = image[y : y + ch, x : x + cw], label[y : y + ch, x : x + cw]
    if rng.random() < 0.5:
        image, label = image[:, ::-1], label[:, ::-1]
    return _photometric(image, rng, augmentation.strong), np.ascontiguousarray(label)
