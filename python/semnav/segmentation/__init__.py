"""Semantic segmentation: the ENet-derived network (PyTorch, training and export only),
data sets, metrics, and ONNX Runtime inference (`OnnxSegmenter`, no torch needed)."""

from semnav.segmentation.classes import UNCLASSIFIED, ClassTable, load_class_table

__all__ = ["UNCLASSIFIED", "ClassTable", "load_class_table"]
