"""The bag-of-words vocabulary behind place recognition: where the shipped one is, which
one a config names, and training one from image folders (`semnav vocab train`)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from semnav.config import OrbSettings, config_dir
from semnav.errors import ConfigError, SourceError

VOCABULARY_FILE = "orb_vocabulary.bin"
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
# Folders of a recording that hold no colour images of the scene.
SKIPPED_FOLDERS = {"depth", "labels", "label", "masks"}


def default_vocabulary() -> Path:
    """The shipped vocabulary (trained on CamVid and TUM cabinet; see models/README.md)."""
    packaged = Path(__file__).parent / "models" / VOCABULARY_FILE
    return packaged if packaged.is_file() else config_dir().parent / "models" / VOCABULARY_FILE


def resolve_vocabulary(setting: str) -> str:
    """The file a `places.vocabulary` setting names: "shipped", "none" (no place
    recognition: relocalisation tries recent keyframes only, maps are never merged) or a path."""
    if setting == "none":
        return ""
    path = default_vocabulary() if setting == "shipped" else Path(setting).expanduser()
    if not path.is_file():
        raise ConfigError(
            f"places.vocabulary: {path} does not exist"
            + (
                " (the shipped vocabulary is missing from this install)"
                if setting == "shipped"
                else ""
            )
        )
    return str(path)


def collect_images(folders: list[Path], max_images: int = 0) -> list[Path]:
    """Colour images under the folders: a recording's rgb/ when it has one, otherwise every
    image below (depth and label folders skipped), sorted; every k-th when more than max."""
    images: list[Path] = []
    for folder in folders:
        if not folder.is_dir():
            raise SourceError(f"{folder}: not a folder")
        root = folder / "rgb" if (folder / "rgb").is_dir() else folder
        found = [
            p
            for p in sorted(root.rglob("*"))
            if p.suffix.lower() in IMAGE_SUFFIXES
            and p.is_file()
            and not SKIPPED_FOLDERS.intersection(
                part.lower() for part in p.relative_to(root).parts[:-1]
            )
        ]
        if not found:
            raise SourceError(f"{folder}: no colour images (.png, .jpg) found")
        images += found
    if max_images and len(images) > max_images:
        step = len(images) / max_images
        images = [images[int(k * step)] for k in range(max_images)]
    return images


def train_vocabulary(
    folders: list[Path],
    out: Path,
    branching: int = 10,
    depth: int = 5,
    max_images: int = 0,
    seed: int = 1,
) -> dict[str, Any]:
    """Trains on ORB features (the run's default ORB settings) of the folders' images and
    writes `out` atomically. Returns what was done, for the CLI to print."""
    from semnav import _core

    images = collect_images(folders, max_images)
    orb = _core.OrbConfig()
    for key, value in OrbSettings().model_dump().items():
        setattr(orb, key, value)
    start = time.perf_counter()
    try:
        vocabulary = _core.Vocabulary.train(
            [str(p) for p in images], orb, branching, depth, 10, seed
        )
    except ValueError as error:
        raise SourceError(str(error)) from None
    train_s = time.perf_counter() - start
    out.parent.mkdir(parents=True, exist_ok=True)
    vocabulary.save(str(out))
    start = time.perf_counter()
    _core.Vocabulary.load(str(out))
    return {
        "images": len(images),
        "words": vocabulary.num_words,
        "branching": branching,
        "depth": depth,
        "train_s": round(train_s, 1),
        "load_ms": round(1000 * (time.perf_counter() - start), 1),
        "bytes": out.stat().st_size,
        "fingerprint": f"{vocabulary.fingerprint:016x}",
    }
