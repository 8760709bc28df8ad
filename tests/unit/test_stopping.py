"""Stopping on SIGINT / SIGTERM (semnav.stopping): the signal sets a flag, the run stops between
frames with every worker consistent, and nothing waits for ever."""

from __future__ import annotations

import faulthandler
import json
import os
import random
import signal
import sys
import threading
import time
import types
from pathlib import Path

import pytest
import semnav
from semnav.config import SystemConfig
from semnav.pipeline import run_sequence
from semnav.semantic_map import open_segmentation
from semnav.sources.recorder import record
from semnav.sources.stream import NewestFrame, ReplayCamera
from semnav.stopping import StopRequest, stop_requests

from tests.unit.test_bad_input import sample_copy


def _deliver(sig: signal.Signals) -> None:
    """Sends `sig` to this process and waits until Python has run its handler."""
    os.kill(os.getpid(), sig)
    time.sleep(0.05)  # the handler runs in the main thread at its next bytecode


def test_a_signal_sets_the_request_and_raises_nowhere():
    before = signal.getsignal(signal.SIGTERM)
    woken: list[bool] = []

    class Camera:
        def stop(self) -> None:
            woken.append(True)

    with stop_requests(Camera()) as stop:
        assert not stop.requested
        _deliver(signal.SIGTERM)
        _deliver(signal.SIGINT)  # a second signal does not rename the stop
        assert stop.signal_name == "SIGTERM" and woken == [True, True]
        assert stop.sleep(10.0)  # returns at once: already requested
    assert signal.getsignal(signal.SIGTERM) is before  # restored


def test_a_requested_stop_cuts_a_sleep_short():
    stop = StopRequest()
    threading.Timer(0.1, stop.request, args=("SIGTERM",)).start()
    started = time.monotonic()
    assert stop.sleep(10.0)
    assert time.monotonic() - started < 2.0
    assert not StopRequest().sleep(0.01)  # nobody asked: the whole sleep, False


def test_waiting_for_a_frame_that_never_comes_ends_on_stop():
    # A capture thread stuck in a driver never closes the slot: the run must not wait on it.
    slot = NewestFrame()
    stopping = threading.Event()
    threading.Timer(0.1, stopping.set).start()
    started = time.monotonic()
    assert slot.take(stopping.is_set) is None
    assert time.monotonic() - started < 2.0


def test_a_recording_stops_between_frames_with_valid_lists(tmp_path: Path):
    seq = sample_copy(tmp_path / "seq", frames=12)
    stop = StopRequest()
    rec = record(
        semnav.open_source(seq),
        tmp_path / "rec",
        progress=lambda n: stop.request("SIGINT") if n == 5 else None,
        stop=stop,
    )
    assert rec.stopped == "SIGINT" and rec.frames == 5
    listed = [line for line in (tmp_path / "rec" / "rgb.txt").read_text().splitlines()]
    assert len([line for line in listed if not line.startswith("#")]) == 5
    assert len(semnav.open_source(tmp_path / "rec")) == 5  # a folder semnav reads back


def test_a_live_camera_run_stops_on_request_from_its_source(tmp_path: Path):
    seq = sample_copy(tmp_path / "seq", frames=40)
    camera = ReplayCamera(semnav.open_source(seq))
    cfg = SystemConfig()
    cfg.semantics.segment = False
    cfg.guidance.speak = "none"
    threading.Timer(0.6, camera.stop).start()  # what the signal handler calls
    out = run_sequence(camera, tmp_path / "run", cfg, evaluate=False)
    assert out.summary["source_stream"]["delivered"] < 40
    assert out.summary["source_stream"]["ended"] == "stopped"
    assert json.loads(out.report.read_text())["status"] == "complete"


@pytest.fixture
def sigterm_ignored_outside_runs():
    """A signal landing after a run (handlers restored) must not end pytest."""
    previous = signal.signal(signal.SIGTERM, lambda *_: None)
    faulthandler.dump_traceback_later(300, exit=True)  # a hang shows its stacks, not a timeout
    yield
    faulthandler.cancel_dump_traceback_later()
    signal.signal(signal.SIGTERM, previous)


def test_sigterm_at_any_moment_ends_a_run_with_all_its_workers(
    tmp_path: Path, sigterm_ignored_outside_runs
):
    # Tracking, keyframe segmentation, the live navigation scene and threaded guidance all run;
    # the signal comes at a random moment inside a random frame's work (once raised in the
    # middle of a queue's put, it left a worker waiting for ever). Every run must end soon after,
    # with consistent outputs.
    seq = sample_copy(tmp_path / "seq", frames=45)
    cfg = SystemConfig()
    cfg.guidance.speak = "wav"
    draw = random.Random(1536)
    interrupted = 0
    main = threading.main_thread().ident
    assert main is not None
    for attempt in range(5):
        at_frame, delay = draw.randrange(3, 40), draw.uniform(0.0, 0.06)
        timers: list[threading.Timer] = []

        def progress(done: int, *_: object, at_frame=at_frame, delay=delay, timers=timers) -> None:
            # From a tracked frame on (the handler is in place), somewhere inside a frame's work.
            if done == at_frame:
                timer = threading.Timer(delay, signal.pthread_kill, (main, signal.SIGTERM))
                timers.append(timer)
                timer.start()

        source = semnav.open_source(seq)
        segmentation, off = open_segmentation(cfg.semantics, source.camera)
        assert segmentation is not None, off
        try:
            out = run_sequence(
                source,
                tmp_path / f"run{attempt}",
                cfg,
                evaluate=False,
                realtime=True,
                segmentation=segmentation,
                progress=progress,
            )
        finally:
            for timer in timers:
                timer.cancel()
                timer.join()
        report = json.loads(out.report.read_text())
        assert report["interrupted_by"] in (None, "SIGTERM")
        interrupted += report["interrupted_by"] == "SIGTERM"
        if report["interrupted_by"]:
            assert report["frames"] <= at_frame + 3  # stopped within a frame or two
        poses = [line for line in out.trajectory.read_text().splitlines() if line[:1].isdigit()]
        assert len(poses) == report["tracked"]
        assert (out.folder / "guidance.jsonl").is_file()
        assert report["semantics"]["enabled"] and report["navigation"]["live"]
    assert interrupted == 5  # every signal came while tracking


def test_a_stuck_worker_does_not_hold_the_write_out(monkeypatch, caplog):
    # A segmenter stuck in a library call: closing the labeller gives up after the bound, so
    # the run still finishes and saves the map (under systemd, before its stop timeout).
    import numpy as np
    from semnav import stopping
    from semnav.segmentation.keyframes import KeyframeSegmentation

    monkeypatch.setattr(stopping, "WORKER_STOP_S", 0.3)
    release = threading.Event()

    class StuckSegmenter:
        def segment(self, rgb):
            release.wait()  # until the test ends
            return np.zeros(rgb.shape[:2], np.uint8), None

    labeller = KeyframeSegmentation(StuckSegmenter(), lambda *_: True)
    labeller.submit(0, np.zeros((8, 8, 3), np.uint8))
    time.sleep(0.1)  # the worker is inside segment()
    started = time.monotonic()
    labeller.close(wait=True)
    assert time.monotonic() - started < 2.0
    assert "did not stop" in caplog.text and labeller.stats.errors
    release.set()


class _InterruptedImport(types.ModuleType):
    """A `semnav.cli` whose import is cut by Ctrl-C (`from semnav.cli import app` fails)."""

    def __getattr__(self, name: str) -> object:
        raise KeyboardInterrupt


def _interrupted_app() -> None:
    raise KeyboardInterrupt  # Ctrl-C while typer builds the command line


@pytest.mark.parametrize("cli", [_InterruptedImport("semnav.cli"), None])
def test_ctrl_c_while_the_command_starts_ends_without_a_traceback(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], cli: object
):
    # Imports and typer's building of the command line take about half a second, before the
    # command's own handling (tested above): a Ctrl-C there printed Python's traceback.
    if cli is None:
        cli = types.ModuleType("semnav.cli")
        cli.app = _interrupted_app  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "semnav.cli", cli)
    from semnav.entry import main

    with pytest.raises(SystemExit) as exited:
        main()
    assert exited.value.code == 130
    assert capsys.readouterr().err == "interrupted\n"
