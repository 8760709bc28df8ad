from pathlib import Path

import numpy as np
import pytest
from semnav.errors import SourceError
from semnav.sources import FrameError, RGBDFrame, SevenScenesSource, TumSource, open_source
from semnav.sources.tum import associate

from tests.conftest import CAMERA_YAML, make_tum_folder, write_png


def test_tum_reads_associations_camera_and_groundtruth(tum_folder: Path):
    source = open_source(tum_folder)
    assert isinstance(source, TumSource)
    assert len(source) == 5
    assert source.camera.fx == 150.0
    assert source.groundtruth_path == tum_folder / "groundtruth.txt"
    frames = list(source.frames())
    assert all(isinstance(f, RGBDFrame) for f in frames)
    f = frames[0]
    assert f.rgb.shape == (144, 192, 3) and f.rgb.dtype == np.uint8
    assert f.depth.dtype == np.float32
    assert f.depth[1, 1] == pytest.approx(2.0)
    assert f.depth[0, 0] == 0.0  # 0 = no measurement
    assert [fr.timestamp for fr in frames] == pytest.approx([1.0 + i / 30 for i in range(5)])


def test_frames_are_the_same_with_and_without_prefetch(tum_folder: Path):
    source = open_source(tum_folder)
    a = list(source.frames(prefetch=0))
    b = list(source.frames(prefetch=3))
    assert [x.index for x in a] == [x.index for x in b]
    assert all(np.array_equal(x.rgb, y.rgb) for x, y in zip(a, b))


def test_max_frames_limits_iteration(tum_folder: Path):
    assert len(list(open_source(tum_folder).frames(max_frames=2))) == 2


def test_rgb_and_depth_lists_are_paired_within_20ms(tmp_path: Path):
    rgb = [1.000, 1.033, 1.066, 1.200]
    depth = [1.005, 1.040, 1.090, 1.300]  # 1.066 -> 1.090 is 24 ms: unpaired
    root = make_tum_folder(tmp_path / "s", rgb, depth_stamps=depth, associations=False)
    source = open_source(root)
    assert source.timestamps == pytest.approx([1.000, 1.033])


def test_association_is_greedy_by_smallest_difference():
    rgb = [(1.00, "a", ""), (1.01, "b", "")]
    depth = [(1.012, "x", "")]
    pairs = associate(rgb, depth)
    assert pairs == [(1.01, "b", 1.012, "x")]


def test_camera_option_overrides_folder_camera(tum_folder: Path):
    source = open_source(tum_folder, camera="tum_fr3")
    assert source.camera.fx == 535.4


def test_folder_without_camera_is_an_error_not_a_guess(tmp_path: Path):
    root = make_tum_folder(tmp_path / "s", [1.0, 2.0], camera=False)
    with pytest.raises(SourceError, match="camera.yaml"):
        open_source(root)


def test_missing_folder(tmp_path: Path):
    with pytest.raises(SourceError, match="not found"):
        open_source(tmp_path / "absent")


def test_folder_of_unknown_layout(tmp_path: Path):
    (tmp_path / "x").mkdir()
    with pytest.raises(SourceError, match="neither a TUM"):
        open_source(tmp_path / "x")


def test_empty_sequence(tmp_path: Path):
    root = make_tum_folder(tmp_path / "s", [1.0])
    (root / "associations.txt").write_text("# nothing\n")
    with pytest.raises(SourceError, match="no frames"):
        open_source(root)


@pytest.mark.parametrize(
    "lines, message",
    [
        ("2.0 rgb/a.png 2.0 depth/a.png\n1.0 rgb/b.png 1.0 depth/b.png\n", "not sorted"),
        ("1.0 rgb/a.png 1.0 depth/a.png\n1.0 rgb/b.png 1.0 depth/b.png\n", "duplicate timestamp"),
        ("abc rgb/a.png 1.0 depth/a.png\n", "not a timestamp"),
        ("1.0 rgb/a.png\n", "expected 4 fields"),
        ("nan rgb/a.png nan depth/a.png\n", "not finite"),
    ],
)
def test_bad_associations_name_file_and_line(tum_folder: Path, lines: str, message: str):
    (tum_folder / "associations.txt").write_text("# header\n" + lines)
    with pytest.raises(SourceError, match=message) as error:
        open_source(tum_folder)
    assert "associations.txt:" in str(error.value)


def test_unsorted_rgb_list_is_rejected(tmp_path: Path):
    root = make_tum_folder(tmp_path / "s", [1.0, 2.0], associations=False)
    (root / "rgb.txt").write_text("2.0 rgb/2.000000.png\n1.0 rgb/1.000000.png\n")
    with pytest.raises(SourceError, match=r"rgb.txt:2: timestamps not sorted"):
        open_source(root)


def _one_bad_frame(folder: Path, kind: str) -> FrameError:
    stamp = "1.033333"
    if kind == "missing":
        (folder / "rgb" / f"{stamp}.png").unlink()
    elif kind == "corrupt":
        (folder / "rgb" / f"{stamp}.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    elif kind == "depth8":
        write_png(folder / "depth" / f"{stamp}.png", np.zeros((144, 192), np.uint8))
    elif kind == "depthsize":
        write_png(folder / "depth" / f"{stamp}.png", np.zeros((24, 32), np.uint16))
    elif kind == "rgbsize":
        write_png(folder / "rgb" / f"{stamp}.png", np.zeros((24, 32, 3), np.uint8))
    frames = list(open_source(folder).frames())
    assert len(frames) == 5
    bad = [f for f in frames if isinstance(f, FrameError)]
    assert len(bad) == 1 and bad[0].index == 1
    return bad[0]


@pytest.mark.parametrize(
    "kind, message",
    [
        ("missing", "file not found"),
        ("corrupt", "truncated PNG"),
        ("depth8", "16-bit unsigned or 32-bit float"),
        ("depthsize", "depth is 32x24"),
        ("rgbsize", "camera is 192x144"),
    ],
)
def test_a_bad_frame_is_reported_and_the_rest_still_read(tum_folder: Path, kind: str, message: str):
    error = _one_bad_frame(tum_folder, kind)
    assert message in error.message
    assert "1.033333" in error.message


def test_seven_scenes_raw_folder(tmp_path: Path):
    root = tmp_path / "seq-01"
    root.mkdir()
    (root / "camera.yaml").write_text(
        CAMERA_YAML.replace("depth_scale: 5000.0", "depth_scale: 1000.0\ninvalid_depth: [0, 65535]")
    )
    rng = np.random.default_rng(1)
    for i in range(3):
        write_png(
            root / f"frame-{i:06d}.color.png", rng.integers(0, 255, (144, 192, 3), dtype=np.uint8)
        )
        depth = np.full((144, 192), 1500, np.uint16)  # 1.5 m in millimetres
        depth[5, 5] = 65535
        write_png(root / f"frame-{i:06d}.depth.png", depth)
        pose = np.eye(4)
        pose[0, 3] = 0.1 * i
        np.savetxt(root / f"frame-{i:06d}.pose.txt", pose)
    source = open_source(root)
    assert isinstance(source, SevenScenesSource)
    frames = list(source.frames())
    assert [f.timestamp for f in frames] == pytest.approx([0, 1 / 30, 2 / 30])
    assert frames[0].depth[0, 0] == pytest.approx(1.5)
    assert frames[0].depth[5, 5] == 0.0
    gt = source.write_groundtruth(tmp_path / "gt.txt")
    rows = np.loadtxt(gt)
    assert rows.shape == (3, 8)
    assert rows[2, 1] == pytest.approx(0.2)
    assert rows[2, 7] == pytest.approx(1.0)


def test_seven_scenes_missing_depth_is_named(tmp_path: Path):
    root = tmp_path / "seq"
    root.mkdir()
    (root / "camera.yaml").write_text(CAMERA_YAML)
    write_png(root / "frame-000000.color.png", np.zeros((144, 192, 3), np.uint8))
    with pytest.raises(SourceError, match="frame-000000.depth.png"):
        open_source(root)


def test_seven_scenes_bad_pose_is_named(tmp_path: Path):
    root = tmp_path / "seq"
    root.mkdir()
    (root / "camera.yaml").write_text(CAMERA_YAML)
    write_png(root / "frame-000000.color.png", np.zeros((144, 192, 3), np.uint8))
    write_png(root / "frame-000000.depth.png", np.zeros((48, 64), np.uint16))
    (root / "frame-000000.pose.txt").write_text("1 2 3\n")
    with pytest.raises(SourceError, match="pose.txt"):
        SevenScenesSource(root).groundtruth()
