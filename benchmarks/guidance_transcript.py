"""A run's guidance as a readable transcript with its timings (from guidance.jsonl and
report.json of `semnav run`), so a person can judge whether it reads sensibly.

    .venv/bin/python benchmarks/guidance_transcript.py RUN_DIR --title NAME --out FILE.md
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def transcript(run: Path, title: str, command: str) -> str:
    report = json.loads((run / "report.json").read_text())
    g = report["guidance"]
    records = [json.loads(x) for x in (run / "guidance.jsonl").read_text().splitlines() if x]
    lines = [
        f"# Guidance transcript: {title}",
        "",
        f"Command: `{command}`",
        "",
        f"{report['frames']} frames, {report['tracked']} tracked, "
        f"{report['frames_per_second']:.1f} frames/s; tracking "
        f"{report['timings']['track_total']['median_ms']:.1f} ms median, "
        f"{report['timings']['track_total']['p95_ms']:.1f} ms p95. Speech: {g['speech']}; "
        f"{g['sentences']} sentences said, {g['sentences_dropped']} dropped as stale; guidance "
        f"frames dropped: {g['frames_dropped']}.",
    ]
    for key, label in (
        ("safety_latency_ms", "frame arrival to a safety sentence's audio ready"),
        ("safety_start_after_ms", "... to its start, waiting for the voice included"),
    ):
        if g.get(key):
            lines.append(f"- {label}: median {g[key]['median']:.0f} ms, p95 {g[key]['p95']:.0f} ms")
    lines += [
        "",
        "| time (s) | motion | priority | said | dist (m) | bearing (°) |",
        "|---|---|---|---|---|---|",
    ]
    for r in records:
        when = "dropped" if r["dropped"] else f"{r['timeline_s']:.1f}"
        dist = "" if r["distance_m"] is None else f"{r['distance_m']:.2f}"
        bearing = "" if r["bearing_deg"] is None else f"{r['bearing_deg']:.0f}"
        lines.append(
            f"| {when} | {r['motion']} | {r['priority']} | {r['text']} | {dist} | {bearing} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("run", type=Path)
    parser.add_argument("--title", required=True)
    parser.add_argument("--command", default="semnav run ...")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    text = transcript(args.run, args.title, args.command)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
