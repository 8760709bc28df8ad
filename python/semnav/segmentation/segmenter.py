"""ONNX Runtime inference: `OnnxSegmenter` labels SLAM frames (no torch needed).

The model takes a static 1x3xHxW float32 RGB image in [0, 1] (normalisation is inside the
graph) and returns class ids (uint8) and softmax confidence (float32). For 640x480 frames and a
472x472 model (the paper's set-up) the centre crop is segmented and pixels outside it are
UNCLASSIFIED with confidence 0.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from semnav.errors import ConfigError, SourceError
from semnav.segmentation.classes import UNCLASSIFIED, ClassTable

METADATA_CLASSES = "semnav.classes"
# Sequences no training image came from (JSON list; empty: trained on the train folder).
METADATA_HELD_OUT = "semnav.held_out"


class OnnxSegmenter:
    def __init__(
        self,
        model_path: str | Path,
        classes: ClassTable | None = None,
        threads: int = 2,
        providers: list[str] | None = None,
    ) -> None:
        import onnxruntime as ort

        path = Path(model_path)
        if not path.is_file():
            raise SourceError(f"{path}: segmentation model not found")
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        # Tiny activations decaying towards zero otherwise run through the slow denormal path.
        options.add_session_config_entry("session.set_denormal_as_zero", "1")
        # Idle worker threads must not spin on the core tracking or mapping needs.
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        options.add_session_config_entry("session.inter_op.allow_spinning", "0")
        if providers is None:  # GPU providers first when this build has them
            preferred = [
                "TensorrtExecutionProvider",
                "CUDAExecutionProvider",
                "CPUExecutionProvider",
            ]
            providers = [p for p in preferred if p in ort.get_available_providers()]
        try:
            self.session = ort.InferenceSession(str(path), options, providers=providers)
        except Exception as error:  # onnxruntime raises its own exception types
            raise SourceError(f"{path}: not a loadable ONNX model ({error})") from None
        inputs = self.session.get_inputs()
        if (
            len(inputs) != 1
            or len(inputs[0].shape) != 4
            or not all(isinstance(d, int) for d in inputs[0].shape)
        ):
            raise SourceError(f"{path}: expected one static 1x3xHxW input")
        _, channels, self.height, self.width = inputs[0].shape
        if channels != 3:
            raise SourceError(f"{path}: model input has {channels} channels, expected 3")
        outputs = [o.name for o in self.session.get_outputs()]
        if outputs[:2] != ["labels", "confidence"]:
            raise SourceError(
                f"{path}: expected outputs 'labels' and 'confidence', found {outputs}"
            )
        meta = self.session.get_modelmeta().custom_metadata_map
        if METADATA_CLASSES not in meta:
            raise SourceError(f"{path}: no '{METADATA_CLASSES}' metadata (not exported by semnav)")
        self.class_names: list[str] = json.loads(meta[METADATA_CLASSES])
        try:
            held_out = json.loads(meta.get(METADATA_HELD_OUT, "[]"))
        except json.JSONDecodeError:
            held_out = None
        if not isinstance(held_out, list) or not all(isinstance(s, str) for s in held_out):
            raise SourceError(f"{path}: '{METADATA_HELD_OUT}' metadata is not a list of sequences")
        self.held_out: list[str] = held_out
        if classes is not None and classes.classes != self.class_names:
            raise ConfigError(
                f"{path}: model classes {self.class_names} do not match the class table "
                f"'{classes.name}' {classes.classes}"
            )

    @property
    def input_size(self) -> tuple[int, int]:
        """(width, height) the network runs at."""
        return self.width, self.height

    def _run(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = (rgb.astype(np.float32) / 255.0).transpose(2, 0, 1)[None]
        labels, confidence = self.session.run(
            ["labels", "confidence"], {self.session.get_inputs()[0].name: x}
        )
        return labels[0].astype(np.uint8), confidence[0].astype(np.float32)

    def segment(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Labels (uint8) and confidence (float32) at the frame's size: the centred network-
        sized crop is segmented, the rest is UNCLASSIFIED."""
        if (
            not isinstance(rgb, np.ndarray)
            or rgb.dtype != np.uint8
            or rgb.ndim != 3
            or rgb.shape[2] != 3
        ):
            raise SourceError(
                f"segmenter: expected an RGB uint8 (H, W, 3) image, got "
                f"{getattr(rgb, 'dtype', type(rgb))} {getattr(rgb, 'shape', '')}"
            )
        h, w = rgb.shape[:2]
        if h < self.height or w < self.width:
            raise SourceError(
                f"segmenter: image {w}x{h} is smaller than the model input {self.width}x{self.height}"
            )
        y0, x0 = (h - self.height) // 2, (w - self.width) // 2
        crop = np.ascontiguousarray(rgb[y0 : y0 + self.height, x0 : x0 + self.width])
        crop_labels, crop_confidence = self._run(crop)
        labels = np.full((h, w), UNCLASSIFIED, dtype=np.uint8)
        confidence = np.zeros((h, w), dtype=np.float32)
        labels[y0 : y0 + self.height, x0 : x0 + self.width] = crop_labels
        confidence[y0 : y0 + self.height, x0 : x0 + self.width] = crop_confidence
        return labels, confidence

    def segment_resized(self, rgb: np.ndarray) -> np.ndarray:
        """Labels for a whole image of any size: resized to the network input and back
        (nearest), for evaluating on data sets whose images differ from SLAM frames."""
        from semnav.segmentation.augment import resize

        h, w = rgb.shape[:2]
        small, _ = resize(rgb, None, self.width, self.height)
        labels, _ = self._run(small)
        from PIL import Image

        return np.asarray(Image.fromarray(labels).resize((w, h), Image.NEAREST))
