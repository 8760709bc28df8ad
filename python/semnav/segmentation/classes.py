"""Class tables: names and ids of a label set, and which ids are ignored."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from semnav.config import config_dir, format_validation_error, read_yaml
from semnav.errors import ConfigError

UNCLASSIFIED = 255  # label of pixels outside the segmented crop, and of ignored ground truth


class ClassTable(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    classes: list[str] = Field(min_length=1, max_length=254)
    ignore_ids: list[int] = Field(default_factory=list)

    @property
    def num_classes(self) -> int:
        return len(self.classes)

    def remap_ignored(self, labels):
        """Label array with ignored ids (and any id >= num_classes) set to UNCLASSIFIED."""
        import numpy as np

        out = labels.astype(np.uint8, copy=True)
        out[(labels >= self.num_classes) | np.isin(labels, self.ignore_ids)] = UNCLASSIFIED
        return out


def load_class_table(name_or_path: str | Path) -> ClassTable:
    """A shipped table by name (configs/labels/NAME.yaml) or a YAML file."""
    path = Path(name_or_path)
    if not path.is_file():
        path = config_dir() / "labels" / f"{name_or_path}.yaml"
    if not path.is_file():
        raise ConfigError(f"class table '{name_or_path}' not found")
    try:
        return ClassTable.model_validate(read_yaml(path))
    except ValidationError as error:
        raise ConfigError(f"{path}: {format_validation_error(error)}") from None
