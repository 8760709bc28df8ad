"""Place recognition from Python: the vocabulary CLI, the config, the atlas API and report."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from semnav.cli import app
from semnav.config import SystemConfig
from semnav.errors import ConfigError
from semnav.sources import open_source
from semnav.system import System
from semnav.vocabulary import collect_images, default_vocabulary
from typer.testing import CliRunner

from tests.conftest import SAMPLE

runner = CliRunner()


def run_sample(out: Path, frames: int, *extra: str):
    """`semnav run` on the first frames of the sample, geometry only, no speech."""
    return runner.invoke(
        app,
        ["run", str(SAMPLE), "--out", str(out), "--max-frames", str(frames), "--no-segment"]
        + ["--speak", "none", *extra],
    )


def test_vocab_train_and_info_round_trip(tmp_path: Path):
    out = tmp_path / "v.bin"
    result = runner.invoke(
        app,
        ["vocab", "train", str(SAMPLE), "--out", str(out), "--depth", "3", "--max-images", "12"],
    )
    assert result.exit_code == 0, result.output
    assert "words from 12 images" in result.output
    result = runner.invoke(app, ["vocab", "info", str(out)])
    assert result.exit_code == 0, result.output
    assert "branching 10, depth 3" in result.output


def test_vocab_info_names_a_damaged_file(tmp_path: Path):
    bad = tmp_path / "bad.bin"
    bad.write_bytes(default_vocabulary().read_bytes()[:100_000])
    result = runner.invoke(app, ["vocab", "info", str(bad)])
    assert result.exit_code == 2
    assert "truncated" in result.output
    result = runner.invoke(app, ["vocab", "info", str(SAMPLE / "rgb.txt")])
    assert result.exit_code == 2
    assert "not a semnav vocabulary" in result.output


def test_vocab_train_refuses_a_folder_without_images(tmp_path: Path):
    (tmp_path / "empty").mkdir()
    result = runner.invoke(
        app, ["vocab", "train", str(tmp_path / "empty"), "-o", str(tmp_path / "v")]
    )
    assert result.exit_code == 2
    assert "no colour images" in result.output


def test_collect_images_uses_rgb_and_skips_depth(tmp_path: Path):
    images = collect_images([SAMPLE])
    assert len(images) == 150
    assert all(p.parent.name == "rgb" for p in images)
    assert len(collect_images([SAMPLE], max_images=10)) == 10


def test_missing_or_corrupt_vocabulary_is_a_config_error(tmp_path: Path):
    source = open_source(SAMPLE)
    config = SystemConfig()
    config.places.vocabulary = str(tmp_path / "nope.bin")
    with pytest.raises(ConfigError, match="nope.bin does not exist"):
        System(source.camera, config)
    corrupt = tmp_path / "corrupt.bin"
    data = bytearray(default_vocabulary().read_bytes())
    data[len(data) // 2] ^= 0xFF
    corrupt.write_bytes(bytes(data))
    config.places.vocabulary = str(corrupt)
    with pytest.raises(ConfigError, match="checksum"):
        System(source.camera, config)


def test_lost_in_a_blackout_then_found_again_and_reported(tmp_path: Path):
    """Frames 0-39 of the sample, 20 black frames, then 40-79: lost in the gap, relocalised
    in the same map right after it, every event in order."""
    source = open_source(SAMPLE)
    config = SystemConfig(deterministic=True)
    config.semantics.segment = False
    system = System(source.camera, config)
    results = []
    for i in range(80):
        frame = source.read(i)
        if 40 <= i < 60:
            frame = replace(frame, rgb=np.zeros_like(frame.rgb), depth=np.zeros_like(frame.depth))
        results.append(system.track(frame))
    system.finish()
    assert all(r.state == "ok" for r in results[:40])
    assert all(r.state == "lost" for r in results[40:60])
    assert results[60].state == "ok" and results[60].relocalized and results[60].map_id == 0
    kinds = [e["kind"] for e in system.events()]
    assert kinds == ["map_created", "tracking_lost", "relocalised"]
    assert system.events()[1]["frame"] == 40
    maps = system.maps()
    assert [m["id"] for m in maps] == [0] and maps[0]["frames"] == 60
    assert len(system.trajectory()[0]) == 60
    stats = system.stats()
    assert stats["vocabulary"] and stats["relocalisations"] == 1 and stats["times_lost"] == 1


def test_run_report_has_the_atlas(tmp_path: Path):
    out = tmp_path / "out"
    result = run_sample(out, 30)
    assert result.exit_code == 0, result.output
    atlas = json.loads((out / "report.json").read_text())["atlas"]
    assert atlas["vocabulary"] is True
    assert atlas["maps"][0] == {
        "id": 0,
        "keyframes": atlas["maps"][0]["keyframes"],
        "frames": 30,
        "trajectory": "trajectory.txt",
    }
    assert atlas["events"][0]["kind"] == "map_created"
    assert atlas["loops_closed"] == 0 and atlas["loops_refused_beyond_drift"] == 0
    assert not list(out.glob("trajectory_map*.txt"))


def test_map_saved_reloaded_and_localised_in(tmp_path: Path):
    saved_map = tmp_path / "sample.map"
    result = run_sample(tmp_path / "a", 60, "--map-out", str(saved_map))
    assert result.exit_code == 0, result.output
    assert "map saved to" in result.output
    saved = json.loads((tmp_path / "a" / "report.json").read_text())["map"]["saved"]
    assert saved["keyframes"] >= 3 and saved["bytes"] == saved_map.stat().st_size
    result = run_sample(tmp_path / "b", 60, "--map-in", str(saved_map), "--localize")
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "b" / "report.json").read_text())
    assert report["tracked"] == 60
    assert report["keyframes_created"] == 0 and report["keyframes"] == saved["keyframes"]
    assert report["points_created"] == 0  # the loaded map's points are not this run's
    first = np.loadtxt(tmp_path / "a" / "trajectory.txt")
    again = np.loadtxt(tmp_path / "b" / "trajectory.txt")
    assert np.abs(first[:, 1:4] - again[:, 1:4]).max() < 0.03
    # The map's keyframes' depth was saved beside it: the localised walk's navigation map
    # holds what the mapping walk saw, at the loaded keyframes' poses, even walking 20 frames.
    mapped = json.loads((tmp_path / "a" / "report.json").read_text())["navigation"]
    depth = saved_map.with_name(saved_map.name + ".depth.npz")
    assert saved["depth"]["keyframes"] == saved["keyframes"] <= mapped["keyframes"]  # culled too
    assert saved["depth"]["bytes"] == depth.stat().st_size
    result = run_sample(tmp_path / "short", 20, "--map-in", str(saved_map), "--localize")
    assert result.exit_code == 0, result.output
    short = json.loads((tmp_path / "short" / "report.json").read_text())
    assert short["map"]["loaded"]["depth"] == {"loaded": True, "keyframes": saved["keyframes"],
                                               "frames": 0}  # fmt: skip
    # This walk's views replace the loaded clouds of the same views, one for one (what changed
    # shows); the rest of the map stays known.
    kept = short["navigation"]["keyframes"]
    assert 0 < kept < saved["keyframes"] and short["navigation"]["frames"] >= 1
    assert kept + short["navigation"]["frames"] >= saved["keyframes"]
    # Depth read in the wrong units does not localise; the error says so with the numbers
    # (the map's walks measured metres that this walk's frames are 5 times off).
    wrong = tmp_path / "wrong.yaml"
    text = (
        (SAMPLE / "camera.yaml").read_text().replace("depth_scale: 5000.0", "depth_scale: 1000.0")
    )
    wrong.write_text(text)
    result = run_sample(
        tmp_path / "units", 12, "--map-in", str(saved_map), "--localize", "--camera", str(wrong)
    )
    diagnosis = json.loads((tmp_path / "units" / "report.json").read_text())["diagnosis"]
    assert "depth_scale 5000 would match the map (this run's 1000 units" in diagnosis, diagnosis
    assert 4.0 < float(re.search(r"\(([0-9.]+) times farther\)", diagnosis).group(1)) < 6.0
    assert diagnosis.startswith("no frame tracked: relocalisation failed")  # the reason first
    # Five times too near, without a map: tracking goes on in a map a fifth of the size, no
    # floor is where a worn camera's is, and the navigation line names the units.
    wrong.write_text(text.replace("depth_scale: 1000.0", "depth_scale: 25000.0"))
    result = run_sample(tmp_path / "near", 40, "--camera", str(wrong))
    reason = json.loads((tmp_path / "near" / "report.json").read_text())["navigation"]["reason"]
    assert "with depth 5 times farther there would be a floor" in reason, reason
    assert "its depth_scale is likely 5000 (this run's 25000)" in reason
    assert "5 times farther" in result.output
    # Without it (a map saved before, or the file lost) no keyframes are made, so the
    # navigation map is built from this walk's frames' depth at their poses. The floor lies
    # where the whole sample's does, 1.39 m under the camera (60-frame runs scatter by a few
    # centimetres).
    depth.rename(tmp_path / "kept.npz")
    result = run_sample(tmp_path / "short2", 20, "--map-in", str(saved_map), "--localize")
    assert result.exit_code == 0, result.output
    alone = json.loads((tmp_path / "short2" / "report.json").read_text())["navigation"]
    assert alone["keyframes"] == 0 and short["navigation"]["points"] > 2 * alone["points"]
    result = run_sample(tmp_path / "b2", 60, "--map-in", str(saved_map), "--localize")
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "b2" / "report.json").read_text())
    assert report["map"]["loaded"]["depth"]["loaded"] is False
    localised = report["navigation"]
    assert localised["enabled"], localised
    assert localised["keyframes"] == 0 and localised["frames"] >= 3
    assert 1.25 < localised["floor"]["camera_height"] < 1.55 and localised["objects"]
    assert localised["floor"]["camera"] == "the first frame kept"  # what the height is under
    assert (tmp_path / "b2" / "semantic_top_view.png").is_file()
    written = json.loads((tmp_path / "b2" / "objects.json").read_text())
    assert written["keyframes"] == 0 and written["frames"] == localised["frames"]
    # Mapping on in the loaded map (as `semnav serve` does): where it has keyframes no new ones
    # are made, so frames' clouds fill in there too.
    result = run_sample(tmp_path / "c", 60, "--map-in", str(saved_map))
    assert result.exit_code == 0, result.output
    mapped_on = json.loads((tmp_path / "c" / "report.json").read_text())["navigation"]
    assert mapped_on["enabled"] and mapped_on["frames"] >= 3, mapped_on
    # A damaged depth file costs only itself: the walk goes on, the report says why.
    (tmp_path / "kept.npz").write_bytes(b"PK\x03\x04 not a zip")
    (tmp_path / "kept.npz").rename(depth)
    result = run_sample(tmp_path / "d", 10, "--map-in", str(saved_map), "--localize")
    assert result.exit_code == 0, result.output
    reason = json.loads((tmp_path / "d" / "report.json").read_text())["map"]["loaded"]["depth"]
    assert reason["loaded"] is False and "not a readable depth file" in reason["reason"]


def test_bad_map_files_are_named(tmp_path: Path):
    def run(*extra: str) -> str:
        result = run_sample(tmp_path / "o", 3, "--overwrite", *extra)
        assert result.exit_code == 2, result.output
        return result.output

    assert "no such file" in run("--map-in", str(tmp_path / "missing.map"))
    (tmp_path / "junk.map").write_bytes(b"\x00" * 300)
    assert "not a semnav map" in run("--map-in", str(tmp_path / "junk.map"))
    assert "--localize needs --map-in" in run("--localize")
    assert "does not exist" in run("--map-out", str(tmp_path / "nowhere" / "x.map"))


def test_a_save_killed_midway_leaves_a_whole_map(tmp_path: Path):
    """kill -9 at random moments of repeated saves: the file is always a whole map."""
    import random
    import signal
    import subprocess
    import sys
    import time

    saved_map = tmp_path / "map.bin"
    result = run_sample(tmp_path / "a", 40, "--map-out", str(saved_map))
    assert result.exit_code == 0, result.output
    saver = (
        "import sys\nfrom semnav.sources import open_source\nfrom semnav.system import System\n"
        f"s = System(open_source({str(SAMPLE)!r}).camera)\ns.load_map({str(saved_map)!r})\n"
        f"print('ready', flush=True)\nwhile True: s.save_map({str(saved_map)!r})\n"
    )
    rng = random.Random(3)
    for _ in range(4):
        child = subprocess.Popen([sys.executable, "-c", saver], stdout=subprocess.PIPE, text=True)
        assert child.stdout is not None and child.stdout.readline().strip() == "ready"
        time.sleep(rng.uniform(0.01, 0.2))
        child.send_signal(signal.SIGKILL)
        child.wait()
        system = System(open_source(SAMPLE).camera)
        assert system.load_map(saved_map)["keyframes"] >= 3


def test_serve_sets_an_unreadable_map_aside_and_starts_a_new_one(tmp_path: Path):
    """Device mode must not stay silent, restarted by systemd every 2 s, for a map it cannot
    read: the file is kept aside under another name and a new map is made and saved."""
    bad = tmp_path / "semnav.map"
    bad.write_bytes(b"\x00" * 300)
    (tmp_path / "semnav.map.depth.npz").write_bytes(b"its depth")  # goes aside with it
    result = runner.invoke(
        app,
        ["serve", str(SAMPLE), "--out", str(tmp_path), "--speak", "none", "--max-frames", "20"],
    )
    assert result.exit_code == 0, result.output
    aside = [p for p in tmp_path.glob("semnav.map.unreadable-*") if p.suffix != ".npz"]
    assert len(aside) == 1 and aside[0].read_bytes() == b"\x00" * 300  # kept, not lost
    (run,) = [p for p in tmp_path.iterdir() if p.is_dir() and not p.is_symlink()]
    assert (tmp_path / "latest").resolve() == run.resolve()  # OUT/latest: the newest run
    answer = runner.invoke(app, ["ask", str(tmp_path), "where is the table?"])
    assert answer.exit_code == 0 and "table" in answer.output, answer.output
    missing = runner.invoke(app, ["ask", str(tmp_path / "nowhere"), "where is the table?"])
    assert missing.exit_code == 2 and "no such folder" in missing.output
    report = json.loads((run / "report.json").read_text())
    assert report["tracked"] > 0 and report["map"]["loaded"] is None
    assert report["map"]["saved"]["bytes"] == (tmp_path / "semnav.map").stat().st_size
    assert report["map"]["set_aside"]["path"] == str(aside[0])
    assert "not a semnav map" in report["map"]["set_aside"]["reason"]
    assert (tmp_path / f"{aside[0].name}.depth.npz").read_bytes() == b"its depth"
    assert (tmp_path / "semnav.map.depth.npz").read_bytes() != b"its depth"  # the new map's
