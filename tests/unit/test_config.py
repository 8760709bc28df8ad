from pathlib import Path

import pytest
import yaml
from semnav.config import (
    CameraConfig,
    SystemConfig,
    camera_presets,
    config_dir,
    load_camera_config,
    load_system_config,
    resolve_camera,
)
from semnav.errors import ConfigError


def test_shipped_default_yaml_matches_the_model_defaults():
    shipped = yaml.safe_load((config_dir() / "default.yaml").read_text())
    assert shipped == SystemConfig().model_dump()


def test_camera_presets_have_published_intrinsics():
    presets = camera_presets()
    assert {"tum_fr1", "tum_fr2", "tum_fr3", "7scenes"} <= set(presets)
    fr1 = resolve_camera("tum_fr1")
    assert (fr1.fx, fr1.fy, fr1.cx, fr1.cy) == (517.3, 516.5, 318.6, 255.3)
    assert fr1.distortion[0] == pytest.approx(0.2624)
    assert fr1.depth_correction == pytest.approx(1.035)
    fr3 = resolve_camera("tum_fr3")
    assert (fr3.fx, fr3.fy, fr3.cx, fr3.cy) == (535.4, 539.2, 320.1, 247.6)
    seven = resolve_camera("7scenes")
    assert (seven.fx, seven.cx, seven.depth_scale) == (525.505, 320.0, 1000.0)
    assert seven.depth_camera is not None and seven.depth_camera.fx == 585.0
    assert 65535 in seven.invalid_depth


def test_override_file_changes_only_its_keys(tmp_path: Path):
    path = tmp_path / "c.yaml"
    path.write_text("orb:\n  num_features: 1500\ntracking:\n  min_inliers: 40\n")
    config = load_system_config(path)
    assert config.orb.num_features == 1500
    assert config.tracking.min_inliers == 40
    assert config.orb.num_levels == 8


@pytest.mark.parametrize(
    "text, message",
    [
        ("orb: [1, 2\n", "not valid YAML"),
        ("- 1\n- 2\n", "expected a mapping"),
        ("orb:\n  num_featurez: 10\n", "orb.num_featurez"),
        ("orb:\n  num_features: many\n", "orb.num_features"),
        ("orb:\n  scale_factor: 3.0\n", "orb.scale_factor"),
        ("tracking:\n  keyframe_tracked_ratio: 1.5\n", "tracking.keyframe_tracked_ratio"),
    ],
)
def test_malformed_config_names_file_and_key(tmp_path: Path, text: str, message: str):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as error:
        load_system_config(path)
    assert str(path) in str(error.value)
    assert message in str(error.value)


def test_missing_config_file(tmp_path: Path):
    with pytest.raises(ConfigError, match="not found"):
        load_system_config(tmp_path / "nope.yaml")


def test_camera_needs_five_distortion_coefficients(tmp_path: Path):
    path = tmp_path / "cam.yaml"
    path.write_text(
        "width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\ncy: 240\ndistortion: [0.1]\n"
    )
    with pytest.raises(ConfigError, match="5 coefficients"):
        load_camera_config(path)


def test_camera_rejects_negative_focal_length(tmp_path: Path):
    path = tmp_path / "cam.yaml"
    path.write_text("width: 640\nheight: 480\nfx: -5\nfy: 500\ncx: 320\ncy: 240\n")
    with pytest.raises(ConfigError, match="fx"):
        load_camera_config(path)


def test_unknown_camera_name_lists_presets():
    with pytest.raises(ConfigError, match="tum_fr3"):
        resolve_camera("kinect-9000")


def test_core_config_carries_every_value():
    config = SystemConfig()
    config.orb.num_features = 777
    config.tracking.seed = 9
    core = config.to_core(resolve_camera("tum_fr1"))
    assert core.orb.num_features == 777
    assert core.tracking.seed == 9
    assert core.camera.fx == 517.3
    assert list(core.camera.distortion)[1] == pytest.approx(-0.9531)


def test_core_struct_defaults_match_the_model_defaults():
    """Defaults live in the C++ structs too (for C++ users): they must not drift apart from
    the pydantic model (and so from default.yaml, checked above)."""
    from semnav import _core

    model = SystemConfig()
    sections = {
        "orb": _core.OrbConfig(),
        "depth": _core.DepthConfig(),
        "tracking": _core.TrackingConfig(),
        "mapping": _core.MappingConfig(),
        "places": _core.PlaceConfig(),
    }
    for section, core in sections.items():
        for key, value in getattr(model, section).model_dump(exclude={"vocabulary"}).items():
            assert getattr(core, key) == pytest.approx(value), f"{section}.{key}"
    camera = _core.PinholeCamera()
    for key in ("baseline", "depth_noise", "depth_spread_noise"):
        assert getattr(camera, key) == pytest.approx(CameraConfig.model_fields[key].default), key
    fusion = _core.LabelFusionConfig()
    for key in ("min_votes", "min_ratio", "min_confidence", "confidence_weighted"):
        assert getattr(fusion, key) == pytest.approx(getattr(model.semantics, key)), key


def test_a_list_as_a_key_is_refused_by_name(tmp_path: Path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("? [tracking]\n: 1\n")
    with pytest.raises(ConfigError, match="a key must be a plain value"):
        load_system_config(bad)
