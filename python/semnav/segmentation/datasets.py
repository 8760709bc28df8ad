"""Segmentation data sets as numpy samples (image uint8 HxWx3, label uint8 HxW with 255 =
ignored). Readers for CamVid (shared data), NYUv2 labelled .mat, SUN RGB-D, ADE20K and
Cityscapes folder layouts. Every reader checks its files up front and names what is missing."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semnav.errors import ConfigError, SourceError
from semnav.segmentation.classes import UNCLASSIFIED, ClassTable


@dataclass(frozen=True)
class Sample:
    name: str
    image: np.ndarray
    label: np.ndarray


def read_image(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))
    except FileNotFoundError:
        raise SourceError(f"{path}: image not found") from None
    except (UnidentifiedImageError, OSError) as error:
        raise SourceError(f"{path}: not a readable image ({error})") from None


def read_label(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            label = np.asarray(im)
    except FileNotFoundError:
        raise SourceError(f"{path}: label image not found") from None
    except (UnidentifiedImageError, OSError) as error:
        raise SourceError(f"{path}: not a readable label image ({error})") from None
    if label.ndim != 2:
        raise SourceError(f"{path}: label image must have one channel, found shape {label.shape}")
    return label


class PairedFolderDataset:
    """Images and label images paired by name; subclasses list the pairs."""

    def __init__(self, pairs: list[tuple[Path, Path]], classes: ClassTable, name: str) -> None:
        if not pairs:
            raise SourceError(f"{name}: no images found")
        missing = [label for _, label in pairs if not label.is_file()]
        if missing:
            raise SourceError(f"{name}: {len(missing)} image(s) have no label, e.g. {missing[0]}")
        self.pairs = pairs
        self.classes = classes

    def __len__(self) -> int:
        return len(self.pairs)

    def raw_label(self, label: np.ndarray) -> np.ndarray:
        return self.classes.remap_ignored(label)

    def __getitem__(self, index: int) -> Sample:
        image_path, label_path = self.pairs[index]
        image, label = read_image(image_path), read_label(label_path)
        if image.shape[:2] != label.shape:
            raise SourceError(
                f"{label_path}: label is {label.shape[::-1]}, image is {image.shape[1::-1]}"
            )
        return Sample(image_path.stem, image, self.raw_label(label))


class CamVid(PairedFolderDataset):
    """`root/{train,val}/images/<name>.jpg` with `labels/<name>.png` (ids 0-10, 11 void)."""

    def __init__(self, root: str | Path, split: str, classes: ClassTable) -> None:
        folder = Path(root) / split
        if not (folder / "images").is_dir():
            raise SourceError(f"{folder}: no images/ folder (expected a CamVid split)")
        images = sorted(
            p for p in (folder / "images").iterdir() if p.suffix.lower() in (".jpg", ".png")
        )
        super().__init__(
            [(p, folder / "labels" / f"{p.stem}.png") for p in images], classes, str(folder)
        )


class Ade20k(PairedFolderDataset):
    """ADEChallengeData2016: `images/{training,validation}/*.jpg`, `annotations/.../*.png`,
    0 = other (ignored), class k stored as k."""

    def __init__(self, root: str | Path, split: str, classes: ClassTable) -> None:
        root = Path(root)
        images_dir = root / "images" / split
        if not images_dir.is_dir():
            raise SourceError(f"{images_dir}: not found (expected ADEChallengeData2016 layout)")
        images = sorted(images_dir.glob("*.jpg"))
        super().__init__(
            [(p, root / "annotations" / split / f"{p.stem}.png") for p in images],
            classes,
            str(root),
        )

    def raw_label(self, label: np.ndarray) -> np.ndarray:
        shifted = label.astype(np.int32) - 1  # 0 (other) -> -1 -> ignored
        out = np.where((shifted >= 0) & (shifted < self.classes.num_classes), shifted, UNCLASSIFIED)
        return out.astype(np.uint8)


# Cityscapes labelId -> trainId (the 19 evaluated classes); everything else is ignored.
CITYSCAPES_TRAIN_IDS = {
    7: 0,
    8: 1,
    11: 2,
    12: 3,
    13: 4,
    17: 5,
    19: 6,
    20: 7,
    21: 8,
    22: 9,
    23: 10,
    24: 11,
    25: 12,
    26: 13,
    27: 14,
    28: 15,
    31: 16,
    32: 17,
    33: 18,
}


class Cityscapes(PairedFolderDataset):
    """`leftImg8bit/<split>/<city>/*_leftImg8bit.png` with
    `gtFine/<split>/<city>/*_gtFine_labelIds.png`, mapped to the 19 train ids."""

    def __init__(self, root: str | Path, split: str, classes: ClassTable) -> None:
        root = Path(root)
        images_dir = root / "leftImg8bit" / split
        if not images_dir.is_dir():
            raise SourceError(f"{images_dir}: not found (expected the Cityscapes layout)")
        pairs = []
        for p in sorted(images_dir.glob("*/*_leftImg8bit.png")):
            stem = p.name[: -len("_leftImg8bit.png")]
            pairs.append(
                (p, root / "gtFine" / split / p.parent.name / f"{stem}_gtFine_labelIds.png")
            )
        super().__init__(pairs, classes, str(root))
        self.lookup = np.full(256, UNCLASSIFIED, dtype=np.uint8)
        for label_id, train_id in CITYSCAPES_TRAIN_IDS.items():
            self.lookup[label_id] = train_id

    def raw_label(self, label: np.ndarray) -> np.ndarray:
        train_ids = self.lookup[label]
        train_ids[train_ids >= self.classes.num_classes] = UNCLASSIFIED  # a smaller class table
        return train_ids


class SunRgbd:
    """SUN RGB-D scene folders: `<scene>/image/<name>.jpg` and `<scene>/seg.mat` holding
    `seglabel` (0 = unlabelled, k = class k)."""

    def __init__(self, root: str | Path, classes: ClassTable) -> None:
        root = Path(root)
        if not root.is_dir():
            raise SourceError(f"{root}: SUN RGB-D folder not found")
        self.scenes = sorted(p.parent for p in root.rglob("image") if p.is_dir())
        if not self.scenes:
            raise SourceError(f"{root}: no <scene>/image/ folders (expected the SUN RGB-D layout)")
        missing = [s for s in self.scenes if not (s / "seg.mat").is_file()]
        if missing:
            raise SourceError(f"{root}: {len(missing)} scene(s) have no seg.mat, e.g. {missing[0]}")
        self.classes = classes

    def __len__(self) -> int:
        return len(self.scenes)

    def __getitem__(self, index: int) -> Sample:
        from scipy.io import loadmat

        scene = self.scenes[index]
        images = sorted((scene / "image").glob("*.jpg"))
        if not images:
            raise SourceError(f"{scene / 'image'}: no .jpg image")
        image = read_image(images[0])
        try:
            seg = loadmat(scene / "seg.mat")["seglabel"]
        except (KeyError, ValueError, OSError) as error:
            raise SourceError(f"{scene / 'seg.mat'}: no readable 'seglabel' ({error})") from None
        if seg.shape != image.shape[:2]:
            raise SourceError(
                f"{scene / 'seg.mat'}: seglabel is {seg.shape}, image is {image.shape[:2]}"
            )
        shifted = seg.astype(np.int32) - 1
        label = np.where(
            (shifted >= 0) & (shifted < self.classes.num_classes), shifted, UNCLASSIFIED
        ).astype(np.uint8)
        return Sample(scene.name, image, label)


class NyuV2Labelled:
    """`nyu_depth_v2_labeled.mat` (MATLAB v7.3 / HDF5): `images` (N, 3, W, H) and `labels`
    (N, W, H), 0 = unlabelled, k = class k; `indices` picks a split."""

    def __init__(
        self, path: str | Path, classes: ClassTable, indices: list[int] | None = None
    ) -> None:
        import h5py

        self.path = Path(path)
        if not self.path.is_file():
            raise SourceError(f"{self.path}: NYUv2 .mat file not found")
        try:
            self.file = h5py.File(self.path, "r")
        except OSError as error:
            raise SourceError(f"{self.path}: not an HDF5 (MATLAB v7.3) file ({error})") from None
        for key in ("images", "labels"):
            if key not in self.file:
                raise SourceError(f"{self.path}: has no '{key}' dataset")
        count = self.file["images"].shape[0]
        if self.file["labels"].shape[0] != count:
            raise SourceError(
                f"{self.path}: {count} images but {self.file['labels'].shape[0]} label maps"
            )
        self.indices = list(range(count)) if indices is None else indices
        self.classes = classes

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, index: int) -> Sample:
        i = self.indices[index]
        image = np.ascontiguousarray(np.transpose(self.file["images"][i], (2, 1, 0))).astype(
            np.uint8
        )
        raw = (
            np.ascontiguousarray(np.transpose(self.file["labels"][i], (1, 0))).astype(np.int32) - 1
        )
        label = np.where((raw >= 0) & (raw < self.classes.num_classes), raw, UNCLASSIFIED).astype(
            np.uint8
        )
        return Sample(f"nyu-{i:04d}", image, label)


class Subset:
    """The samples of `dataset` at `indices`."""

    def __init__(self, dataset, indices: list[int]) -> None:
        if not indices:
            raise SourceError("data set split is empty")
        self.dataset, self.indices = dataset, indices
        self.classes = dataset.classes

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, index: int) -> Sample:
        return self.dataset[self.indices[index]]


DATASETS = ("camvid", "ade20k", "cityscapes", "sunrgbd", "nyuv2")
HOLD_OUT_EVERY = 10  # SUN RGB-D and NYUv2 ship no split here: every 10th sample validates


def train_and_val(kind: str, root: str | Path, classes: ClassTable):
    """(training, validation) sets of a data set layout: the published splits where the layout
    has them (CamVid train/val, ADE20K training/validation, Cityscapes train/val), otherwise a
    fixed hold-out of every HOLD_OUT_EVERY-th sample."""
    if kind == "camvid":
        return CamVid(root, "train", classes), CamVid(root, "val", classes)
    if kind == "ade20k":
        return Ade20k(root, "training", classes), Ade20k(root, "validation", classes)
    if kind == "cityscapes":
        return Cityscapes(root, "train", classes), Cityscapes(root, "val", classes)
    if kind in ("sunrgbd", "nyuv2"):
        full = SunRgbd(root, classes) if kind == "sunrgbd" else NyuV2Labelled(root, classes)
        if len(full) < 2:
            raise SourceError(f"{root}: {len(full)} sample(s), need two to hold one out")
        every = min(HOLD_OUT_EVERY, len(full))
        val = [i for i in range(len(full)) if i % every == every - 1]
        train = [i for i in range(len(full)) if i % every != every - 1]
        return Subset(full, train), Subset(full, val)
    raise ConfigError(f"unknown data set '{kind}' (one of {', '.join(DATASETS)})")


SEQUENCE_LAYOUTS = ("camvid", "cityscapes")  # names begin with the sequence (city) they are from


def sequence_of(name: str) -> str:
    """The sequence an image is from: CamVid names begin with it (0016E5_07965), Cityscapes
    names with the city (aachen_000000_000019)."""
    return name.split("_", 1)[0]


class _Concat:
    """Samples of several sets, one after another, picked by image name."""

    def __init__(self, parts: list, keep) -> None:
        self.items = [
            (part, i)
            for part in parts
            for i, (image, _) in enumerate(part.pairs)
            if keep(sequence_of(image.stem))
        ]
        self.classes = parts[0].classes

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, index: int) -> Sample:
        part, i = self.items[index]
        return part[i]


def split_by_sequence(kind: str, root: str | Path, classes: ClassTable, held_out: list[str]):
    """(training, held-out) sets: every image of the layout's train and val folders whose
    sequence is not in `held_out`, and every image whose sequence is. Measures a model on
    streets it has never seen (CamVid's val folder is frames of a training sequence)."""
    if kind not in SEQUENCE_LAYOUTS:
        raise ConfigError(
            f"--hold-out: data set '{kind}' has no sequences in its image names "
            f"(only {', '.join(SEQUENCE_LAYOUTS)})"
        )
    held = set(held_out)
    parts = list(train_and_val(kind, root, classes))  # both folders, pooled
    found = {sequence_of(image.stem) for part in parts for image, _ in part.pairs}
    unknown = sorted(held - found)
    if unknown:
        raise ConfigError(
            f"--hold-out {','.join(unknown)}: no such sequence in {root} "
            f"(it has {', '.join(sorted(found))})"
        )
    if held >= found:
        raise ConfigError(f"--hold-out {','.join(sorted(held))}: leaves nothing to train on")
    train = _Concat(parts, lambda sequence: sequence not in held)
    return train, _Concat(parts, lambda sequence: sequence in held)


def enet_class_weights(dataset, num_classes: int, c: float = 1.02) -> np.ndarray:
    """ENet's class weighting w = 1 / ln(c + p), p the class's share of labelled pixels."""
    counts = np.zeros(num_classes, dtype=np.int64)
    for i in range(len(dataset)):
        label = dataset[i].label
        counts += np.bincount(label[label < num_classes].ravel(), minlength=num_classes)[
            :num_classes
        ]
    p = counts / max(counts.sum(), 1)
    return (1.0 / np.log(c + p)).astype(np.float32)
