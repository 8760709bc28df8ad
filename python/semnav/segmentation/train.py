"""Resumable training of the segmentation network (CPU or CUDA; multi-GPU with torchrun).

    semnav train-seg --data ../shared/data/camvid --out runs/camvid
    torchrun --nproc-per-node 4 -m semnav.cli train-seg ...   # DistributedDataParallel

Checkpoints (`last.pt` every epoch, `best.pt` on the best validation mIoU) hold model,
optimiser, epoch and random state, so a stopped run continues where it was with `--resume`
(the default). Learning rate follows the poly schedule lr (1 - it / its)^0.9.

With `teacher` (a wider network's checkpoint), the loss is Hinton et al.'s distillation:
(1 - w) * cross-entropy + w * T^2 * KL(softmax(teacher / T) || softmax(student / T)) per pixel,
so the small network learns the teacher's soft class scores as well as the labels.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from semnav.errors import ConfigError, SourceError
from semnav.segmentation.augment import Augmentation, augment, resize
from semnav.segmentation.classes import UNCLASSIFIED, load_class_table
from semnav.segmentation.datasets import enet_class_weights, split_by_sequence, train_and_val
from semnav.segmentation.metrics import ConfusionMatrix

IMAGE_MEAN = (0.485, 0.456, 0.406)
IMAGE_STD = (0.229, 0.224, 0.225)


class TrainConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    data: Path
    out: Path
    dataset: Literal["camvid", "ade20k", "cityscapes", "sunrgbd", "nyuv2"] = "camvid"
    class_table: str = "camvid"
    epochs: int = Field(default=300, ge=1)
    batch_size: int = Field(default=8, ge=1)
    learning_rate: float = Field(default=5e-4, gt=0)
    weight_decay: float = Field(default=2e-4, ge=0)
    crop: tuple[int, int] = (360, 480)  # height, width; multiples of 8
    base_scale: float = Field(default=1.0, gt=0)  # train and validate at this scale of the data
    repeated_stages: int = Field(default=3, ge=0)
    channels: tuple[int, int, int] = (16, 64, 128)  # initial block, stage 1, stages 2-5 (ENet's)
    instance_norm: bool = False  # IBN-a in the shallow layers (model.InstanceBatchNorm)
    seed: int = 0
    device: str = "auto"
    workers: int = Field(default=2, ge=0)
    max_train_images: int | None = None  # for quick runs and tests
    # Sequences trained on by no image and validated on instead of the val folder (CamVid:
    # 0001TP, 0006R0, 0016E5): an estimate of how the model does on unseen streets.
    hold_out: tuple[str, ...] = ()
    scale_range: tuple[float, float] = (0.75, 1.5)  # random scale on top of base_scale
    strong_augmentation: bool = False  # rotation, white balance, gamma, blur, noise
    rare_crop: float = Field(default=0.0, ge=0, le=1)  # crops centred on a rare class's pixel
    teacher: Path | None = None  # a checkpoint (or run folder: its last.pt) to distil from
    distill_weight: float = Field(default=0.5, ge=0, lt=1)  # the teacher's share of the loss
    distill_temperature: float = Field(default=2.0, gt=0)  # T: softens both score maps

    @model_validator(mode="after")
    def _scale_range_ordered(self) -> TrainConfig:
        low, high = self.scale_range
        if not 0 < low <= high:
            raise ValueError(f"scale range {low}-{high}: need 0 < low <= high")
        return self


def _dist():
    import torch.distributed as dist

    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group(
            "nccl" if os.environ.get("SEMNAV_DDP_BACKEND", "") != "gloo" else "gloo"
        )
    rank = dist.get_rank() if world > 1 else 0
    return world, rank


class _TorchSet:
    def __init__(
        self, dataset, config: TrainConfig, train: bool, rare: tuple[int, ...] = ()
    ) -> None:
        self.dataset, self.config, self.train = dataset, config, train
        self.epoch = 0
        self.augmentation = Augmentation(
            scale_range=tuple(config.scale_range),
            strong=config.strong_augmentation,
            rare_crop=config.rare_crop,
            rare=rare,
        )

    def __len__(self) -> int:
        n = len(self.dataset)
        return (
            min(n, self.config.max_train_images)
            if self.train and self.config.max_train_images
            else n
        )

    def __getitem__(self, index: int):
        import torch

        sample = self.dataset[index]
        if self.train:
            rng = np.random.default_rng((self.config.seed, self.epoch, index))
            image, label = augment(
                sample.image,
                sample.label,
                tuple(self.config.crop),
                rng,
                self.config.base_scale,
                self.augmentation,
            )
        else:
            h, w = sample.label.shape
            th = max(8, round(h * self.config.base_scale / 8) * 8)
            tw = max(8, round(w * self.config.base_scale / 8) * 8)
            image, label = resize(sample.image, sample.label, tw, th)
        x = torch.from_numpy(image.astype(np.float32) / 255.0).permute(2, 0, 1)
        x = (x - torch.tensor(IMAGE_MEAN).view(3, 1, 1)) / torch.tensor(IMAGE_STD).view(3, 1, 1)
        return x, torch.from_numpy(label.astype(np.int64))


RARE_SHARE = 0.02  # classes under 2 % of labelled pixels (CamVid: pole, sign, pedestrian, ...)


def rare_classes(weights: np.ndarray, c: float = 1.02) -> tuple[int, ...]:
    """Classes whose share of labelled pixels is under RARE_SHARE, read back from ENet's
    weights w = 1 / ln(c + p)."""
    shares = np.exp(1.0 / weights.astype(np.float64)) - c
    return tuple(int(k) for k in np.nonzero(shares < RARE_SHARE)[0])


# What a run was trained on and how: resuming with other values would mix two runs (and a
# held-out sequence the first half trained on would be reported as never seen).
RUN_IDENTITY = ("dataset", "class_table", "hold_out", "scale_range", "strong_augmentation",
                "rare_crop", "crop", "base_scale", "channels", "repeated_stages",
                "instance_norm")  # fmt: skip
# Compared only for a distilled run; the teacher itself by its file's digest, not its path (a
# device call's folder may be spelled differently the next time).
DISTILL_IDENTITY = ("distill_weight", "distill_temperature")


def _check_same_run(
    path: Path,
    saved: dict,
    config: TrainConfig,
    teacher_digest: str | None,
    saved_digest: str | None,
) -> None:
    current = json.loads(config.model_dump_json())
    defaults = json.loads(TrainConfig(data=config.data, out=config.out).model_dump_json())
    if teacher_digest != saved_digest:
        was = "without a teacher" if saved_digest is None else "with another teacher file"
        now = f"--teacher {config.teacher}" if config.teacher is not None else "no --teacher"
        raise ConfigError(
            f"{path}: this run was trained {was}, not with {now}; continue it with its own "
            "teacher, or start afresh (--no-resume, or another --out)"
        )
    for key in RUN_IDENTITY + (DISTILL_IDENTITY if teacher_digest is not None else ()):
        was = saved.get(key, defaults[key])  # older checkpoints lack the newer settings
        if was != current[key]:
            raise ConfigError(
                f"{path}: this run was trained with {key} = {was}, not {current[key]}; "
                "continue it with its own settings, or start afresh (--no-resume, or another --out)"
            )


def distillation_loss(student, teacher, temperature: float):
    """T^2 * KL(softmax(teacher / T) || softmax(student / T)), summed over classes and averaged
    over pixels (Hinton et al. 2015; T^2 keeps the gradient's size independent of T)."""
    import torch.nn.functional as F

    taught = F.softmax(teacher / temperature, dim=1)
    learnt = F.log_softmax(student / temperature, dim=1)
    per_pixel = F.kl_div(learnt, taught, reduction="none").sum(dim=1)
    return temperature**2 * per_pixel.mean()


def load_teacher(config: TrainConfig, classes, device):
    """(the teacher network, frozen in eval mode; its file's digest). Refused when its classes
    differ, or when it was not trained with this run's data set and hold-out: a teacher that saw
    a held-out sequence would teach it to the student, and one that held out a sequence the
    student validates on with the val folder pooled into training has seen that folder."""
    import hashlib

    from semnav.segmentation.export import load_checkpoint

    assert config.teacher is not None
    path = config.teacher / "last.pt" if config.teacher.is_dir() else config.teacher
    model, checkpoint = load_checkpoint(path)
    if list(checkpoint["classes"]) != list(classes.classes):
        raise ConfigError(
            f"{path}: the teacher's classes {checkpoint['classes']} are not the class table "
            f"{classes.name}'s {classes.classes}"
        )
    taught = checkpoint.get("config", {})
    leaked = sorted(set(config.hold_out) - set(taught.get("hold_out", ())))
    if leaked:
        raise ConfigError(
            f"{path}: the teacher trained on {', '.join(leaked)}, which this run holds out; "
            "distilling it would teach the student the held-out sequence (train the teacher "
            "with the same --hold-out)"
        )
    if (
        sorted(taught.get("hold_out", ())) != sorted(config.hold_out)
        or taught.get("dataset", "camvid") != config.dataset
    ):
        raise ConfigError(
            f"{path}: the teacher was trained on {taught.get('dataset', 'camvid')} with hold_out "
            f"{list(taught.get('hold_out', []))}, this run on {config.dataset} with "
            f"{list(config.hold_out)}: its training images would include this run's validation "
            "images; train both with the same --hold-out"
        )
    for parameter in model.parameters():
        parameter.requires_grad_(False)
    return model.to(device), hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def evaluate(model, loader, num_classes: int, device) -> tuple[float, float]:
    import torch

    confusion = ConfusionMatrix(num_classes)
    model.eval()
    with torch.no_grad():
        for x, y in loader:
            prediction = model(x.to(device)).argmax(1).cpu().numpy().astype(np.uint8)
            truth = y.numpy()
            truth = np.where(truth == UNCLASSIFIED, UNCLASSIFIED, truth).astype(np.uint8)
            confusion.update(truth, prediction)
    model.train()
    m = confusion.metrics()
    return m.mean_iou, m.pixel_accuracy


def train(
    config: TrainConfig, resume: bool = True, progress: Callable[[dict], None] | None = None
) -> dict:
    """Trains (or continues) and returns the last epoch's record."""
    import torch
    from torch import nn

    from semnav.segmentation.model import ENetS

    world, rank = _dist()
    torch.manual_seed(config.seed)
    if config.device == "auto":
        device = torch.device(
            f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}" if torch.cuda.is_available() else "cpu"
        )
    else:
        device = torch.device(config.device)
    classes = load_class_table(config.class_table)
    train_set, val_set = (
        split_by_sequence(config.dataset, config.data, classes, list(config.hold_out))
        if config.hold_out
        else train_and_val(config.dataset, config.data, classes)
    )
    # The teacher is checked before anything is written: a refused run leaves no folder behind.
    teacher, teacher_digest = (
        load_teacher(config, classes, device) if config.teacher is not None else (None, None)
    )
    out = config.out
    out.mkdir(parents=True, exist_ok=True)
    weights_path = out / "class_weights.json"
    last = out / "last.pt"
    # Reused only by the run that wrote them (a resume): a fresh run in the folder of a refused
    # or deleted one computes its own, from its own training set.
    if resume and last.is_file() and weights_path.is_file():
        weights = np.array(json.loads(weights_path.read_text()), dtype=np.float32)
    else:
        weights = enet_class_weights(train_set, classes.num_classes)
        if rank == 0:
            weights_path.write_text(json.dumps(weights.tolist()))

    model = ENetS(
        classes.num_classes,
        config.repeated_stages,
        channels=config.channels,
        instance_norm=config.instance_norm,
    ).to(device)
    optimizer = torch.optim.Adam(
        model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    start_epoch, best = 0, -1.0
    if resume and last.is_file():
        try:
            checkpoint = torch.load(last, map_location=device, weights_only=True)
            _check_same_run(
                last,
                checkpoint.get("config", {}),
                config,
                teacher_digest,
                checkpoint.get("teacher_digest"),
            )
            model.load_state_dict(checkpoint["model"])
            optimizer.load_state_dict(checkpoint["optimizer"])
            start_epoch, best = checkpoint["epoch"] + 1, checkpoint.get("best_miou", -1.0)
        except ConfigError:
            raise
        except Exception as error:  # noqa: BLE001 - pickle, zip and torch each raise their own
            raise SourceError(
                f"{last}: cannot resume from this checkpoint ({type(error).__name__}); "
                "delete it or pass --no-resume to start afresh"
            ) from None
    net = nn.parallel.DistributedDataParallel(model) if world > 1 else model

    train_torch = _TorchSet(train_set, config, True, rare_classes(weights))
    sampler = (
        torch.utils.data.DistributedSampler(train_torch, shuffle=True, seed=config.seed)
        if world > 1
        else None
    )
    generator = torch.Generator().manual_seed(config.seed)
    loader = torch.utils.data.DataLoader(
        train_torch,
        batch_size=config.batch_size,
        shuffle=sampler is None,
        sampler=sampler,
        num_workers=config.workers,
        drop_last=True,
        generator=generator,
        persistent_workers=False,
    )
    val_loader = torch.utils.data.DataLoader(
        _TorchSet(val_set, config, False), batch_size=1, num_workers=config.workers
    )
    criterion = nn.CrossEntropyLoss(
        weight=torch.from_numpy(weights).to(device), ignore_index=UNCLASSIFIED
    )
    iterations = config.epochs * max(1, len(loader))
    record: dict = {}
    for epoch in range(start_epoch, config.epochs):
        train_torch.epoch = epoch
        if sampler is not None:
            sampler.set_epoch(epoch)
        start, losses = time.perf_counter(), []
        for step, (x, y) in enumerate(loader):
            it = epoch * len(loader) + step
            for group in optimizer.param_groups:
                group["lr"] = config.learning_rate * (1 - it / iterations) ** 0.9
            x = x.to(device)
            logits = net(x)
            loss = criterion(logits, y.to(device))
            if teacher is not None:
                with torch.no_grad():
                    taught = teacher(x)
                w = config.distill_weight
                loss = (1 - w) * loss + w * distillation_loss(
                    logits, taught, config.distill_temperature
                )
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
        record = {
            "epoch": epoch,
            "loss": float(np.mean(losses)) if losses else float("nan"),
            "lr": optimizer.param_groups[0]["lr"],
            "seconds": time.perf_counter() - start,
        }
        if rank == 0:
            miou, accuracy = evaluate(model, val_loader, classes.num_classes, device)
            record.update(val_miou=miou, val_pixel_accuracy=accuracy)
            checkpoint = {
                "model": model.state_dict(),
                "optimizer": optimizer.state_dict(),
                "epoch": epoch,
                "best_miou": max(best, miou),
                "val_miou": miou,  # this epoch's (the held-out split's, with --hold-out)
                "classes": classes.classes,
                "class_table": classes.name,
                "repeated_stages": config.repeated_stages,
                "channels": list(config.channels),
                "instance_norm": config.instance_norm,
                "config": json.loads(config.model_dump_json()),
                "teacher_digest": teacher_digest,
            }
            tmp = out / "last.pt.tmp"
            torch.save(checkpoint, tmp)
            tmp.replace(last)
            if miou > best:
                best = miou
                torch.save(checkpoint, out / "best.pt.tmp")
                (out / "best.pt.tmp").replace(out / "best.pt")
            with open(out / "train_log.jsonl", "a") as log:
                log.write(json.dumps(record) + "\n")
            if progress:
                progress(record)
    return record
