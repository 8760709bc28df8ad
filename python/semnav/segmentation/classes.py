"""Class tables: names and ids of a label set, and which ids are ignored."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from semnav.config import config_dir, format_validation_error, read_yaml
from semnav.errors import ConfigError

UNCLASSIFIED = 255  # label of pixels outside the segmented crop, and of ignored ground truth


SCENES = ("indoor", "outdoor")


class ClassTable(BaseModel):
    """Names and ids of a label set. `scenes`: where a class may be believed and announced
    (a street-trained network's "road" is not believed in a kitchen); a class not listed is
    believed everywhere. `dynamic`: classes that move (kept out of the static map).
    `things`: countable classes (a pole, a car) whose labelled points make objects; the rest
    (road, sky) are stuff.
    `colours`: RGB per class for maps and overlays (a fixed palette otherwise)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    classes: list[str] = Field(min_length=1, max_length=254)
    ignore_ids: list[int] = Field(default_factory=list)
    scenes: dict[str, list[Literal["indoor", "outdoor"]]] = Field(default_factory=dict)
    dynamic: list[str] = Field(default_factory=list)
    things: list[str] = Field(default_factory=list)
    colours: dict[str, tuple[int, int, int]] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _names_known(self) -> ClassTable:
        for field in ("scenes", "dynamic", "things", "colours"):
            unknown = sorted(set(getattr(self, field)) - set(self.classes))
            if unknown:
                raise ValueError(f"{field}: unknown classes {unknown}")
        for name, rgb in self.colours.items():
            if not all(0 <= c <= 255 for c in rgb):
                raise ValueError(f"colours.{name}: components must be in [0, 255]")
        return self

    @property
    def num_classes(self) -> int:
        return len(self.classes)

    def believed(self, scene: str) -> list[bool]:
        """Per class id: whether the class may be believed (fused, announced) in `scene`."""
        if scene not in SCENES:
            raise ValueError(f"scene '{scene}': expected one of {', '.join(SCENES)}")
        return [scene in self.scenes.get(name, SCENES) for name in self.classes]

    def palette(self):
        """(256, 3) uint8 RGB: row i is class i's colour (255 and unused ids dark grey)."""
        import numpy as np

        return np.array([self.colour(i) for i in range(256)], np.uint8)

    def colour(self, class_id: int) -> tuple[int, int, int]:
        """The class's RGB colour; dark grey for none (255)."""
        if class_id >= self.num_classes:
            return (60, 60, 60)
        name = self.classes[class_id]
        if name in self.colours:
            return self.colours[name]
        golden = (class_id * 0.618033988749895) % 1.0  # distinct hues for any table size
        import colorsys

        r, g, b = colorsys.hsv_to_rgb(golden, 0.75, 0.95)
        return (int(r * 255), int(g * 255), int(b * 255))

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
