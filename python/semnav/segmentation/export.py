"""ONNX export of a training checkpoint, checked against PyTorch."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np

from semnav.errors import ConfigError, SourceError
from semnav.segmentation.segmenter import METADATA_CLASSES, METADATA_HELD_OUT

MIN_INPUT = 16  # px; the network downsamples by 8, so smaller inputs leave no feature map


def load_checkpoint(path: str | Path):
    """(model in eval mode, checkpoint dict)."""
    import torch

    from semnav.segmentation.model import ENET_CHANNELS, ENetS

    path = Path(path)
    if not path.is_file():
        raise SourceError(f"{path}: checkpoint not found")
    if path.suffix == ".onnx":
        raise SourceError(f"{path}: an ONNX model, not a training checkpoint (.pt)")
    try:
        # weights_only: a checkpoint is data; a pickle from elsewhere must not run code.
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
        channels = tuple(checkpoint.get("channels", ENET_CHANNELS))  # older checkpoints: ENet's
        model = ENetS(
            len(checkpoint["classes"]),
            checkpoint["repeated_stages"],
            channels=channels,
            instance_norm=bool(checkpoint.get("instance_norm", False)),
        )
        model.load_state_dict(checkpoint["model"])
    except Exception as error:  # noqa: BLE001 - pickle, zip and torch each raise their own
        first = str(error).strip().splitlines()[0][:200] if str(error).strip() else ""
        raise SourceError(
            f"{path}: not a semnav segmentation checkpoint ({type(error).__name__}: {first})"
        ) from None
    return model.eval(), checkpoint


class _Deployable:
    """Normalisation + network + labels/confidence head, as one module for export."""

    @staticmethod
    def build(model, export_form: bool = True):
        """`export_form`: PReLUs in the form ONNX Runtime runs fast (the same function); the
        agreement check compares against the model as trained (False)."""
        import torch
        from torch import nn

        from semnav.segmentation.model import LabelsAndConfidence, for_export
        from semnav.segmentation.train import IMAGE_MEAN, IMAGE_STD

        class Deployable(nn.Module):
            def __init__(self) -> None:
                super().__init__()
                network = for_export(copy.deepcopy(model)) if export_form else model
                self.head = LabelsAndConfidence(network)
                self.register_buffer("mean", torch.tensor(IMAGE_MEAN).view(1, 3, 1, 1))
                self.register_buffer("std", torch.tensor(IMAGE_STD).view(1, 3, 1, 1))

            def forward(self, image: torch.Tensor):
                return self.head((image - self.mean) / self.std)

        return Deployable().eval()


def export_onnx(
    checkpoint: str | Path, out: str | Path, height: int = 472, width: int = 472
) -> Path:
    """Writes a static 1x3xHxW model with outputs `labels` (uint8) and `confidence`."""
    import onnx
    import torch

    from semnav.segmentation.model import count_flops, count_parameters

    if height < MIN_INPUT or width < MIN_INPUT or height % 8 or width % 8:
        raise ConfigError(
            f"--height {height} --width {width}: both must be multiples of 8, at least "
            f"{MIN_INPUT} (the network downsamples by 8)"
        )
    model, ckpt = load_checkpoint(checkpoint)
    deployable = _Deployable.build(model)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".onnx.tmp")
    torch.onnx.export(
        deployable,
        torch.zeros(1, 3, height, width),
        str(tmp),
        input_names=["image"],
        output_names=["labels", "confidence"],
        dynamo=True,
        external_data=False,
    )
    proto = onnx.load(str(tmp))
    for key, value in {
        METADATA_CLASSES: json.dumps(ckpt["classes"]),
        "semnav.class_table": ckpt.get("class_table", ""),
        "semnav.repeated_stages": str(ckpt["repeated_stages"]),
        "semnav.channels": json.dumps(list(ckpt.get("channels", [16, 64, 128]))),
        "semnav.instance_norm": str(bool(ckpt.get("instance_norm", False))).lower(),
        # This checkpoint's own epoch, not the best over epochs (with --hold-out that best was
        # picked on the held-out sequence).
        "semnav.validation_miou": f"{ckpt.get('val_miou', ckpt.get('best_miou', float('nan'))):.4f}",
        "semnav.parameters": str(count_parameters(model)),
        "semnav.gflops": f"{count_flops(model, height, width) / 1e9:.2f}",
        METADATA_HELD_OUT: json.dumps(list(ckpt.get("config", {}).get("hold_out", []))),
    }.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(proto, str(tmp))
    tmp.replace(out)
    return out


def agreement(checkpoint: str | Path, onnx_model: str | Path, images: list[np.ndarray]) -> float:
    """Fraction of pixels where ONNX Runtime and PyTorch give the same label."""
    import torch

    from semnav.segmentation.segmenter import OnnxSegmenter

    model, _ = load_checkpoint(checkpoint)
    deployable = _Deployable.build(model, export_form=False)
    segmenter = OnnxSegmenter(onnx_model)
    same = total = 0
    for image in images:
        from semnav.segmentation.augment import resize

        small, _ = resize(image, None, segmenter.width, segmenter.height)
        ours, _ = segmenter._run(small)
        with torch.no_grad():
            x = torch.from_numpy(small.astype(np.float32) / 255.0).permute(2, 0, 1)[None]
            theirs = deployable(x)[0][0].numpy()
        same += int((ours == theirs).sum())
        total += ours.size
    return same / max(total, 1)
