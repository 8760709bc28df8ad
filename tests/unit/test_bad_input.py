"""Every case of issue 9: bad input gets one line naming the file and the problem and a
non-zero exit, never a traceback, a hang or a silently wrong result; an interrupted run
keeps what it tracked."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from semnav.cli import app
from typer.testing import CliRunner

from tests.conftest import SAMPLE, write_png

runner = CliRunner()


def sample_copy(root: Path, frames: int = 12) -> Path:
    """The first `frames` frames of the shipped sample (real, trackable RGB-D)."""
    root.mkdir(parents=True)
    (root / "rgb").mkdir()
    (root / "depth").mkdir()
    lines = (SAMPLE / "associations.txt").read_text().splitlines()[:frames]
    for line in lines:
        _, rgb, _, depth = line.split()
        shutil.copy(SAMPLE / rgb, root / rgb)
        shutil.copy(SAMPLE / depth, root / depth)
    (root / "associations.txt").write_text("\n".join(lines) + "\n")
    shutil.copy(SAMPLE / "camera.yaml", root / "camera.yaml")
    stamps = {line.split()[0] for line in lines}
    gt = [
        g
        for g in (SAMPLE / "groundtruth.txt").read_text().splitlines()
        if g and not g.startswith("#") and g.split()[0] in stamps
    ]
    (root / "groundtruth.txt").write_text("\n".join(gt) + "\n")
    return root


@pytest.fixture
def sample(tmp_path: Path) -> Path:
    return sample_copy(tmp_path / "seq")


def cli(*args: str):
    result = runner.invoke(app, [str(a) for a in args])
    # The error boundary: whatever happened, no exception escapes the command.
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output
    return result


def assert_clear_error(result, *fragments: str, code: int = 2) -> None:
    assert result.exit_code == code, result.output
    assert "error:" in result.output
    for fragment in fragments:
        assert fragment in result.output, result.output


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# --- tracebacks that escaped before -------------------------------------------------------


def test_unwritable_out_is_refused_before_tracking(sample: Path, tmp_path: Path):
    (tmp_path / "file").write_text("")
    assert_clear_error(cli("run", sample, "--out", tmp_path / "file" / "o"), "file")
    sysfs = Path("/sys/fs")  # read-only even for root, who may write anywhere else
    try:
        (sysfs / "semnav-probe").write_text("")
    except OSError:
        result = cli("run", sample, "--out", sysfs)
        assert_clear_error(result, "not writable")
        assert "tracked" not in result.output  # refused before any frame


def test_eval_with_identical_poses_says_it_cannot_align(tmp_path: Path):
    gt = write(tmp_path / "gt.txt", "".join(f"{i} {i * 0.1} 0 0 0 0 0 1\n" for i in range(1, 6)))
    est = write(tmp_path / "est.txt", "".join(f"{i} 1 2 3 0 0 0 1\n" for i in range(1, 6)))
    for extra in ([], ["--sim3"]):
        assert_clear_error(cli("eval", gt, est, *extra), "est.txt", "identical")


def test_export_seg_given_an_onnx_file(tmp_path: Path):
    model = Path(__file__).resolve().parents[2] / "models" / "enets_camvid.onnx"
    assert_clear_error(cli("export-seg", model, tmp_path / "m.onnx"), "not a training checkpoint")
    fake = tmp_path / "fake.pt"
    fake.write_bytes(model.read_bytes()[:4096])
    assert_clear_error(cli("export-seg", fake, tmp_path / "m.onnx"), "fake.pt", "not a semnav")


def test_export_seg_zero_height(tmp_path: Path):
    ckpt = Path(__file__).resolve().parents[2] / "models/checkpoints/enets_camvid_half_last.pt"
    result = cli("export-seg", ckpt, tmp_path / "m.onnx", "--height", "0")
    assert result.exit_code == 2 and "--height" in result.output
    result = cli("export-seg", ckpt, tmp_path / "m.onnx", "--height", "100")
    assert_clear_error(result, "--height 100", "multiples of 8")
    assert len(result.output.splitlines()) <= 2


def test_pyramid_too_deep_for_the_image(sample: Path, tmp_path: Path):
    cfg = write(tmp_path / "c.yaml", "orb:\n  num_levels: 16\n  scale_factor: 1.99\n")
    assert_clear_error(cli("run", sample, "--out", tmp_path / "o", "--config", cfg), "c.yaml")
    assert not (tmp_path / "o").exists()  # refused before the output folder is made


# --- silently accepted or wrong before ----------------------------------------------------


def test_truncated_jpeg_is_skipped_and_counted(sample: Path, tmp_path: Path):
    jpeg = sorted((sample / "rgb").iterdir())[5]
    data = jpeg.read_bytes()
    jpeg.write_bytes(data[: len(data) // 2])
    result = cli("run", sample, "--out", tmp_path / "o")
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["skipped"] == 1
    assert "truncated JPEG" in report["skipped_frames"][0]["error"]
    assert "Premature end" not in result.output  # libjpeg's own message kept off the console


@pytest.mark.parametrize(
    "change, fragment",
    [
        ("cx: 320.0", "cx: -5000"),
        ("distortion: [0.0, 0.0, 0.0, 0.0, 0.0]", "distortion: [50, -80, 0, 0, 100]"),
        ("fx: 525.505", "fx: .inf"),
        ("distortion: [0.0, 0.0, 0.0, 0.0, 0.0]", "distortion: [.nan, 0, 0, 0, 0]"),
        ("depth_scale: 5000.0", "depth_scale: .inf"),
        ("depth_scale: 5000.0", "depth_scale: -1"),
    ],
)
def test_bad_camera_values_name_the_file(sample: Path, tmp_path: Path, change, fragment):
    camera = sample / "camera.yaml"
    text = camera.read_text()
    assert change in text
    camera.write_text(text.replace(change, fragment))
    result = cli("run", sample, "--out", tmp_path / "o")
    assert_clear_error(result, "camera.yaml", fragment.split(":")[0])


def test_principal_point_and_distortion_messages(sample: Path, tmp_path: Path):
    camera = sample / "camera.yaml"
    text = camera.read_text()
    camera.write_text(text.replace("cx: 320.0", "cx: -5000"))
    assert_clear_error(cli("run", sample, "--out", tmp_path / "o"), "inside the 640x480 image")
    camera.write_text(
        text.replace(
            "distortion: [0.0, 0.0, 0.0, 0.0, 0.0]", "distortion: [50, -80, 0, 0, 100]"
        ).replace("depth_camera:", "# depth_camera:")
    )
    assert_clear_error(cli("run", sample, "--out", tmp_path / "o"), "cannot be undone")


def test_a_real_distortion_model_is_accepted(sample: Path):
    from semnav.config import CameraConfig

    tum_fr1 = [0.2624, -0.9531, -0.0054, 0.0026, 1.1633]
    camera = CameraConfig(width=640, height=480, fx=517.3, fy=516.5, cx=318.6, cy=255.3)
    camera.distortion = tum_fr1  # validated on assignment, no error


def test_second_run_into_the_same_out(sample: Path, tmp_path: Path):
    out = tmp_path / "o"
    assert cli("run", sample, "--out", out).exit_code == 0
    assert (out / "top_view.png").is_file()
    first = (out / "report.json").read_text()
    assert_clear_error(cli("run", sample, "--out", out), "earlier run", "--overwrite")
    assert (out / "report.json").read_text() == first  # nothing touched
    (sample / "groundtruth.txt").unlink()
    assert cli("run", sample, "--out", out, "--overwrite").exit_code == 0
    assert not (out / "top_view.png").exists()  # the earlier run's plot is gone with it


def test_eval_refuses_zero_quaternions_and_nan(tmp_path: Path):
    gt = write(tmp_path / "gt.txt", "".join(f"{i} {i * 0.1} 0 0 0 0 0 1\n" for i in range(1, 6)))
    zero = write(tmp_path / "z.txt", "1 0 0 0 0 0 0 1\n2 0.1 0 0 0 0 0 0\n")
    assert_clear_error(cli("eval", gt, zero), "z.txt:2", "zero quaternion")
    nan = write(tmp_path / "n.txt", "1 0 0 0 0 0 0 1\n2 nan 0 0 0 0 0 1\n")
    assert_clear_error(cli("eval", gt, nan), "n.txt:2", "NaN")
    inf = write(tmp_path / "i.txt", "1 0 0 0 0 0 0 1\n2 inf 0 0 0 0 0 1\n")
    assert_clear_error(cli("eval", gt, inf), "i.txt:2")
    short = write(tmp_path / "s.txt", "1 0 0 0 0 0 0\n")
    assert_clear_error(cli("eval", gt, short), "s.txt:1", "8 numbers")
    binary = tmp_path / "b.txt"
    binary.write_bytes(bytes(range(256)))
    assert_clear_error(cli("eval", gt, binary), "b.txt", "not a text file")


# --- runs that tracked nothing and said nothing -------------------------------------------


def _blank(sample: Path, colour: bool, depth: bool) -> None:
    for path in sorted((sample / "depth").iterdir()):
        if depth:
            write_png(path, np.zeros((480, 640), np.uint16))
    if colour:
        from PIL import Image

        for path in sorted((sample / "rgb").iterdir()):
            Image.fromarray(np.zeros((480, 640, 3), np.uint8)).save(path, format="JPEG")


@pytest.mark.parametrize(
    "colour, depth, reason",
    [(True, False, "no features"), (False, True, "no valid depth")],
)
def test_run_that_tracks_nothing_says_why(sample: Path, tmp_path: Path, colour, depth, reason):
    _blank(sample, colour, depth)
    result = cli("run", sample, "--out", tmp_path / "o")
    assert result.exit_code == 3, result.output
    assert reason in result.output
    assert "12 frames: 0 tracked, 0 lost, 12 before the map started, 0 skipped" in result.output
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert reason in report["diagnosis"]


def test_wrong_depth_units_say_check_depth_scale(sample: Path, tmp_path: Path):
    camera = sample / "camera.yaml"
    camera.write_text(camera.read_text().replace("depth_scale: 5000.0", "depth_scale: 1"))
    result = cli("run", sample, "--out", tmp_path / "o")
    assert result.exit_code == 3, result.output
    assert "depth_scale" in result.output


@pytest.mark.parametrize(
    "config, fragment",
    [
        ("tracking:\n  min_init_features: 2000\n", "min_init_features"),
        ("depth:\n  border_fraction: 0.49\n", "border_fraction"),
        ("depth:\n  min_depth: 3\n  max_depth: 1\n", "min_depth"),
        ("orb:\n  fast_threshold: 5\n  fast_min_threshold: 9\n", "fast_min_threshold"),
        ("depth:\n  max_depth: .nan\n", "max_depth"),
        ("orb: [1, 2\n", "not valid YAML"),
        ("orb:\n  num_feature: 100\n", "num_feature"),
        ("orb: {num_features: 3000}\nmapping: {refine_max_matches: 2000}\n", "refine_max_matches"),
        ("orb: {num_features: 500}\nmapping: {refine_min_inliers: 600}\n", "refine_min_inliers"),
    ],
)
def test_bad_config_names_file_and_key(sample: Path, tmp_path: Path, config, fragment):
    cfg = write(tmp_path / "c.yaml", config)
    assert_clear_error(
        cli("run", sample, "--out", tmp_path / "o", "--config", cfg), "c.yaml", fragment
    )


def test_binary_config_file(sample: Path, tmp_path: Path):
    cfg = tmp_path / "c.yaml"
    cfg.write_bytes(bytes(range(256)) * 4)
    assert_clear_error(
        cli("run", sample, "--out", tmp_path / "o", "--config", cfg), "c.yaml", "not UTF-8 text"
    )


# --- bad ground truth found before the run -----------------------------------------------


def test_bad_groundtruth_stops_before_tracking(sample: Path, tmp_path: Path):
    gt = sample / "groundtruth.txt"
    lines = gt.read_text().splitlines()
    lines[3] = lines[3].rsplit(" ", 1)[0] + " nan"
    gt.write_text("\n".join(lines) + "\n")
    result = cli("run", sample, "--out", tmp_path / "o")
    assert_clear_error(result, "groundtruth.txt:4", "NaN")
    assert "tracked" not in result.output
    # Without evaluation the same folder runs.
    assert cli("run", sample, "--out", tmp_path / "o2", "--no-evaluate").exit_code == 0


def test_bad_seven_scenes_pose_stops_before_tracking(tmp_path: Path):
    root = tmp_path / "seq-01"
    root.mkdir()
    for i, line in enumerate((SAMPLE / "associations.txt").read_text().splitlines()[:4]):
        _, rgb, _, depth = line.split()
        shutil.copy(SAMPLE / rgb, root / f"frame-{i:06d}.color.png")  # JPEG bytes, .png name
        shutil.copy(SAMPLE / depth, root / f"frame-{i:06d}.depth.png")
        (root / f"frame-{i:06d}.pose.txt").write_text(
            "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n" if i != 2 else "1 0 0\n"
        )
    shutil.copy(SAMPLE / "camera.yaml", root / "camera.yaml")
    result = cli("run", root, "--out", tmp_path / "o")
    assert_clear_error(result, "frame-000002.pose.txt")
    assert not (tmp_path / "o" / "report.json").exists()


# --- hangs ------------------------------------------------------------------------------


def test_realtime_gap_is_announced_and_capped(sample: Path, tmp_path: Path):
    assoc = sample / "associations.txt"
    lines = assoc.read_text().splitlines()
    # An hour between frame 5 and 6: rename timestamps only (the files stay).
    shifted = []
    for i, line in enumerate(lines):
        t_rgb, rgb, t_depth, depth = line.split()
        offset = 3600.0 if i >= 6 else 0.0
        shifted.append(f"{float(t_rgb) + offset:.6f} {rgb} {float(t_depth) + offset:.6f} {depth}")
    assoc.write_text("\n".join(shifted) + "\n")
    start = time.perf_counter()
    result = cli("run", sample, "--out", tmp_path / "o", "--realtime", "--no-evaluate")
    assert result.exit_code == 0, result.output
    assert time.perf_counter() - start < 30
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert len(report["realtime_gaps"]) == 1 and report["realtime_gaps"][0]["index"] == 6


def test_special_files_are_refused(sample: Path, tmp_path: Path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    assert_clear_error(
        cli("run", sample, "--out", tmp_path / "o", "--config", fifo), "not a regular file"
    )
    jpeg = sorted((sample / "rgb").iterdir())[2]
    jpeg.unlink()
    os.mkfifo(jpeg)
    result = cli("run", sample, "--out", tmp_path / "o2")
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "o2" / "report.json").read_text())
    assert report["skipped"] == 1 and "not a regular file" in report["skipped_frames"][0]["error"]


# --- interruption ---------------------------------------------------------------------------


def _semnav(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "semnav.cli", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_frames(trajectory: Path, frames: int, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if trajectory.is_file() and len(trajectory.read_text().splitlines()) > frames:
            return
        time.sleep(0.05)
    raise AssertionError(f"{trajectory} never reached {frames} frames")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_run_writes_what_it_tracked(tmp_path: Path, sig, code):
    sample = sample_copy(tmp_path / "seq", frames=60)
    out = tmp_path / "o"
    process = _semnav("run", sample, "--out", out, "--realtime")
    _wait_for_frames(out / "trajectory.txt", 10)  # streamed while tracking
    process.send_signal(sig)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == code, stderr
    assert "interrupted by" in stderr and "Traceback" not in stderr
    report = json.loads((out / "report.json").read_text())
    assert report["interrupted"] is True and report["status"] == "interrupted"
    assert 10 <= report["tracked"] < 60
    poses = [line for line in (out / "trajectory.txt").read_text().splitlines() if line[0] != "#"]
    assert len(poses) == report["tracked"]


def test_killed_run_keeps_the_streamed_trajectory(tmp_path: Path):
    sample = sample_copy(tmp_path / "seq", frames=60)
    out = tmp_path / "o"
    process = _semnav("run", sample, "--out", out, "--realtime")
    _wait_for_frames(out / "trajectory.txt", 10)
    process.kill()  # no handler runs: power off
    process.communicate(timeout=30)
    lines = [line for line in (out / "trajectory.txt").read_text().splitlines() if line[0] != "#"]
    assert len(lines) >= 10
    assert all(len(line.split()) == 8 for line in lines)  # whole lines only
    # A stale report from an earlier run cannot be mistaken for this one: there was none, and
    # a checkpoint, if one was written, says the run had not finished.
    report = out / "report.json"
    if report.exists():
        assert json.loads(report.read_text())["status"] == "running"


def test_integers_beyond_the_core_are_refused(sample: Path, tmp_path: Path):
    # Found by make fuzz: 2**31 passed pydantic and failed converting to the C++ int.
    camera = sample / "camera.yaml"
    camera.write_text(camera.read_text().replace("height: 480", "height: 2147483648"))
    assert_clear_error(cli("run", sample, "--out", tmp_path / "o"), "camera.yaml", "out of range")
    cfg = write(tmp_path / "c.yaml", "mapping:\n  triangulation_neighbours: 9223372036854775808\n")
    assert_clear_error(
        cli("run", sample_copy(tmp_path / "s2"), "--out", tmp_path / "o", "--config", cfg),
        "triangulation_neighbours",
    )


# --- found by a cold review ---------------------------------------------------------------


def test_overwrite_never_removes_files_semnav_did_not_write(sample: Path, tmp_path: Path):
    gt = (sample / "groundtruth.txt").read_text()
    result = cli("run", sample, "--out", sample, "--overwrite")
    assert_clear_error(result, "input sequence's folder")
    assert (sample / "groundtruth.txt").read_text() == gt
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "config.yaml").write_text("orb: {num_features: 500}\n")
    for extra in ([], ["--overwrite"]):
        assert_clear_error(cli("run", sample, "--out", mine, *extra), "did not write")
    assert (mine / "config.yaml").read_text() == "orb: {num_features: 500}\n"


def test_bad_groundtruth_is_found_before_an_earlier_run_is_removed(sample: Path, tmp_path: Path):
    out = tmp_path / "o"
    assert cli("run", sample, "--out", out).exit_code == 0
    before = (out / "report.json").read_text()
    gt = sample / "groundtruth.txt"
    lines = gt.read_text().splitlines()
    lines[2] = lines[2].rsplit(" ", 1)[0] + " nan"
    gt.write_text("\n".join(lines) + "\n")
    assert_clear_error(cli("run", sample, "--out", out, "--overwrite"), "groundtruth.txt:3")
    assert (out / "report.json").read_text() == before


def test_huge_values_plot_type_and_collinear_estimates(tmp_path: Path):
    gt = write(
        tmp_path / "gt.txt",
        "".join(f"{i} {i * 0.1} {i % 2 * 0.1} 0 0 0 0 1\n" for i in range(1, 6)),
    )
    huge = write(tmp_path / "h.txt", "".join(f"{i} {i * 1e200} 0 0 0 0 0 1\n" for i in range(1, 6)))
    assert_clear_error(cli("eval", gt, huge), "h.txt:1", "beyond")
    assert_clear_error(cli("eval", gt, gt, "--plot", tmp_path / "p.txt"), "--plot", "unsupported")
    line = write(tmp_path / "l.txt", "".join(f"{i} {i * 0.1} 0 0 0 0 0 1\n" for i in range(1, 6)))
    assert_clear_error(cli("eval", gt, line), "l.txt", "degenerate")


def test_duplicate_yaml_keys_are_refused(sample: Path, tmp_path: Path):
    camera = sample / "camera.yaml"
    camera.write_text(camera.read_text() + "fx: 600\n")
    assert_clear_error(
        cli("run", sample, "--out", tmp_path / "o"), "camera.yaml", "'fx' given twice"
    )


def test_relocalisation_bar_above_the_feature_count(sample: Path, tmp_path: Path):
    cfg = write(
        tmp_path / "c.yaml",
        "orb: {num_features: 200}\ntracking: {min_init_features: 100, min_inliers_after_relocal: 300}\n",
    )
    assert_clear_error(
        cli("run", sample, "--out", tmp_path / "o", "--config", cfg), "min_inliers_after_relocal"
    )


def test_groundtruth_that_is_a_folder_and_camera_yaml_that_is_not_a_file(sample: Path, tmp_path):
    (sample / "groundtruth.txt").unlink()
    (sample / "groundtruth.txt").mkdir()
    assert_clear_error(cli("run", sample, "--out", tmp_path / "o"), "groundtruth.txt", "regular")
    (sample / "groundtruth.txt").rmdir()
    (sample / "camera.yaml").unlink()
    (sample / "camera.yaml").mkdir()
    assert_clear_error(cli("run", sample, "--out", tmp_path / "o"), "camera.yaml", "regular")


def test_eval_seg_limits_and_empty_labels(tmp_path: Path):
    from PIL import Image

    model = Path(__file__).resolve().parents[2] / "models" / "enets_camvid.onnx"
    data = tmp_path / "camvid"
    for split in ("train", "val"):
        (data / split / "images").mkdir(parents=True)
        (data / split / "labels").mkdir()
        Image.fromarray(np.zeros((48, 64, 3), np.uint8)).save(data / split / "images" / "a.png")
        Image.fromarray(np.full((48, 64), 200, np.uint8)).save(data / split / "labels" / "a.png")
    assert cli("eval-seg", model, "--data", data, "--threads", "1000").exit_code == 2
    assert_clear_error(cli("eval-seg", model, "--data", data), "no labelled pixel")
    assert_clear_error(cli("eval-seg", model, "--data", tmp_path / "none"), "not found")


def test_api_refuses_what_it_cannot_track(sample: Path, tmp_path: Path):
    import semnav
    from semnav.errors import OutputError, SourceError
    from semnav.sources import RGBDFrame

    source = semnav.open_source(sample)
    system = semnav.System(source.camera)
    frame = next(iter(source.frames()))
    with pytest.raises(SourceError, match="RGBDFrame"):
        system.track("frame.png")
    with pytest.raises(SourceError, match="float metres"):
        system.track(RGBDFrame(0, 1.0, frame.rgb, (frame.depth * 5000).astype(np.uint16)))
    with pytest.raises(SourceError, match="empty"):
        system.track(RGBDFrame(0, 1.0, np.zeros((0, 0, 3), np.uint8), np.zeros((0, 0), np.float32)))
    system.track(frame)
    labels = np.zeros((480, 640), np.uint8)
    with pytest.raises(SourceError, match=">= 0"):
        system.add_labels(-1, labels)
    with pytest.raises(SourceError, match="NaN"):
        system.add_labels(0, labels, np.full((480, 640), np.nan, np.float32))
    with pytest.raises(OutputError, match="does not exist"):
        system.save_trajectory(tmp_path / "none" / "t.txt")
    with pytest.raises(OutputError, match="is a folder"):
        system.save_trajectory(tmp_path)


def test_report_json_is_strict_json(tmp_path: Path):
    from semnav.outputs import write_json

    write_json(tmp_path / "r.json", {"a": float("inf"), "b": [float("nan"), 1.0]})
    assert json.loads((tmp_path / "r.json").read_text()) == {"a": None, "b": [None, 1.0]}


def test_empty_out_and_underscored_timestamps(sample: Path, tmp_path: Path):
    assert_clear_error(cli("run", sample, "--out", ""), "--out is empty")
    assoc = sample / "associations.txt"
    assoc.write_text(assoc.read_text().replace("1000.000000", "1_000.000000", 1))
    assert_clear_error(cli("run", sample, "--out", tmp_path / "o"), "not a timestamp")
