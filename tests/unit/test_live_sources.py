"""Cameras and recordings (issue 11): RealSense recordings made with librealsense's software
device, `semnav record` round trips, a live camera simulated at 30 Hz, unplugging, and
`semnav serve` under SIGTERM."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import semnav
from semnav.config import SystemConfig
from semnav.errors import ConfigError, SourceError
from semnav.pipeline import run_sequence
from semnav.sources import ReplayCamera, open_source
from semnav.viz import NullViewer

from tests.unit.test_bad_input import cli, sample_copy

FRAMES = 60


def _quick_config() -> SystemConfig:
    cfg = SystemConfig(deterministic=True)
    cfg.semantics.segment = False
    cfg.guidance.enabled = False
    return cfg


def _poses(folder: Path) -> dict[float, np.ndarray]:
    out = {}
    for line in (folder / "trajectory.txt").read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        v = [float(x) for x in line.split()]
        out[round(v[0], 4)] = np.array(v[1:4])
    return out


def _largest_difference(a: Path, b: Path) -> float:
    pa, pb = _poses(a), _poses(b)
    assert len(pa) >= FRAMES - 2 and set(pa) == set(pb)
    return max(float(np.linalg.norm(pa[t] - pb[t])) for t in pa)


@pytest.fixture(scope="module")
def folder_run(tmp_path_factory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("folder")
    seq = sample_copy(tmp / "seq", FRAMES)
    out = run_sequence(semnav.open_source(seq), tmp / "run", _quick_config(), evaluate=False)
    return seq, out.folder


def test_a_realsense_recording_plays_back_with_the_folders_trajectory(folder_run, tmp_path):
    pytest.importorskip("pyrealsense2")
    from tests.unit.realsense_recording import write_recording

    seq, reference = folder_run
    folder = semnav.open_source(seq)
    path = write_recording(folder, tmp_path / "walk.db3", FRAMES)
    source = open_source(path)
    assert source.name == "realsense" and not source.live
    cam, want = source.camera, folder.camera
    assert (cam.width, cam.height) == (want.width, want.height)
    assert cam.fx == pytest.approx(want.fx, abs=1e-3) and cam.cx == pytest.approx(want.cx)
    assert cam.depth_scale == pytest.approx(5000.0, rel=1e-6)  # read from the depth sensor
    cfg = tmp_path / "c.yaml"
    cfg.write_text("deterministic: true\nsemantics: {segment: false}\nguidance: {enabled: false}\n")
    result = cli("run", path, "--out", tmp_path / "run", "--config", cfg)
    assert result.exit_code == 0, result.output
    stream = json.loads((tmp_path / "run" / "report.json").read_text())["source_stream"]
    assert stream["delivered"] == FRAMES and stream["missing"] == 0 and not stream["live"]
    assert stream["ended"] == "end of the recording"
    assert _largest_difference(reference, tmp_path / "run") <= 0.001  # metres


def test_a_slow_run_gets_every_frame_of_a_recording(folder_run, tmp_path):
    # Non-real-time playback waits for the run: a run slower than the recording loses nothing.
    pytest.importorskip("pyrealsense2")
    from tests.unit.realsense_recording import write_recording

    seq, _ = folder_run
    source = open_source(write_recording(semnav.open_source(seq), tmp_path / "w.db3", 20))
    stamps = []
    for frame in source.frames():
        stamps.append(frame.timestamp)
        time.sleep(0.1)  # three frame periods of work per frame
    assert len(stamps) == 20 and source.stats.missing == 0
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))


def test_unregistered_depth_is_aligned_by_the_sdk(folder_run, tmp_path):
    # The sample's depth as its own camera (focal 585) took it: rs.align puts it on the colour
    # pixels (semnav's own registration does that for the folder, by nearest pixel).
    pytest.importorskip("pyrealsense2")
    from tests.unit.realsense_recording import write_recording

    seq, reference = folder_run
    path = write_recording(semnav.open_source(seq), tmp_path / "raw.db3", FRAMES, unregistered=True)
    source = open_source(path)
    assert source._align is not None
    frame = next(iter(source.frames(max_frames=1)))
    folder_frame = semnav.open_source(seq).read(0)
    both = (frame.depth > 0) & (folder_frame.depth > 0)
    assert both.mean() > 0.6  # the two registrations agree where both have depth
    assert np.median(np.abs(frame.depth[both] - folder_frame.depth[both])) < 0.005
    out = run_sequence(open_source(path), tmp_path / "run", _quick_config(), evaluate=False)
    assert _largest_difference(reference, out.folder) <= 0.01  # two resamplings, not one


def test_semnav_record_writes_a_tum_folder_that_runs_the_same(folder_run, tmp_path):
    seq, reference = folder_run
    result = cli("record", seq, "--out", tmp_path / "rec")
    assert result.exit_code == 0, result.output
    assert f"recorded {FRAMES} frames" in result.output
    rec = tmp_path / "rec"
    for name in ("rgb.txt", "depth.txt", "associations.txt", "camera.yaml"):
        assert (rec / name).is_file(), name
    assert len(list((rec / "depth").glob("*.png"))) == FRAMES
    out = run_sequence(semnav.open_source(rec), tmp_path / "run", _quick_config(), evaluate=False)
    assert _largest_difference(reference, out.folder) <= 0.001
    again = cli("record", seq, "--out", rec)
    assert again.exit_code == 2 and "--overwrite" in again.output


def test_a_realtime_replay_of_far_apart_frames_never_waits_for_the_mapper(tmp_path):
    # At the recorded pace the mapper has the frames' own time; a replay fed as fast as it
    # decodes waits for it instead (mapping.wait_for_mapper_gap_s).
    seq = sample_copy(tmp_path / "seq", 80)
    lines = (seq / "associations.txt").read_text().splitlines()
    (seq / "associations.txt").write_text("\n".join(lines[::4]) + "\n")  # 20 frames at 7.5 Hz
    cfg = _quick_config()
    cfg.deterministic = False
    timings = {}
    for realtime in (True, False):
        out = run_sequence(
            semnav.open_source(seq), tmp_path / f"run-{realtime}", cfg, evaluate=False,
            realtime=realtime,
        )  # fmt: skip
        timings[realtime] = json.loads((out.folder / "report.json").read_text())["timings"]
    assert "wait_for_mapper" not in timings[True]
    assert "wait_for_mapper" in timings[False]


def test_a_recording_keeps_how_far_its_camera_believes_depth():
    """A replay must weigh depth as the source's camera did (not fall back to the defaults)."""
    import yaml
    from semnav.config import CameraConfig
    from semnav.sources.recorder import camera_yaml

    camera = CameraConfig(
        width=640, height=480, fx=500, fy=500, cx=320, cy=240,
        baseline=0.05, depth_noise=0.0, depth_spread_noise=1.5,
    )  # fmt: skip
    written = yaml.safe_load(camera_yaml(camera))
    again = CameraConfig(**written)
    for key in ("baseline", "depth_noise", "depth_spread_noise", "fx", "cx"):
        assert getattr(again, key) == getattr(camera, key), key


def test_a_realsense_recording_can_be_recorded_as_a_folder(folder_run, tmp_path):
    pytest.importorskip("pyrealsense2")
    from tests.unit.realsense_recording import write_recording

    seq, _ = folder_run
    path = write_recording(semnav.open_source(seq), tmp_path / "walk.db3", 20)
    result = cli("record", path, "--out", tmp_path / "rec")
    assert result.exit_code == 0, result.output
    assert len(semnav.open_source(tmp_path / "rec")) == 20


class SlowViewer(NullViewer):
    """Makes the run slower than the camera: each frame takes `delay_s` more."""

    def __init__(self, delay_s: float) -> None:
        self.delay_s = delay_s

    def frame(self, *args, **kwargs) -> None:
        time.sleep(self.delay_s)


def test_a_live_camera_drops_old_frames_so_the_pose_stays_current(folder_run, tmp_path):
    seq, _ = folder_run
    camera = ReplayCamera(semnav.open_source(seq))  # 30 Hz, as the sample was recorded
    assert camera.live and len(camera) == FRAMES
    cfg = _quick_config()
    cfg.deterministic = False  # as live: mapping on its own thread
    # Each frame takes 35 ms more than tracking it: over one frame period, under three.
    out = run_sequence(camera, tmp_path / "run", cfg, evaluate=False, viewer=SlowViewer(0.035))
    stream = out.summary["source_stream"]
    assert stream["captured"] == FRAMES
    assert stream["dropped"] > 0 and stream["delivered"] + stream["dropped"] == FRAMES
    assert stream["max_waiting"] == 0  # the run always takes the newest frame, so the lag is
    assert stream["median_behind"] <= 2  # the processing time, never a queue (the worst frame
    # depends on this machine's load: benchmarks/live_sources.py measures it)
    assert out.summary["frames"] == stream["delivered"] and out.summary["tracked"] > 0


def test_a_slow_run_on_a_live_camera_never_waits_for_the_mapper(folder_run, tmp_path):
    # Frames 0.2 s apart would wait for local mapping in a replay (mapping.wait_for_mapper_gap_s);
    # from a camera they mean semnav is slow, and a wait would delay the safety warnings.
    seq, _ = folder_run
    camera = ReplayCamera(semnav.open_source(seq))
    cfg = _quick_config()
    cfg.deterministic = False
    out = run_sequence(camera, tmp_path / "run", cfg, evaluate=False, viewer=SlowViewer(0.2))
    report = json.loads((out.folder / "report.json").read_text())
    assert out.summary["source_stream"]["dropped"] > 0  # the delivered frames are far apart
    assert "wait_for_mapper" not in report["timings"]
    assert report["mapper_wait_timeouts"] == 0
    assert "wait_for_mapper_max_s: 0.0" in (out.folder / "config.yaml").read_text()
    assert cfg.mapping.wait_for_mapper_max_s == 0.5  # the caller's config is left as it was


def test_an_unplugged_camera_ends_the_run_with_a_message_and_valid_outputs(folder_run, tmp_path):
    seq, _ = folder_run
    camera = ReplayCamera(semnav.open_source(seq), disconnect_after=25, speed=4.0)
    out = run_sequence(camera, tmp_path / "run", _quick_config(), evaluate=False)
    stream = out.summary["source_stream"]
    assert stream["ended"].startswith("disconnected") and stream["disconnects"] == 1
    report = json.loads((out.folder / "report.json").read_text())
    assert report["status"] == "complete" and report["frames"] <= 25
    assert len(_poses(out.folder)) == report["tracked"] > 0


def test_with_reconnect_the_camera_is_waited_for(folder_run, tmp_path):
    seq, _ = folder_run
    camera = ReplayCamera(semnav.open_source(seq), disconnect_after=25, reconnect=True, speed=4.0)
    camera.reconnect_wait_s = 0.1
    out = run_sequence(camera, tmp_path / "run", _quick_config(), evaluate=False)
    stream = out.summary["source_stream"]
    assert stream["disconnects"] == 1 and stream["reconnects"] == 1
    assert stream["ended"] == "end of the recording" and stream["captured"] == FRAMES


def test_semnav_serve_stops_cleanly_on_sigterm(folder_run, tmp_path):
    seq, _ = folder_run
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    command = [sys.executable, "-m", "semnav.cli", "serve", str(seq), "--out", str(tmp_path),
               "--speak", "none"]  # fmt: skip
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    runs: list[Path] = []
    while time.monotonic() < deadline:
        runs = [p for p in tmp_path.iterdir() if p.is_dir() and not p.is_symlink()]
        if runs and (runs[0] / "trajectory.txt").is_file() and _poses_in(runs[0]) >= 10:
            break
        time.sleep(0.1)
    assert runs, "serve wrote no run folder"
    process.send_signal(signal.SIGTERM)
    stopped = time.monotonic()
    _, err = process.communicate(timeout=30)
    took = time.monotonic() - stopped
    assert process.returncode == 0, err.decode()
    report = json.loads((runs[0] / "report.json").read_text())
    assert report["interrupted_by"] == "SIGTERM" and report["source_type"] == "replay"
    assert (tmp_path / "semnav.map").is_file()  # the map is kept for the next start
    assert "stopped by SIGTERM" in err.decode()
    print(f"serve stopped {took:.2f} s after SIGTERM")


def _poses_in(folder: Path) -> int:
    try:
        return sum(
            1 for line in (folder / "trajectory.txt").read_text().splitlines() if line[:1].isdigit()
        )
    except OSError:
        return 0


def test_bad_streams_get_clear_messages(folder_run, tmp_path):
    seq, _ = folder_run
    with pytest.raises(SourceError, match="recording not found"):
        open_source(tmp_path / "none.db3")
    with pytest.raises(ConfigError, match="own intrinsics"):
        open_source("realsense", camera="tum_fr1")
    result = cli("run", "oak", "--out", tmp_path / "o")
    assert result.exit_code == 2
    assert "depthai" in result.output or "no OAK device" in result.output
    result = cli("run", "openni2", "--out", tmp_path / "o")
    assert result.exit_code == 2 and "OpenNI2" in result.output
    pytest.importorskip("pyrealsense2")
    from tests.unit.realsense_recording import write_recording

    path = write_recording(semnav.open_source(seq), tmp_path / "colour.db3", 5, streams=("color",))
    with pytest.raises(SourceError, match="no depth stream"):
        open_source(path)
    result = cli("run", "realsense:000000000000", "--out", tmp_path / "o")
    assert result.exit_code == 2 and "realsense:000000000000" in result.output


def test_a_camera_without_intrinsics_or_depth_units_is_refused():
    pytest.importorskip("pyrealsense2")
    import pyrealsense2 as rs

    from semnav.sources.realsense import camera_from_intrinsics

    empty = rs.intrinsics()  # what a stream without calibration reports
    with pytest.raises(SourceError, match="no intrinsics"):
        camera_from_intrinsics(rs, empty, 0.001, "realsense:1234")
    good = rs.intrinsics()
    good.width, good.height, good.fx, good.fy, good.ppx, good.ppy = 640, 480, 600, 600, 320, 240
    with pytest.raises(SourceError, match="no depth units"):
        camera_from_intrinsics(rs, good, 0.0, "realsense:1234")
    camera = camera_from_intrinsics(rs, good, 0.001, "realsense:1234")
    assert camera.depth_scale == pytest.approx(1000.0) and camera.fx == 600


def test_a_recorded_folder_with_a_missing_frame_skips_and_counts_it(folder_run, tmp_path):
    seq, _ = folder_run
    assert cli("record", seq, "--out", tmp_path / "rec", "--max-frames", "20").exit_code == 0
    victim = sorted((tmp_path / "rec" / "depth").glob("*.png"))[7]
    victim.unlink()
    out = run_sequence(
        semnav.open_source(tmp_path / "rec"), tmp_path / "run", _quick_config(), evaluate=False
    )
    assert out.summary["skipped"] == 1 and out.summary["tracked"] == 19
    assert victim.name in out.summary["skipped_frames"][0]["error"]
