import json
from pathlib import Path

from semnav import __version__
from semnav.cli import app
from typer.testing import CliRunner

runner = CliRunner()


def test_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert __version__ in result.output


def test_run_on_missing_folder_fails_clearly(tmp_path: Path):
    result = runner.invoke(app, ["run", str(tmp_path / "nope"), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "sequence folder not found" in result.output


def test_run_with_malformed_config_fails_clearly(tum_folder: Path, tmp_path: Path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("orb:\n  num_features: -3\n")
    result = runner.invoke(
        app, ["run", str(tum_folder), "--out", str(tmp_path / "o"), "--config", str(cfg)]
    )
    assert result.exit_code == 2
    assert "orb.num_features" in result.output


def test_run_writes_every_output_and_counts_bad_frames(tum_folder: Path, tmp_path: Path):
    (tum_folder / "rgb" / "1.033333.png").write_bytes(b"broken")
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(tum_folder), "--out", str(out)])
    assert result.exit_code == 0, result.output
    for name in ("trajectory.txt", "keyframes.txt", "config.yaml", "report.json"):
        assert (out / name).is_file(), name
    report = json.loads((out / "report.json").read_text())
    assert report["frames"] == 5
    assert report["skipped"] == 1
    assert report["skipped_frames"][0]["index"] == 1
    # Random noise has no trackable structure: frames are reported, never guessed.
    assert report["tracked"] + report["lost"] + report["not_initialized"] == 4
    assert "orb" in report["timings"]


def test_eval_command(tmp_path: Path):
    lines = "".join(f"{i}.0 {0.1 * i} 0 {0.05 * i * i} 0 0 0 1\n" for i in range(1, 8))
    (tmp_path / "gt.txt").write_text(lines)
    (tmp_path / "est.txt").write_text(lines)
    result = runner.invoke(
        app, ["eval", str(tmp_path / "gt.txt"), str(tmp_path / "est.txt"), "--json"]
    )
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["ate_rmse"] < 1e-9


def test_eval_missing_file(tmp_path: Path):
    result = runner.invoke(app, ["eval", str(tmp_path / "a.txt"), str(tmp_path / "b.txt")])
    assert result.exit_code == 2
    assert "not found" in result.output


def test_realtime_feeds_no_faster_than_timestamps(tum_folder: Path, tmp_path: Path):
    # 5 frames 1/30 s apart: a real-time replay takes at least 4/30 s.
    import time

    start = time.perf_counter()
    result = runner.invoke(
        app, ["run", str(tum_folder), "--out", str(tmp_path / "o"), "--realtime"]
    )
    assert result.exit_code == 0, result.output
    assert time.perf_counter() - start >= 4 / 30
    assert json.loads((tmp_path / "o" / "report.json").read_text())["realtime"] is True
