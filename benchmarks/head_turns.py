"""Head turns: a head-worn camera at 10 Hz turning at 50-150 deg/s, 5, 10 and 15 degrees between
frames, with motion blur (each image averages renders over a 30 ms exposure). Rendered with
`synthetic_room` (the sample's photographs on a box room's walls, exact depth); the head also
nods and sways a little. Reports frames with a pose, lost frames, maps, and the error of the
poses reported OK (after aligning the main map's trajectory; a pose more than 10 cm off would
mislead the wearer). Writes benchmarks/results/head_turns.md.

    .venv/bin/python benchmarks/head_turns.py [--turns 1.5]
"""

from __future__ import annotations

import argparse
import datetime
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from slam import cpu_model, frames_ms  # noqa: E402
from synthetic_room import write_sequence  # noqa: E402

from semnav.config import CameraConfig, SystemConfig  # noqa: E402
from semnav.eval import evaluate_trajectory  # noqa: E402
from semnav.sources import open_source  # noqa: E402
from semnav.system import System  # noqa: E402

RATE = 10.0  # Hz, a wearable's low-power frame rate
EXPOSURE = 0.03  # seconds of blur


def head(step_deg: float):
    """Turning on the spot at `step_deg` per frame, with a slight nod and sway."""
    rate = np.radians(step_deg) * RATE  # rad/s

    def pose(s: float) -> tuple[Rotation, np.ndarray]:
        R = Rotation.from_euler("yxz", [rate * s, 0.08 * np.sin(1.3 * s), 0.03 * np.sin(0.9 * s)])
        t = np.array([0.05 * np.sin(0.7 * s), 0.02 * np.sin(2.0 * s), 0.05 * np.cos(0.5 * s)])
        return R, t

    return pose


DEPTH_NOISE = 0.0014  # sigma_z / z^2 of a Kinect-class sensor (Khoshelham & Elberink 2012)
DEFAULT_NOISE = CameraConfig.model_fields["depth_noise"].default
DEFAULT_SPREAD = CameraConfig.model_fields["depth_spread_noise"].default


def run(
    folder: Path,
    step_deg: float,
    loop_closing: bool,
    work: Path,
    depth_noise: float = DEFAULT_NOISE,
    depth_spread_noise: float = DEFAULT_SPREAD,
    config: SystemConfig | None = None,
    paced: bool = False,
) -> dict:
    camera = (folder / "camera.yaml").read_text().split("depth_noise")[0]
    (folder / "camera.yaml").write_text(
        camera + f"depth_noise: {depth_noise}\ndepth_spread_noise: {depth_spread_noise}\n"
    )
    source = open_source(folder)
    config = config.model_copy(deep=True) if config is not None else SystemConfig()
    config.semantics.segment = False
    config.places.loop_closing = loop_closing
    if paced:
        # A live camera: frames come at their own pace and none waits for the mapper (what
        # `semnav run` does with a camera), so corrections run beside tracking.
        config.mapping.wait_for_mapper_max_s = 0.0
    system = System(source.camera, config)
    states = []
    start = time.perf_counter()
    for k, frame in enumerate(source.frames()):
        if paced:
            time.sleep(max(0.0, k / RATE - (time.perf_counter() - start)))
        states.append(system.track(frame).state)
    system.finish()
    stats = system.stats()
    system.save_trajectory(work / "estimate.txt")
    out = {
        "step": step_deg,
        "loop_closing": loop_closing,
        "depth_noise": depth_noise,
        "depth_spread_noise": depth_spread_noise,
        "loops": stats["loops_closed"],
        "frames": len(states),
        "posed": sum(s == "ok" for s in states),
        "lost": sum(s != "ok" for s in states),
        "main": len(system.trajectory()[0]),
        "maps": stats["maps_created"],
        "merged": stats["maps_merged"],
        "relocalisations": stats["relocalisations"],
        "wait_timeouts": stats.get("mapper_wait_timeouts", 0),
        "track_ms": stats["timings_ms"].get("track_total", []),
        "during_ms": stats["timings_ms"].get("track_during_correction", []),
    }
    if out["main"] >= 3:
        metrics = evaluate_trajectory(folder / "groundtruth.txt", work / "estimate.txt")
        out["ate_cm"] = 100 * metrics.ate_rmse
        out["max_cm"] = 100 * metrics.ate_max
    return out


def _residual(r: dict) -> str:
    if not r["depth_noise"]:
        return "ORB-SLAM"
    spread = r.get("depth_spread_noise", 0.0)
    default = (r["depth_noise"], spread) == (DEFAULT_NOISE, DEFAULT_SPREAD)
    return (
        f"noise {r['depth_noise']:g}"
        + (f", spread x{spread:g}" if spread else "")
        + (" (the default)" if default else "")
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--turns", type=float, default=1.5, help="Full turns per sequence.")
    parser.add_argument("--steps", default="5,10,15")
    parser.add_argument(
        "--depth",
        default=f"0:0,{DEPTH_NOISE}:0,{DEFAULT_NOISE}:{DEFAULT_SPREAD}",
        help="depth_noise:depth_spread_noise pairs to run, comma-separated",
    )
    parser.add_argument(
        "--repeat-gaps",
        default="0.15,0.05",
        help="mapping.wait_for_mapper_gap_s values for the repeated 10-degree runs ('' skips)",
    )
    parser.add_argument("--rounds", type=int, default=3, help="repeated runs per gap")
    parser.add_argument(
        "--no-paced",
        dest="paced",
        action="store_false",
        help="skip the runs at the camera's pace without waiting for the mapper",
    )
    parser.add_argument(
        "--no-loop-off",
        dest="loop_off",
        action="store_false",
        help="skip the runs with loop closing off (default depth residual)",
    )
    args = parser.parse_args()
    start = time.perf_counter()
    rows, repeats, paced = [], [], []
    for step in [float(s) for s in args.steps.split(",")]:
        with tempfile.TemporaryDirectory() as work:
            folder = Path(work) / "turn"
            frames = int(round(360 * args.turns / step)) + 1
            write_sequence(folder, frames, 520.0, head(step), RATE, EXPOSURE, 3)
            pairs = [tuple(float(x) for x in p.split(":")) for p in args.depth.split(",")]
            for noise, spread in pairs:
                r = run(folder, step, True, Path(work), noise, spread)
                print(r, flush=True)
                rows.append(r)
            if args.loop_off:
                # The turn comes round to where it began: what closing that loop is worth.
                r = run(folder, step, False, Path(work))
                print(r, flush=True)
                rows.append(r)
            if args.paced:
                r = run(folder, step, True, Path(work), paced=True)
                print(r, flush=True)
                paced.append(r)
            if step == 10.0 and args.repeat_gaps:
                # Threaded runs differ by timing: how much, with and without the wait.
                for k in range(args.rounds):
                    for gap in (float(g) for g in args.repeat_gaps.split(",")):
                        config = SystemConfig()
                        config.mapping.wait_for_mapper_gap_s = gap
                        r = run(folder, step, True, Path(work), config=config)
                        r.update(gap=gap, round=k + 1)
                        print(r, flush=True)
                        repeats.append(r)
    lines = [
        "# Head turns at 10 Hz with motion blur (benchmarks/head_turns.py)",
        "",
        f"{datetime.date.today()}, {cpu_model()}, Python {platform.python_version()}, "
        f"{time.perf_counter() - start:.0f} s. {args.turns} turns on the spot in a rendered room, "
        f"{EXPOSURE * 1000:.0f} ms exposure blur, threaded system with the shipped vocabulary, "
        "segmentation off. ATE over the main map's frames after SE3 alignment. Depth residual: "
        "ORB-SLAM's virtual right-image coordinate whitened like a keypoint (camera "
        "`depth_noise: 0`), or the disparity bf/z with the noise of a Kinect-class "
        f"sensor (`depth_noise: {DEPTH_NOISE}`, sigma_z = {DEPTH_NOISE} z^2: "
        f"{DEPTH_NOISE * 0.08 * 520:.3f} px of disparity here) or the default "
        f"(`depth_noise: {DEFAULT_NOISE}`, {DEFAULT_NOISE * 0.08 * 520:.3f} px); 'spread xK': "
        "`depth_spread_noise: K`, K times the keypoint's 5x5 depth range added to sigma_z.",
        "",
        "| degrees per frame | deg/s | depth residual | loop closing | frames | posed (any map) | lost | main map frames | maps made / merged | loops closed | relocalisations | ATE cm | max error cm |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ate = f"{r['ate_cm']:.2f} | {r['max_cm']:.2f}" if "ate_cm" in r else "- | -"
        lines.append(
            f"| {r['step']:g} | {r['step'] * RATE:.0f} "
            f"| {_residual(r)} "
            f"| {'on' if r['loop_closing'] else 'off'} | {r['frames']} | {r['posed']} | {r['lost']} "
            f"| {r['main']} | {r['maps']} / {r['merged']} | {r['loops']} | {r['relocalisations']} | {ate} |"
        )
    if repeats:
        lines += [
            "",
            "The 10-degree sequence again, default depth residual, run after run (threaded: the "
            "results depend on how far tracking runs ahead of local mapping). Frames more than "
            "`mapping.wait_for_mapper_gap_s` apart wait for the mapper (at most 0.5 s); 0.05 s "
            "is the default, 0.15 s was.",
            "",
            "| wait_for_mapper_gap_s | run | posed | loops closed | waits timed out | ATE cm | max error cm |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in sorted(repeats, key=lambda r: (-r["gap"], r["round"])):
            ate = f"{r['ate_cm']:.2f} | {r['max_cm']:.2f}" if "ate_cm" in r else "- | -"
            lines.append(
                f"| {r['gap']:g} | {r['round']} | {r['posed']}/{r['frames']} | {r['loops']} "
                f"| {r['wait_timeouts']} | {ate} |"
            )
    if paced:
        lines += [
            "",
            f"At the camera's pace ({RATE:g} Hz, frames fed at their timestamps) with no wait for "
            "the mapper, as a live camera runs: loop corrections and bundle adjustments run on "
            "the other core while frames are tracked. Default depth residual; tracking ms per "
            "frame, and over the frames whose track() call overlapped a loop correction (pose "
            "graph, then the global BA: both solve with the map lock free and take it to write "
            "their result).",
            "",
            "| degrees per frame | posed | loops closed | ATE cm | max error cm | track ms median / p95 | tracked during a correction: frames, ms median / p95 / max |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in paced:
            ate = f"{r['ate_cm']:.2f} | {r['max_cm']:.2f}" if "ate_cm" in r else "- | -"
            lines.append(
                f"| {r['step']:g} | {r['posed']}/{r['frames']} | {r['loops']} | {ate} "
                f"| {np.percentile(r['track_ms'], 50):.1f} / {np.percentile(r['track_ms'], 95):.1f} "
                f"| {frames_ms(r['during_ms'])} |"
            )
    out = ROOT / "benchmarks" / "results" / "head_turns.md"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
