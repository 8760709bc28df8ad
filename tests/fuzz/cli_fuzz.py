"""Mutation fuzzing of every input semnav reads, through the CLI and the Python API.

Each case takes a valid input (a small real RGB-D sequence made from the shipped sample,
its camera and config YAML, association and ground-truth lists, trajectories, a tiny CamVid
layout and class table), mutates one file (bit flips, truncation, inserted or repeated
bytes, numbers swapped for extremes, lines dropped or repeated) and runs the command that
reads it. Outcomes:

  ok          exit 0, nothing skipped (the mutation was harmless to the reader)
  skipped     exit 0, the mutated frame skipped and counted in report.json
  refused     a one-line "error:" naming the problem, exit 2 / 3
  unexpected  an exception semnav did not expect (exit 4, or one escaping the API): a bug
  crash       the worker process died (a signal: segfault, abort)
  hang        no answer within the time limit

Cases run in worker processes watched by the parent, so a crash or a hang is recorded and
the run goes on. Cases are reproducible from (seed, index):

  python -m tests.fuzz.cli_fuzz --cases 5000 --table benchmarks/results/fuzz.md
  python -m tests.fuzz.cli_fuzz --only 1234 -v      # rerun one case, show its output
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import select
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "data" / "sample"
MODEL = ROOT / "models" / "enets_camvid.onnx"
KINDS = (
    "rgb_image",
    "depth_image",
    "camera_yaml",
    "config_yaml",
    "associations",
    "groundtruth",
    "trajectory",
    "seg_image",
    "seg_label",
    "class_table",
    "api_frame",
)
FRAMES = 4
EXTREMES = ["0", "-1", "1e308", "-1e308", "nan", ".inf", "-.inf", "1e-300", "2147483648",
            "9223372036854775808", "", "abc", "[]", "{}", "~", "0x10", "1e5", "-0", "0.5"]  # fmt: skip
OUTCOMES = ("ok", "skipped", "refused", "unexpected", "crash", "hang")


# --- the valid inputs every case starts from ----------------------------------------------


def build_corpus(root: Path) -> None:
    """A 4-frame 320x240 TUM folder from the sample, a config, a tiny CamVid layout."""
    from PIL import Image

    seq = root / "seq"
    (seq / "rgb").mkdir(parents=True)
    (seq / "depth").mkdir()
    lines = (SAMPLE / "associations.txt").read_text().splitlines()[:FRAMES]
    for line in lines:
        _, rgb, _, depth = line.split()
        Image.open(SAMPLE / rgb).resize((320, 240), Image.BILINEAR).save(seq / rgb, quality=90)
        d = np.asarray(Image.open(SAMPLE / depth))[::2, ::2].astype(np.uint16)
        Image.fromarray(d).save(seq / depth)
    (seq / "associations.txt").write_text("\n".join(lines) + "\n")
    (seq / "camera.yaml").write_text(
        "width: 320\nheight: 240\nfx: 262.75\nfy: 262.75\ncx: 160.0\ncy: 120.0\n"
        "distortion: [0.0, 0.0, 0.0, 0.0, 0.0]\ndepth_scale: 5000.0\n"
        "depth_camera: {fx: 292.5, fy: 292.5, cx: 160.0, cy: 120.0}\n"
    )
    stamps = {line.split()[0] for line in lines}
    gt = [
        g
        for g in (SAMPLE / "groundtruth.txt").read_text().splitlines()
        if g and not g.startswith("#") and g.split()[0] in stamps
    ]
    (seq / "groundtruth.txt").write_text("\n".join(gt) + "\n")
    (root / "trajectory.txt").write_text("\n".join(gt) + "\n")
    (root / "config.yaml").write_text((ROOT / "configs" / "default.yaml").read_text() + "\n")
    camvid = root / "camvid"
    rng = np.random.default_rng(0)
    for split in ("train", "val"):
        (camvid / split / "images").mkdir(parents=True)
        (camvid / split / "labels").mkdir()
        for k in range(2):
            name = f"0006R0_f{k:05d}.png"
            Image.fromarray(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)).save(
                camvid / split / "images" / name
            )
            Image.fromarray(rng.integers(0, 11, (48, 64), dtype=np.uint8)).save(
                camvid / split / "labels" / name
            )
    shutil.copy(ROOT / "configs" / "labels" / "camvid.yaml", root / "classes.yaml")


# --- mutations ----------------------------------------------------------------------------


def mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    b = bytearray(data)
    op = rng.randrange(8)
    if not b:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
    if op == 0:  # bit flips
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
    elif op == 1:  # truncation
        b = b[: rng.randrange(len(b))]
    elif op == 2:  # random bytes over a region
        i = rng.randrange(len(b))
        for j in range(i, min(len(b), i + rng.randint(1, 64))):
            b[j] = rng.randrange(256)
    elif op == 3:  # inserted random bytes
        i = rng.randrange(len(b) + 1)
        b[i:i] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
    elif op == 4:  # a repeated block
        i = rng.randrange(len(b))
        block = b[i : i + rng.randint(1, 256)]
        b[i:i] = block * rng.randint(1, 4)
    elif op == 5:  # zeroed region
        i = rng.randrange(len(b))
        b[i : i + rng.randint(1, 512)] = bytes(min(len(b) - i, 512))
    elif op == 6:  # extreme bytes
        for _ in range(rng.randint(1, 8)):
            b[rng.randrange(len(b))] = rng.choice([0x00, 0xFF, 0x7F, 0x80])
    else:  # empty or garbage appended
        b = b if rng.random() < 0.5 else bytearray()
        b += bytes(rng.randrange(256) for _ in range(rng.randint(0, 32)))
    return bytes(b)


_NUMBER = re.compile(r"-?\d+(\.\d*)?(e-?\d+)?")


def mutate_text(text: str, rng: random.Random) -> bytes:
    if rng.random() < 0.3:
        return mutate_bytes(text.encode(), rng)
    lines = text.splitlines()
    for _ in range(rng.randint(1, 3)):
        op = rng.randrange(6)
        if not lines:
            lines = [rng.choice(EXTREMES)]
        i = rng.randrange(len(lines))
        if op <= 2:  # a number becomes an extreme or garbage
            numbers = list(_NUMBER.finditer(lines[i]))
            if numbers:
                m = rng.choice(numbers)
                lines[i] = lines[i][: m.start()] + rng.choice(EXTREMES) + lines[i][m.end() :]
        elif op == 3:
            del lines[i]
        elif op == 4:
            lines.insert(i, lines[rng.randrange(len(lines))])
        else:
            words = lines[i].split()
            if words:
                del words[rng.randrange(len(words))]
            lines[i] = " ".join(words)
    return ("\n".join(lines) + "\n").encode()


def mutate_file(path: Path, rng: random.Random, text: bool) -> None:
    data = path.read_bytes()
    path.write_bytes(mutate_text(data.decode(), rng) if text else mutate_bytes(data, rng))


# --- one case -----------------------------------------------------------------------------


def case_kind(seed: int, index: int) -> str:
    return KINDS[index % len(KINDS)]


def run_case(corpus: Path, seed: int, index: int, verbose: bool = False) -> tuple[str, str]:
    """(outcome, detail) of case `index`; the corpus is copied, so cases never interact."""
    from semnav.cli import app
    from typer.testing import CliRunner

    rng = random.Random(seed * 1_000_003 + index)
    kind = case_kind(seed, index)
    work = Path(tempfile.mkdtemp(prefix="semnav-fuzz-"))
    try:
        shutil.copytree(corpus, work, dirs_exist_ok=True)
        seq = work / "seq"
        out = work / "out"
        if kind == "api_frame":
            return _api_case(seq, rng)
        args: list[str]
        if kind in ("rgb_image", "depth_image"):
            folder = seq / ("rgb" if kind == "rgb_image" else "depth")
            mutate_file(rng.choice(sorted(folder.iterdir())), rng, text=False)
            args = ["run", str(seq), "--out", str(out), "--no-evaluate"]
        elif kind == "camera_yaml":
            mutate_file(seq / "camera.yaml", rng, text=True)
            args = ["run", str(seq), "--out", str(out), "--no-evaluate"]
        elif kind == "config_yaml":
            mutate_file(work / "config.yaml", rng, text=True)
            args = ["run", str(seq), "--out", str(out), "--no-evaluate"]
            args += ["--config", str(work / "config.yaml")]
        elif kind == "associations":
            mutate_file(seq / "associations.txt", rng, text=True)
            args = ["run", str(seq), "--out", str(out), "--no-evaluate"]
        elif kind == "groundtruth":
            mutate_file(seq / "groundtruth.txt", rng, text=True)
            args = ["eval", str(seq / "groundtruth.txt"), str(work / "trajectory.txt")]
            args += ["--sim3"] if rng.random() < 0.5 else []
        elif kind == "trajectory":
            mutate_file(work / "trajectory.txt", rng, text=True)
            args = ["eval", str(seq / "groundtruth.txt"), str(work / "trajectory.txt")]
        else:
            camvid = work / "camvid"
            if kind == "seg_image":
                mutate_file(
                    rng.choice(sorted((camvid / "val" / "images").iterdir())), rng, text=False
                )
            elif kind == "seg_label":
                mutate_file(
                    rng.choice(sorted((camvid / "val" / "labels").iterdir())), rng, text=False
                )
            else:
                mutate_file(work / "classes.yaml", rng, text=True)
            args = ["eval-seg", str(MODEL), "--data", str(camvid), "--threads", "1"]
            args += ["--class-table", str(work / "classes.yaml")]
        result = CliRunner().invoke(app, args)
        if verbose:
            print(result.output)
        if result.exception is not None and not isinstance(result.exception, SystemExit):
            return "unexpected", f"{type(result.exception).__name__}: {result.exception}"
        if result.exit_code == 0:
            report = out / "report.json"
            if args[0] == "run" and json.loads(report.read_text())["skipped"] > 0:
                return "skipped", json.loads(report.read_text())["skipped_frames"][0]["error"]
            return "ok", ""
        lines = [line for line in result.output.splitlines() if line.startswith("error:")]
        if result.exit_code in (2, 3) and lines:
            return "refused", lines[-1][:200]
        return "unexpected", f"exit {result.exit_code}: {result.output.strip()[-300:]}"
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _api_case(seq: Path, rng: random.Random) -> tuple[str, str]:
    """The Python API with a mutated frame: wrong dtypes, shapes, NaN depth, odd strides."""
    import semnav
    from semnav.errors import SemnavError
    from semnav.sources import RGBDFrame

    source = semnav.open_source(seq)
    system = semnav.System(source.camera)
    frames = [f for f in source.frames() if isinstance(f, RGBDFrame)]
    frame = frames[0]
    rgb, depth = frame.rgb.copy(), frame.depth.copy()
    op = rng.randrange(8)
    if op == 0:
        depth[rng.randrange(depth.shape[0]), :] = rng.choice([np.nan, np.inf, -1.0, 1e30])
    elif op == 1:
        rgb = rgb[:, :, :2] if rng.random() < 0.5 else rgb[..., None]
    elif op == 2:
        depth = depth[: rng.randrange(1, depth.shape[0])]
    elif op == 3:
        rgb = rgb[::2, ::2]
    elif op == 4:
        rgb = rgb.astype(rng.choice([np.float32, np.uint16, np.int8]))
    elif op == 5:
        depth = depth.astype(rng.choice([np.float64, np.uint16, np.int32]))
    elif op == 6:
        rgb = np.zeros((0, 0, 3), np.uint8)
    else:
        depth = np.full_like(depth, rng.choice([0.0, np.nan, 1e-30, 100.0]))
    stamp = rng.choice([frame.timestamp, float("nan"), float("inf"), -1.0, 1e18])
    try:
        system.track(RGBDFrame(0, stamp, rgb, depth))
        for f in frames[1:]:
            system.track(f)
    except SemnavError as error:
        return "refused", str(error)[:200]
    except Exception as error:  # noqa: BLE001 - the API's error contract is what is tested
        return "unexpected", f"{type(error).__name__}: {error}"
    return "ok", ""


# --- workers and the watchdog -------------------------------------------------------------


def worker(corpus: Path, seed: int, indices: list[int]) -> None:
    """Runs cases, one JSON line before ("start") and after each, so the parent sees hangs
    and crashes as a start with no end."""
    import logging

    logging.disable(logging.CRITICAL)
    for index in indices:
        print(json.dumps({"start": index}), flush=True)
        outcome, detail = run_case(corpus, seed, index)
        print(json.dumps({"index": index, "outcome": outcome, "detail": detail}), flush=True)


def run_all(
    cases: int, seed: int, workers: int = 2, timeout_s: float = 60.0
) -> tuple[dict[str, Counter], list[dict]]:
    """Runs `cases` cases; (outcome counts by kind, the unexpected / crash / hang cases)."""
    corpus = Path(tempfile.mkdtemp(prefix="semnav-fuzz-corpus-"))
    build_corpus(corpus)
    pending = list(range(cases))
    shares = [pending[k::workers] for k in range(workers)]
    counts: dict[str, Counter] = defaultdict(Counter)
    problems: list[dict] = []
    try:
        queues = [list(share) for share in shares if share]
        procs: dict[int, tuple[subprocess.Popen, list[int], dict]] = {}

        def start(k: int) -> None:
            todo = queues[k]
            if not todo:
                return
            cmd = [sys.executable, "-m", "tests.fuzz.cli_fuzz", "--worker", str(corpus)]
            cmd += ["--seed", str(seed), "--indices", ",".join(map(str, todo))]
            p = subprocess.Popen(
                cmd,
                cwd=ROOT,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
                env={**os.environ, "PYTHONPATH": str(ROOT)},
            )
            procs[k] = (p, todo, {"current": None, "since": time.monotonic()})

        def record(k: int, index: int, outcome: str, detail: str) -> None:
            kind = case_kind(seed, index)
            counts[kind][outcome] += 1
            if outcome in ("unexpected", "crash", "hang"):
                problems.append(
                    {"index": index, "kind": kind, "outcome": outcome, "detail": detail}
                )
            procs[k][1].remove(index)
            procs[k][2]["current"] = None

        def restart(k: int) -> None:
            del procs[k]
            start(k)

        for k in range(len(queues)):
            start(k)
        while procs:
            streams = {p.stdout.fileno(): k for k, (p, _, _) in procs.items()}
            ready, _, _ = select.select(list(streams), [], [], 1.0)
            for fd in ready:
                k = streams[fd]
                p, _, state = procs[k]
                line = p.stdout.readline()
                if not line:  # the worker ended; inside a case, it died there
                    p.wait()
                    if state["current"] is not None:
                        record(k, state["current"], "crash", f"exit {p.returncode}")
                    restart(k)
                    continue
                msg = json.loads(line)
                if "start" in msg:
                    state["current"], state["since"] = msg["start"], time.monotonic()
                else:
                    record(k, msg["index"], msg["outcome"], msg["detail"])
            now = time.monotonic()
            for k, (p, _, state) in list(procs.items()):
                if state["current"] is not None and now - state["since"] > timeout_s:
                    p.kill()
                    p.wait()
                    record(k, state["current"], "hang", f"no answer in {timeout_s:.0f} s")
                    restart(k)
    finally:
        shutil.rmtree(corpus, ignore_errors=True)
    return counts, problems


def table(counts: dict[str, Counter], seed: int, seconds: float) -> str:
    rows = [
        "| input kind | cases | " + " | ".join(OUTCOMES) + " |",
        "|---" * (len(OUTCOMES) + 2) + "|",
    ]
    total = Counter()
    for kind in KINDS:
        c = counts.get(kind, Counter())
        total.update(c)
        rows.append(
            f"| {kind} | {sum(c.values())} | " + " | ".join(str(c[o]) for o in OUTCOMES) + " |"
        )
    rows.append(f"| **all** | **{sum(total.values())}** | " + " | ".join(f"**{total[o]}**" for o in OUTCOMES) + " |")  # fmt: skip
    return (
        f"Mutation fuzzing through the CLI and the Python API (`python -m tests.fuzz.cli_fuzz`, "
        f"seed {seed}, {seconds / 60:.1f} min on this machine, 2 workers)\n\n"
        + "\n".join(rows)
        + "\n"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=300)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds a case may take")
    parser.add_argument("--table", type=Path, help="write the result table (markdown) here")
    parser.add_argument("--only", type=int, help="run one case in this process and show it")
    parser.add_argument("-v", "--verbose", action="store_true")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--indices", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker, args.seed, [int(i) for i in args.indices.split(",") if i])
        return 0
    if args.only is not None:
        corpus = Path(tempfile.mkdtemp(prefix="semnav-fuzz-corpus-"))
        build_corpus(corpus)
        print(case_kind(args.seed, args.only), *run_case(corpus, args.seed, args.only, True))
        shutil.rmtree(corpus, ignore_errors=True)
        return 0
    start = time.monotonic()
    counts, problems = run_all(args.cases, args.seed, args.workers, args.timeout)
    text = table(counts, args.seed, time.monotonic() - start)
    print(text)
    for problem in problems:
        print(json.dumps(problem))
    if args.table:
        args.table.write_text(text)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
