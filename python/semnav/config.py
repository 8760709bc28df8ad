"""Configuration: pydantic models are the one source of defaults; YAML files override them."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from semnav.errors import ConfigError


def config_dir() -> Path:
    """Folder with the shipped configs (cameras/, default.yaml)."""
    packaged = Path(__file__).parent / "configs"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[2] / "configs"


MAX_CONFIG_BYTES = 1 << 20  # a config is a few hundred bytes; a larger file is not one


INT32_MAX = 2**31 - 1  # the C++ core's integers; a larger value cannot reach it


class _Strict(BaseModel):
    # Unknown keys are typos and inf / nan are never a setting: both are refused.
    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    @model_validator(mode="after")
    def _integers_fit_the_core(self) -> _Strict:
        for key in type(self).model_fields:
            value = getattr(self, key)
            if isinstance(value, int) and not isinstance(value, bool) and abs(value) > INT32_MAX:
                raise ValueError(f"{key}: {value} is out of range (at most {INT32_MAX})")
        return self


class DepthCameraConfig(_Strict):
    """Pinhole intrinsics of a depth camera whose images are not registered to the colour image."""

    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float


class CameraConfig(_Strict):
    """Pinhole RGB-D camera (OpenCV distortion k1 k2 p1 p2 k3), depth in `depth_scale` units/m.

    `depth_camera`: set when depth comes from its own, co-located camera and is not registered
    to the colour image (7-Scenes); each frame's depth is then resampled along the colour
    pixels' rays (`semnav.sources.registration`). Unset: depth is already registered.
    """

    width: int = Field(gt=0)
    height: int = Field(gt=0)
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float
    distortion: list[float] = Field(default_factory=lambda: [0.0] * 5)
    depth_scale: float = Field(default=5000.0, gt=0)
    depth_correction: float = Field(default=1.0, gt=0)
    invalid_depth: list[int] = Field(default_factory=lambda: [0])
    baseline: float = Field(default=0.08, gt=0)
    # Depth noise sigma_z / z^2 (1/m): weighs depth against pixels in pose optimisation and
    # BA. 0: ORB-SLAM's virtual-stereo residual (about 1 px of disparity noise), which drifts
    # when the head turns on the spot (benchmarks/head_turns.py).
    depth_noise: float = Field(default=0.0025, ge=0, lt=1)
    # With depth_noise: the share of a keypoint's 5x5 depth range taken as depth noise too
    # (near depth edges the reading may come from either side).
    depth_spread_noise: float = Field(default=3.0, ge=0, le=10)
    depth_camera: DepthCameraConfig | None = None

    # The file it was read from, for error messages (not a setting).
    _source: str = PrivateAttr(default="camera")

    @model_validator(mode="after")
    def _registration_needs_pinhole_colour(self) -> CameraConfig:
        if self.depth_camera is not None and any(self.distortion):
            raise ValueError(
                "depth_camera (depth registration) needs a distortion-free colour camera"
            )
        return self

    @model_validator(mode="after")
    def _usable_by_the_core(self) -> CameraConfig:
        """The C++ camera's own checks: principal point inside the image, a distortion model
        that undistortion can invert over the whole image."""
        try:
            self.to_core().validate()
        except ValueError as error:
            raise ValueError(str(error).removeprefix("camera: ")) from None
        return self

    def to_core(self) -> Any:
        """The compiled `_core.PinholeCamera`."""
        from semnav import _core

        cam = _core.PinholeCamera()
        for key in (
            "width",
            "height",
            "fx",
            "fy",
            "cx",
            "cy",
            "baseline",
            "depth_noise",
            "depth_spread_noise",
        ):
            setattr(cam, key, getattr(self, key))
        cam.distortion = list(self.distortion)
        return cam

    @field_validator("distortion")
    @classmethod
    def _five_coefficients(cls, value: list[float]) -> list[float]:
        if len(value) != 5:
            raise ValueError(f"distortion needs 5 coefficients (k1 k2 p1 p2 k3), got {len(value)}")
        return value


class OrbSettings(_Strict):
    num_features: int = Field(default=1000, ge=50, le=20000)
    num_levels: int = Field(default=8, ge=1, le=16)
    scale_factor: float = Field(default=1.2, gt=1.0, lt=2.0)
    fast_threshold: int = Field(default=20, ge=1, le=254)  # grey-level differences
    fast_min_threshold: int = Field(default=3, ge=1, le=254)  # fallback; ORB-SLAM: 7

    @model_validator(mode="after")
    def _thresholds_ordered(self) -> OrbSettings:
        if self.fast_min_threshold > self.fast_threshold:
            raise ValueError(
                f"fast_min_threshold ({self.fast_min_threshold}) must not exceed "
                f"fast_threshold ({self.fast_threshold}): it is the fallback for cells with no corner"
            )
        return self


class DepthSettings(_Strict):
    min_depth: float = Field(default=0.2, gt=0)
    max_depth: float = Field(default=6.0, gt=0)
    edge_tolerance: float = Field(default=0.05, ge=0)
    border_fraction: float = Field(default=0.1, ge=0, le=0.3)

    @model_validator(mode="after")
    def _range_ordered(self) -> DepthSettings:
        if self.min_depth >= self.max_depth:
            raise ValueError(
                f"min_depth ({self.min_depth}) must be below max_depth ({self.max_depth})"
            )
        return self


class TrackingSettings(_Strict):
    min_init_features: int = Field(default=500, ge=10)
    min_inliers: int = Field(default=30, ge=6)
    min_inliers_after_relocal: int = Field(default=50, ge=6)
    close_depth_factor: float = Field(default=40.0, gt=0)
    max_frames_between_keyframes: int = Field(default=30, ge=1)
    keyframe_tracked_ratio: float = Field(default=0.75, gt=0, lt=1)
    local_keyframes: int = Field(default=80, ge=1)
    projection_radius: float = Field(default=7.0, gt=0)
    local_radius: float = Field(default=3.0, gt=0)
    relocalization_keyframes: int = Field(default=8, ge=1)
    descriptor_ratio: float = Field(default=0.9, gt=0, le=1)
    descriptor_max_distance: int = Field(default=80, ge=1, le=256)
    relocalization_candidates: int = Field(default=10, ge=0)  # recognised places tried when lost
    # Lost this long and this many frames (both): a new map starts from the current frame.
    new_map_after_s: float = Field(default=0.5, ge=0)
    new_map_after_frames: int = Field(default=5, ge=1)
    # Where features fail but depth does not (lights off, a blank wall), frames are posed by
    # aligning their depth to a keyframe's near by or the last tracked frame's, for at most this
    # long after the last frame tied to the map (by features or a keyframe's depth; 0: off).
    depth_tracking_max_s: float = Field(default=10.0, ge=0)
    # A depth pose is believed when this share of the depth agrees, the fit's RMSE (m) is at
    # most depth_max_rmse and the scene pins every direction of motion (not a blank wall).
    depth_min_overlap: float = Field(default=0.6, gt=0, le=1)
    depth_max_rmse: float = Field(default=0.015, gt=0)
    depth_min_constraint: float = Field(default=0.01, ge=0)
    seed: int = Field(default=42, ge=0)


class MappingSettings(_Strict):
    local_ba: bool = True
    final_global_ba: bool = True  # bundle adjustment over the whole map at the end of a run
    # ... then every tracked frame's pose optimised again against the points it matched
    refine_frames: bool = True
    # Matches kept for it at most (~56 bytes each, ~250 a frame): past it, thinned evenly
    refine_max_matches: int = Field(default=2_000_000, ge=1000, le=2_000_000_000)
    # A frame with fewer inliers keeps following its keyframe (too few to pin its pose down)
    refine_min_inliers: int = Field(default=80, ge=6)
    ba_extra_keyframes: int = Field(default=10, ge=0)
    triangulation_neighbours: int = Field(default=10, ge=1)
    min_found_ratio: float = Field(default=0.25, ge=0, lt=1)
    min_observations: int = Field(default=3, ge=1)
    redundant_ratio: float = Field(default=0.9, gt=0, le=1)
    close_depth: float = Field(default=3.2, gt=0)
    # Frames further apart than this wait (at most wait_for_mapper_max_s) for local mapping to
    # finish its keyframes before they are tracked: a far-moved frame needs a current map.
    wait_for_mapper_gap_s: float = Field(default=0.05, ge=0)
    wait_for_mapper_max_s: float = Field(default=0.5, ge=0, le=5)  # 0: never (live cameras)


class PlaceSettings(_Strict):
    """Place recognition: relocalisation over the whole atlas and merging maps."""

    # "shipped" (models/orb_vocabulary.bin), "none" (recent keyframes only, no merging) or a
    # file written by `semnav vocab train`.
    vocabulary: str = Field(default="shipped", min_length=1)
    merge: bool = True  # merge maps when a keyframe recognises another map's place
    loop_closing: bool = True  # correct drift when a keyframe recognises an older part of its map
    merge_candidates: int = Field(default=5, ge=1)
    merge_min_inliers: int = Field(default=80, ge=20)


class SemanticsSettings(_Strict):
    """Keyframe segmentation and label fusion (Sensors 2021, 21, 1536, Sec. 2.4)."""

    segment: bool = True  # segment the image of each keyframe (the run's --no-segment)
    navigation: bool = True  # floor, walls, obstacles, objects from the keyframes' depth
    # Seconds at least between updates of the live navigation map (objects.json during the
    # run); 0: built only at the end. An update integrates only new and moved keyframes.
    navigation_rebuild_s: float = Field(default=1.0, ge=0)
    scene: Literal["indoor", "outdoor"] = "indoor"  # which classes are believed (class table)
    min_votes: float = Field(default=3.0, gt=0)
    min_ratio: float = Field(default=0.5, gt=0, le=1)
    min_confidence: float = Field(default=0.5, ge=0, lt=1)
    confidence_weighted: bool = False
    exclude_dynamic: bool = True  # points of moving classes kept out of tracking and BA
    queue: int = Field(default=4, ge=1, le=100)  # keyframes waiting; the oldest is dropped
    threads: int = Field(default=1, ge=1, le=64)  # ONNX Runtime intra-op threads


class GuidanceSettings(_Strict):
    """What is said to the wearer and how (semnav.guidance)."""

    enabled: bool = True
    # espeak (espeak-ng; played on the sound card in --realtime runs), piper (neural voice),
    # wav (synthesized into guidance.wav only) or none (guidance.jsonl only).
    speak: Literal["espeak", "piper", "wav", "none"] = "espeak"
    language: str = Field(default="en", min_length=1)  # configs/guidance/LANG.yaml
    verbosity: Literal["quiet", "normal", "chatty"] = "normal"
    units: Literal["metres", "feet", "steps"] = "metres"
    clock: bool = False  # "at 10 o'clock" instead of "front-left"
    earcon: bool = True  # two short tones before a safety warning
    corridor_width: float = Field(default=0.6, gt=0.2, le=3.0)  # metres, the body's width
    corridor_ahead: float = Field(default=2.5, gt=0.5, le=3.5)  # warnings this close, metres
    still_hold_s: float = Field(default=1.0, gt=0, le=30)  # calm this long is standing still
    walking_gap_s: float = Field(default=3.0, ge=0, le=60)  # between non-safety sentences
    object_repeat_s: float = Field(default=30.0, ge=0)  # an object is not said again within


class SystemConfig(_Strict):
    """Everything the SLAM core needs except the camera, which comes from the source."""

    orb: OrbSettings = Field(default_factory=OrbSettings)
    depth: DepthSettings = Field(default_factory=DepthSettings)
    tracking: TrackingSettings = Field(default_factory=TrackingSettings)
    mapping: MappingSettings = Field(default_factory=MappingSettings)
    places: PlaceSettings = Field(default_factory=PlaceSettings)
    semantics: SemanticsSettings = Field(default_factory=SemanticsSettings)
    guidance: GuidanceSettings = Field(default_factory=GuidanceSettings)
    local_mapping: bool = True
    # Track against a loaded map (--map-in) without changing it: no keyframes, no new maps.
    localization_only: bool = False
    deterministic: bool = False
    _source: str = PrivateAttr(default="the default config")

    @model_validator(mode="after")
    def _feature_counts_consistent(self) -> SystemConfig:
        counts = (
            ("tracking", "min_init_features"),
            ("tracking", "min_inliers"),
            ("tracking", "min_inliers_after_relocal"),
            ("mapping", "refine_min_inliers"),
        )
        for section, key in counts:
            value = getattr(getattr(self, section), key)
            if value > self.orb.num_features:
                raise ValueError(
                    f"{section}.{key} ({value}) must not exceed orb.num_features "
                    f"({self.orb.num_features}): no frame could ever reach it"
                )
        if self.mapping.refine_max_matches < self.orb.num_features:
            raise ValueError(
                f"mapping.refine_max_matches ({self.mapping.refine_max_matches}) must be at "
                f"least orb.num_features ({self.orb.num_features}): one frame's matches must fit"
            )
        return self

    def to_core(self, camera: CameraConfig) -> Any:
        """The compiled `_core.SystemConfig` for this config and camera; checks what needs
        both (the pyramid's top level on this image size) and names both files."""
        from semnav import _core

        core = _core.SystemConfig()
        core.camera = camera.to_core()
        for section in ("orb", "depth", "tracking", "mapping"):
            target = getattr(core, section)
            for key, value in getattr(self, section).model_dump().items():
                setattr(target, key, value)
            setattr(core, section, target)
        fusion = core.semantics
        for key in ("min_votes", "min_ratio", "min_confidence", "confidence_weighted"):
            setattr(fusion, key, getattr(self.semantics, key))
        core.semantics = fusion
        places = core.places
        for key, value in self.places.model_dump(exclude={"vocabulary"}).items():
            setattr(places, key, value)
        core.places = places
        from semnav.vocabulary import resolve_vocabulary

        core.vocabulary = resolve_vocabulary(self.places.vocabulary)
        core.local_mapping = self.local_mapping
        core.localization_only = self.localization_only
        core.deterministic = self.deterministic
        try:
            core.validate()
        except ValueError as error:
            raise ConfigError(f"{self._source} with {camera._source}: {error}") from None
        return core


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice (YAML would keep the last one silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                hash(key)
            except TypeError:
                raise yaml.constructor.ConstructorError(
                    None,
                    None,
                    "a key must be a plain value, not a list or mapping",
                    key_node.start_mark,
                ) from None
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key '{key}' given twice", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def read_yaml(path: Path) -> dict[str, Any]:
    if not path.exists():
        raise ConfigError(f"{path}: config file not found")
    if not path.is_file():
        raise ConfigError(f"{path}: not a regular file")
    try:
        with path.open("rb") as file:
            raw = file.read(MAX_CONFIG_BYTES + 1)
    except OSError as error:
        raise ConfigError(f"{path}: cannot read ({error.strerror})") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path}: larger than 1 MiB; not a config file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not UTF-8 text (byte {error.start})") from None
    if "\x00" in text:
        raise ConfigError(f"{path}: not a text file (contains NUL bytes)")
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML ({' '.join(str(error).split())})") from None
    except RecursionError:
        raise ConfigError(f"{path}: YAML nested too deeply") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys, found {type(data).__name__}")
    return data


def format_validation_error(error: ValidationError) -> str:
    parts = []
    for e in error.errors():
        message = e["msg"].removeprefix("Value error, ")
        where = ".".join(str(x) for x in e["loc"])
        parts.append(f"{where}: {message}" if where else message)
    return "; ".join(parts)


def load_system_config(path: str | Path | None) -> SystemConfig:
    """Defaults, overridden by the YAML file at `path` when given."""
    if path is None:
        return SystemConfig()
    path = Path(path)
    try:
        config = SystemConfig.model_validate(read_yaml(path))
    except ValidationError as error:
        raise ConfigError(f"{path}: {format_validation_error(error)}") from None
    config._source = str(path)
    return config


def load_camera_config(path: str | Path) -> CameraConfig:
    path = Path(path)
    try:
        camera = CameraConfig.model_validate(read_yaml(path))
    except ValidationError as error:
        raise ConfigError(f"{path}: {format_validation_error(error)}") from None
    camera._source = str(path)
    return camera


def camera_presets() -> dict[str, Path]:
    """Shipped camera configs by name (tum_fr1, tum_fr2, tum_fr3, 7scenes)."""
    return {p.stem: p for p in sorted((config_dir() / "cameras").glob("*.yaml"))}


def resolve_camera(name_or_file: str | Path) -> CameraConfig:
    """A preset name or a YAML file path."""
    presets = camera_presets()
    if str(name_or_file) in presets:
        return load_camera_config(presets[str(name_or_file)])
    path = Path(name_or_file)
    if path.is_file():
        return load_camera_config(path)
    raise ConfigError(
        f"camera '{name_or_file}' is neither a file nor a preset (presets: {', '.join(presets)})"
    )


def dump_config(config: SystemConfig, camera: CameraConfig, path: Path) -> None:
    """Writes the config used for a run (camera included) as YAML."""
    data = {"camera": camera.model_dump(), **config.model_dump()}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
