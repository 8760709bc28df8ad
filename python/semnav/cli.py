"""The `semnav` command line."""

from __future__ import annotations

import functools
import json
import logging
import math
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from semnav._version import __version__
from semnav.errors import ConfigError, SourceError, describe, expected

app = typer.Typer(add_completion=False, no_args_is_help=True, help="semnav: semantic RGB-D SLAM")

EXIT_ERROR = 2  # bad input: the message names it
EXIT_NOTHING_TRACKED = 3  # the run finished but no frame has a pose; the message says why
EXIT_INTERNAL = 4  # an error semnav did not expect: a bug, reported as one
EXIT_SOURCE_FAILED = 5  # serve: the camera failed or went away for good
EXIT_INTERRUPTED = {"SIGINT": 130, "SIGTERM": 143}  # 128 + signal number, as shells report

_verbose = False
Command = TypeVar("Command", bound=Callable[..., Any])


def user_facing(command: Command) -> Command:
    """The CLI's one error boundary: any failure becomes one line on stderr naming the input
    and the problem, and a non-zero exit; `-v` adds the traceback."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except (typer.Exit, typer.Abort, typer.TyperException):
            raise  # typer's own exits and usage errors
        except KeyboardInterrupt:
            typer.secho("interrupted", fg=typer.colors.YELLOW, err=True)
            raise typer.Exit(code=EXIT_INTERRUPTED["SIGINT"]) from None
        except Exception as error:  # noqa: BLE001 - this is the boundary
            if _verbose:
                traceback.print_exc()
            typer.secho(f"error: {describe(error)}", fg=typer.colors.RED, err=True)
            raise typer.Exit(code=EXIT_ERROR if expected(error) else EXIT_INTERNAL) from None

    return wrapper  # type: ignore[return-value]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"semnav {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool | None,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = None,
    verbose: Annotated[
        bool, typer.Option("--verbose", "-v", help="Log info messages; tracebacks on errors.")
    ] = False,
) -> None:
    global _verbose
    _verbose = verbose
    logging.basicConfig(
        level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(message)s"
    )


def _names(text: str) -> list[str]:
    """A comma-separated option as its non-empty, stripped parts."""
    return [part.strip() for part in text.split(",") if part.strip()]


def _channels(text: str) -> tuple[int, int, int]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise ConfigError(
            f"--channels '{text}': expected three comma-separated integers, e.g. 16,64,128"
        )
    return values  # type: ignore[return-value]


@app.command()
@user_facing
def run(
    source: Annotated[
        str,
        typer.Argument(
            help="Sequence folder (TUM RGB-D or 7-Scenes), a RealSense .bag / .db3 recording, "
            "or a camera: realsense[:SERIAL], oak[:ID], openni2."
        ),
    ],
    out: Annotated[str, typer.Option("--out", "-o", help="Output folder.")],
    config: Annotated[Path | None, typer.Option(help="YAML config overriding defaults.")] = None,
    camera: Annotated[
        str | None, typer.Option(help="Camera preset name or YAML file; overrides camera.yaml.")
    ] = None,
    max_frames: Annotated[int | None, typer.Option(min=1, help="Stop after N frames.")] = None,
    evaluate: Annotated[
        bool, typer.Option(help="Evaluate against ground truth if present.")
    ] = True,
    realtime: Annotated[
        bool,
        typer.Option(help="Feed frames no faster than their timestamps, as a live camera would."),
    ] = False,
    overwrite: Annotated[
        bool, typer.Option(help="Replace an earlier run in OUT (its files are removed first).")
    ] = False,
    segment: Annotated[
        bool | None,
        typer.Option(help="Segment each keyframe and label the map (default: config, on)."),
    ] = None,
    seg_model: Annotated[
        Path | None, typer.Option(help="ONNX segmentation model (default: the shipped one).")
    ] = None,
    scene: Annotated[
        str | None,
        typer.Option(help="indoor or outdoor: which classes are believed (default: indoor)."),
    ] = None,
    class_table: Annotated[
        str | None, typer.Option(help="Class table of the model (default: its metadata).")
    ] = None,
    rerun: Annotated[bool, typer.Option(help="Show the run live in a Rerun viewer.")] = False,
    rerun_save: Annotated[
        Path | None, typer.Option(help="Record the run for the Rerun viewer (.rrd file).")
    ] = None,
    speak: Annotated[
        str | None,
        typer.Option(
            help="Guidance speech: espeak, piper, wav (guidance.wav only) or none "
            "(guidance.jsonl only); default: config, espeak."
        ),
    ] = None,
    verbosity: Annotated[
        str | None, typer.Option(help="Guidance: quiet (safety only), normal or chatty.")
    ] = None,
    units: Annotated[str | None, typer.Option(help="Distances in metres, feet or steps.")] = None,
    language: Annotated[
        str | None, typer.Option(help="Guidance language (configs/guidance/LANG.yaml): en, de.")
    ] = None,
    guidance: Annotated[
        bool | None, typer.Option(help="Spoken guidance (default: config, on).")
    ] = None,
    map_in: Annotated[
        Path | None, typer.Option(help="Start from a map saved by an earlier run (--map-out).")
    ] = None,
    map_out: Annotated[
        Path | None, typer.Option(help="Save the map at the end (also when interrupted).")
    ] = None,
    localize: Annotated[
        bool, typer.Option(help="Track against --map-in without changing it (no new keyframes).")
    ] = False,
    reconnect: Annotated[
        bool, typer.Option(help="A camera that is unplugged is waited for, not the end.")
    ] = False,
) -> None:
    """Track a sequence or a camera, label its map, guide the wearer, and write trajectory,
    keyframes, semantic points, objects, guidance, config and report to OUT."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from semnav.config import load_system_config
    from semnav.pipeline import run_sequence
    from semnav.semantic_map import open_segmentation
    from semnav.sources import open_source

    if not out.strip():
        raise ConfigError("--out is empty; name an output folder")
    cfg = load_system_config(config)
    if localize:
        if map_in is None:
            raise ConfigError("--localize needs --map-in FILE: the map to localise in")
        cfg.localization_only = True
    if segment is not None:
        cfg.semantics.segment = segment
    if scene is not None:
        if scene not in ("indoor", "outdoor"):
            raise ConfigError(f"--scene '{scene}': expected indoor or outdoor")
        cfg.semantics.scene = scene
    _guidance_options(cfg, guidance, speak, verbosity, units, language)
    src = open_source(source, camera, reconnect=reconnect)
    segmentation, segmentation_off = open_segmentation(
        cfg.semantics, src.camera, seg_model, class_table
    )
    viewer = None
    if rerun or rerun_save is not None:
        from semnav.viz import RerunViewer

        if rerun_save is not None and rerun_save.suffix != ".rrd":
            raise ConfigError(f"--rerun-save {rerun_save}: expected a .rrd file")
        colours = None
        if segmentation is not None:
            colours = [tuple(c) for c in segmentation.classes.palette().tolist()]
        viewer = RerunViewer(src.camera, spawn=rerun, save=rerun_save, class_colours=colours)
    bar = Progress(
        TextColumn("[bold]tracking"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TextColumn("{task.fields[fps]:.1f} frames/s"),
        TextColumn("{task.fields[state]}"),
        TimeRemainingColumn(),
        transient=True,
    )
    known = len(src) or None  # a camera's frame count is unknown
    task = bar.add_task(
        "run",
        total=known if max_frames is None else min(max_frames, known or max_frames),
        fps=0.0,
        state="",
    )

    def progress(done: int, total: int, state: str, fps: float) -> None:
        if not bar.live.is_started:  # shown from the first frame: checks fail without it
            bar.start()
        bar.update(task, completed=done, fps=fps, state=state)

    try:
        outputs = run_sequence(
            src,
            out,
            cfg,
            max_frames=max_frames,
            progress=progress,
            realtime=realtime,
            overwrite=overwrite,
            evaluate=evaluate,
            segmentation=segmentation,
            segmentation_off=segmentation_off,
            viewer=viewer,
            map_in=map_in,
            map_out=map_out,
        )
    finally:
        if bar.live.is_started:
            bar.stop()
        if viewer is not None:
            viewer.close()
    _print_run(outputs)


def _print_run(outputs: Any) -> None:
    """What `semnav run` and `semnav serve` print at the end of a run."""
    s = outputs.summary
    stream = s.get("source_stream")
    if stream and stream.get("ended") and not stream["ended"].startswith(("end of", "stopped")):
        typer.secho(f"source: {stream['ended']}; the outputs so far are written", err=True,
                    fg=typer.colors.YELLOW)  # fmt: skip
    if outputs.interrupted:
        typer.secho(
            f"interrupted by {s['interrupted_by']} after {s['frames']} frames; "
            "wrote what was tracked",
            fg=typer.colors.YELLOW,
            err=True,
        )
    typer.echo(
        f"{s['frames']} frames: {s['tracked']} tracked, {s['lost']} lost, "
        f"{s['not_initialized']} before the map started, {s['skipped']} skipped; "
        f"{s['keyframes']} keyframes, {s['map_points']} map points; "
        f"{s['frames_per_second']:.1f} frames/s"
    )
    if "track_total" in s["timings"]:
        t = s["timings"]["track_total"]
        typer.echo(f"tracking {t['median_ms']:.1f} ms median, {t['p95_ms']:.1f} ms p95 per frame")
    if stream and stream["live"]:
        typer.echo(
            f"camera: {stream['captured']} frames, {stream['dropped']} dropped while processing "
            f"was behind, {stream['missing']} missing; the newest pose at most "
            f"{stream['max_behind']} frames behind"
            + (f"; {stream['disconnects']} disconnects" if stream["disconnects"] else "")
        )
    if s["map"]["loaded"]:
        m = s["map"]["loaded"]
        depth = m.get("depth") or {}
        typer.echo(
            f"map {m['path']}: {m['keyframes']} keyframes loaded in {m['load_ms']:.0f} ms"
            + (
                f"; their depth too ({depth['keyframes']} keyframes, {depth['frames']} frames)"
                if depth.get("loaded")
                else f"; the navigation map starts from this walk ({depth['reason']})"
                if depth
                else ""
            )
        )
    if s["map"]["saved"]:
        m = s["map"]["saved"]
        depth = m.get("depth") or {}
        typer.echo(
            f"map saved to {m['path']}: {m['keyframes']} keyframes, {m['points']} points, "
            f"{m['bytes'] / 1e6:.1f} MB"
            + (
                f", their depth {depth['bytes'] / 1e6:.2f} MB beside it"
                if depth.get("saved")
                else ""
            )
        )
    atlas = s["atlas"]
    if (
        atlas["maps_created"] > 1
        or atlas["relocalisations"]
        or atlas["times_lost"]
        or atlas["loops_closed"]
        or atlas.get("tracked_by_depth")
        or atlas.get("places_refused_by_depth")
    ):
        others = [m for m in atlas["maps"][1:] if m["frames"]]
        typer.echo(
            f"atlas: lost {atlas['times_lost']} times, relocalised {atlas['relocalisations']} times, "
            f"{atlas['maps_created']} maps started, {atlas['maps_merged']} merged, "
            f"{atlas['loops_closed']} loops closed"
            + (
                f", {atlas['tracked_by_depth']} frames tracked by depth alone"
                f" ({atlas.get('tracked_by_depth_on_keyframes', 0)} aligned to keyframes)"
                if atlas.get("tracked_by_depth")
                else ""
            )
            + (
                f", {atlas['places_refused_by_depth']} look-alike places refused by depth"
                if atlas.get("places_refused_by_depth")
                else ""
            )
            + (
                "; unmerged: "
                + ", ".join(f"{m['trajectory']} ({m['frames']} frames)" for m in others)
                if others
                else ""
            )
        )
    sem = s["semantics"]
    if sem["enabled"]:
        lag = sem["lag"]
        by_class = ", ".join(f"{k} {v}" for k, v in sem["points_by_class"].items()) or "none"
        typer.echo(
            f"semantics ({sem['scene']}, {sem['class_table']}): {sem['keyframes_labelled']} of "
            f"{sem['keyframes_queued']} keyframes labelled ({sem['keyframes_dropped']} dropped"
            + (f", lag {lag['median_ms']:.0f} ms median" if lag else "")
            + f"); {sem['labelled_points']} of {sem['map_points']} map points labelled "
            f"({by_class})"
        )
    else:
        typer.echo(f"semantics: {sem['reason']}")
    nav = s["navigation"]
    if nav["enabled"]:
        from collections import Counter

        def listed(source: str) -> str:
            kinds = Counter(o["class"] for o in nav["objects"] if o["source"] == source)
            return ", ".join(f"{n} {k}" for k, n in kinds.most_common()) or "none"

        named = listed("labels")
        typer.echo(
            f"navigation: floor {nav['floor']['camera_height']:.2f} m below "
            f"{nav['floor'].get('camera', 'the first keyframe')}; "
            f"objects from depth: {listed('geometry')}; "
            + (f"named by the network: {named}; " if named != "none" else "")
            + "octree "
            f"{nav['octree']['occupied_voxels']} voxels, {nav['octree']['memory_mb']:.1f} MB; "
            "objects.json, octomap.ot, semantic_top_view.png"
        )
    else:
        typer.echo(f"navigation: {nav['reason']}")
    if "evaluation" in s:
        m = s["evaluation"]
        typer.echo(
            f"ATE RMSE {m['ate_rmse'] * 100:.2f} cm (median {m['ate_median'] * 100:.2f}, "
            f"max {m['ate_max'] * 100:.2f}) over {m['matched_poses']} poses; "
            f"plot {outputs.folder / s['top_view']}"
        )
    elif "evaluation_error" in s and s["tracked"] > 0:
        typer.secho(f"not evaluated: {s['evaluation_error']}", fg=typer.colors.YELLOW, err=True)
    _print_guidance(s["guidance"], outputs.folder)
    typer.echo(
        f"outputs in {outputs.folder}/ (trajectory.txt, keyframes.txt, config.yaml, report.json"
        + (", semantic_points.ply" if sem["enabled"] else "")
        + "".join(f", {name}" for name in s["guidance"].get("outputs", []))
        + ")"
    )
    if outputs.interrupted:
        raise typer.Exit(code=EXIT_INTERRUPTED.get(s["interrupted_by"], 130))
    if s["diagnosis"]:
        typer.secho(f"error: {s['diagnosis']}", fg=typer.colors.RED, err=True)
        raise typer.Exit(code=EXIT_NOTHING_TRACKED)


def _guidance_options(cfg: Any, on: bool | None, *values: str | None) -> None:
    """--guidance, --speak, --verbosity, --units, --language over the config, each checked
    by the config's own rules (so the message lists what is allowed)."""
    from pydantic import ValidationError

    from semnav.config import format_validation_error

    if on is not None:
        cfg.guidance.enabled = on
    for key, value in zip(("speak", "verbosity", "units", "language"), values):
        if value is None:
            continue
        try:
            setattr(cfg.guidance, key, value)
        except ValidationError as error:
            raise ConfigError(f"--{key} {value}: {format_validation_error(error)}") from None


TRANSCRIPT_LINES = 12


def _print_guidance(g: dict[str, Any], folder: Path) -> None:
    if not g["enabled"]:
        typer.echo(f"guidance: {g['reason']}")
        return
    latency = g["safety_latency_ms"]
    typer.echo(
        f"guidance ({g['speech'] or 'text only'}, {g['verbosity']}): {g['sentences']} sentences"
        + (
            f"; safety latency {latency['median']:.0f} ms median, {latency['p95']:.0f} ms p95"
            if latency
            else ""
        )
        + ("" if g["floor_found"] else "; no floor found, so no warnings")
        + (f"; {g['failed']}" if g["failed"] else "")
    )
    for note in g["notes"]:
        typer.secho(f"guidance: {note}", fg=typer.colors.YELLOW, err=True)
    path = folder / "guidance.jsonl"
    if not path.is_file():
        return
    lines = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    said = sorted((r for r in lines if not r["dropped"]), key=lambda r: r["timeline_s"])
    for r in said[:TRANSCRIPT_LINES]:
        typer.echo(f"  {r['timeline_s']:6.1f} s  [{r['priority']}] {r['text']}")
    if len(said) > TRANSCRIPT_LINES:
        typer.echo(f"  ... {len(said) - TRANSCRIPT_LINES} more in guidance.jsonl")


@app.command()
@user_facing
def ask(
    run: Annotated[Path, typer.Argument(help="A run folder of `semnav run` (or objects.json).")],
    question: Annotated[
        str,
        typer.Argument(help='What to find ("where is the door?") or "what is around me?"'),
    ],
    language: Annotated[str, typer.Option(help="Phrase table: en, de or a YAML file.")] = "en",
    units: Annotated[str, typer.Option(help="metres, feet or steps.")] = "metres",
    speak: Annotated[
        bool, typer.Option(help="Also say the answer on the sound card (espeak-ng).")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the answer as JSON.")] = False,
) -> None:
    """Answer "where is ...?" or "what is around me?" from a run's objects and its last pose."""
    from semnav.guidance import ask as ask_map
    from semnav.guidance import load_phrases

    if units not in ("metres", "feet", "steps"):
        raise ConfigError(f"--units {units}: expected metres, feet or steps")
    phrases = load_phrases(language)
    answer = ask_map(run, question, phrases, units)  # type: ignore[arg-type]
    if as_json:
        typer.echo(
            json.dumps(
                {
                    "answer": answer.text,
                    "kind": answer.kind,
                    "objects": [
                        {k: o[k] for k in ("id", "class", "distance", "bearing_deg") if k in o}
                        for o in answer.objects
                    ],
                },
                indent=2,
            )
        )
    else:
        typer.echo(answer.text)
    if speak:
        from semnav.guidance.speech import EspeakSpeech, LivePlayer, pan, sound_card

        no_card = sound_card()
        if no_card:
            typer.secho(f"not spoken: {no_card}", fg=typer.colors.YELLOW, err=True)
            return
        player = LivePlayer()
        player.play(pan(EspeakSpeech(phrases.espeak_voice).synthesize(answer.text), None), 1)
        player.close()


@app.command()
@user_facing
def record(
    source: Annotated[
        str,
        typer.Argument(
            help="A camera (realsense[:SERIAL], oak[:ID], openni2), a RealSense .bag / .db3 "
            "recording or a sequence folder."
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="The TUM RGB-D folder to write.")],
    max_frames: Annotated[int | None, typer.Option(min=1, help="Stop after N frames.")] = None,
    camera: Annotated[
        str | None, typer.Option(help="A folder's camera preset or YAML (cameras bring theirs).")
    ] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace a recording in OUT.")] = False,
) -> None:
    """Record a source as a TUM RGB-D folder (rgb/, depth/, rgb.txt, depth.txt,
    associations.txt, camera.yaml) that `semnav run` reads back; Ctrl-C ends it cleanly."""
    from semnav.sources import open_source
    from semnav.sources.recorder import record as record_source
    from semnav.stopping import stop_requests

    src = open_source(source, camera)
    with stop_requests(src) as stop:
        rec = record_source(src, out, max_frames=max_frames, overwrite=overwrite, stop=stop)
    if rec.stopped:
        typer.secho(f"recording stopped by {rec.stopped}", fg=typer.colors.YELLOW, err=True)
    stream = getattr(src, "stats", None)
    dropped = f", {stream.dropped} dropped while writing" if stream and stream.dropped else ""
    typer.echo(
        f"recorded {rec.frames} frames to {out}/ ({rec.skipped} skipped{dropped}); "
        f"replay with: semnav run {out} --out RUN"
    )


@app.command()
@user_facing
def serve(
    source: Annotated[
        str,
        typer.Argument(
            help="A camera (realsense[:SERIAL], oak[:ID], openni2); a recording or a folder is "
            "replayed at its own pace as if it were one."
        ),
    ] = "realsense",
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Folder for runs (one subfolder per start).")
    ] = Path("/var/lib/semnav"),
    config: Annotated[Path | None, typer.Option(help="YAML config overriding defaults.")] = None,
    map_file: Annotated[
        Path | None,
        typer.Option(
            "--map",
            help="The map kept across starts: loaded if it exists, saved on stop "
            "(default: OUT/semnav.map).",
        ),
    ] = None,
    speak: Annotated[
        str | None, typer.Option(help="espeak, piper, wav or none (default: config, espeak).")
    ] = None,
    language: Annotated[str | None, typer.Option(help="Guidance language: en, de.")] = None,
    max_frames: Annotated[int | None, typer.Option(min=1, help="Stop after N frames.")] = None,
) -> None:
    """Device mode: the whole chain headless from a camera with speech out, waiting for the
    camera when it is unplugged; SIGTERM (systemctl stop) ends it with the outputs and the map
    saved, exit 0. Logs go to stderr (the journal under systemd)."""
    import datetime

    from semnav.config import load_system_config
    from semnav.pipeline import run_sequence
    from semnav.semantic_map import open_segmentation
    from semnav.sources import open_source
    from semnav.sources.open import CAMERAS
    from semnav.sources.stream import ReplayCamera

    logging.getLogger().setLevel(logging.INFO)
    log = logging.getLogger("semnav")
    cfg = load_system_config(config)
    _guidance_options(cfg, True, speak, None, None, language)
    if str(source).split(":", 1)[0] in CAMERAS:
        src = open_source(source, reconnect=True)
    else:  # a recording or a folder (open_source names what else it could be)
        src = ReplayCamera(open_source(source))
    out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.datetime.now().strftime("%Y-%m-%dT%H-%M-%S")
    folder = out / stamp
    map_file = map_file or out / "semnav.map"
    _point_latest(out, stamp)
    segmentation, segmentation_off = open_segmentation(cfg.semantics, src.camera)
    log.info("serving %s into %s (map %s)", src.root, folder, map_file)

    def serve_with(map_in: Path | None, overwrite: bool = False) -> Any:
        return run_sequence(
            src,
            folder,
            cfg,
            max_frames=max_frames,
            realtime=True,
            overwrite=overwrite,
            evaluate=False,
            segmentation=segmentation,
            segmentation_off=segmentation_off,
            map_in=map_in,
            map_out=map_file,
        )

    if not map_file.is_file():
        log.info("no map at %s yet: a new one is made and saved there", map_file)
        outputs = serve_with(None)
    else:
        try:
            outputs = serve_with(map_file)
        except SourceError as error:
            if not str(error).startswith(f"map {map_file}") or "cannot open" in str(error):
                raise  # not about what the file holds (a permission, a failing disk)
            # A device must not stay silent (and under systemd restart every 2 s) for a map
            # it cannot use: the file (and its depth) is kept aside for a person to look at,
            # and a new map begun.
            from semnav.navigation import map_depth_path
            from semnav.outputs import write_json

            aside = map_file.with_name(f"{map_file.name}.unreadable-{stamp}")
            map_file.rename(aside)
            if map_depth_path(map_file).is_file():
                map_depth_path(map_file).rename(map_depth_path(aside))
            log.warning("%s; moved to %s, starting a new map", error, aside)
            outputs = serve_with(None, overwrite=True)  # the folder holds nothing yet
            outputs.summary["map"]["set_aside"] = {"path": str(aside), "reason": str(error)}
            write_json(outputs.report, outputs.summary)
    try:
        _print_run(outputs)
    except typer.Exit as stop:
        if outputs.summary.get("interrupted_by") != "SIGTERM":
            raise
        log.info("stopped by SIGTERM; outputs in %s", folder)
        raise typer.Exit(code=0) from stop
    ended = (outputs.summary.get("source_stream") or {}).get("ended") or ""
    if ended.startswith(("disconnected", "capture failed")):
        # Not a stop anyone asked for: a non-zero exit lets systemd restart the service.
        log.error("the camera failed (%s); exiting so the service is restarted", ended)
        raise typer.Exit(code=EXIT_SOURCE_FAILED)


def _point_latest(out: Path, name: str) -> None:
    """OUT/latest -> the newest run folder (replaced atomically), so `semnav ask OUT ...` and
    an integrator's scripts find the run that is going on."""
    link, tmp = out / "latest", out / ".latest.tmp"
    try:
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(name, target_is_directory=True)
        tmp.replace(link)
    except OSError as error:  # a file system without links: the run goes on without one
        logging.getLogger("semnav").warning("%s: not pointed at %s (%s)", link, name, error)


@app.command("eval")
@user_facing
def eval_command(
    groundtruth: Annotated[Path, typer.Argument(help="Ground-truth trajectory (TUM format).")],
    estimate: Annotated[Path, typer.Argument(help="Estimated trajectory (TUM format).")],
    sim3: Annotated[bool, typer.Option(help="Align with scale (Sim3) instead of SE3.")] = False,
    plot: Annotated[Path | None, typer.Option(help="Write a top-view PNG here.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as JSON.")] = False,
) -> None:
    """ATE (RMSE, mean, median, max) and RPE of ESTIMATE against GROUNDTRUTH."""
    from semnav.eval import evaluate_trajectory, plot_top_view
    from semnav.eval.trajectory import PLOT_FORMATS

    if plot is not None and plot.suffix.lower() not in PLOT_FORMATS:
        raise ConfigError(
            f"--plot {plot}: unsupported image type '{plot.suffix}' (use {', '.join(PLOT_FORMATS)})"
        )
    metrics = evaluate_trajectory(groundtruth, estimate, sim3=sim3)
    if plot is not None:
        plot_top_view(groundtruth, estimate, plot, sim3=sim3)
    if as_json:
        typer.echo(json.dumps(metrics.to_dict(), indent=2))
        return
    typer.echo(f"poses matched  {metrics.matched_poses} ({metrics.alignment} alignment)")
    typer.echo(
        f"ATE  rmse {metrics.ate_rmse:.4f} m  mean {metrics.ate_mean:.4f}  "
        f"median {metrics.ate_median:.4f}  max {metrics.ate_max:.4f}"
    )
    typer.echo(
        f"RPE  rmse {metrics.rpe_rmse:.4f} m  mean {metrics.rpe_mean:.4f}  "
        f"median {metrics.rpe_median:.4f}  max {metrics.rpe_max:.4f} (per frame)"
    )


# Options shared by the segmentation commands.
DataOption = Annotated[Path, typer.Option(help="Data set folder (or NYUv2 .mat file).")]
DatasetOption = Annotated[
    str, typer.Option(help="Layout: camvid, ade20k, cityscapes, sunrgbd or nyuv2.")
]
ClassTableOption = Annotated[
    str, typer.Option(help="Class table name (configs/labels) or YAML file.")
]


@app.command("train-seg")
@user_facing
def train_seg(
    data: DataOption,
    out: Annotated[Path, typer.Option(help="Run folder: checkpoints, class weights, log.")],
    dataset: DatasetOption = "camvid",
    class_table: ClassTableOption = "camvid",
    epochs: Annotated[int, typer.Option(min=1)] = 300,
    batch_size: Annotated[int, typer.Option(min=1)] = 8,
    learning_rate: float = 5e-4,
    crop_height: int = 360,
    crop_width: int = 480,
    scale: Annotated[
        float, typer.Option(help="Train and validate at this scale of the data.")
    ] = 1.0,
    repeated_stages: Annotated[int, typer.Option(help="Stages repeating stage 2 (paper: 3).")] = 3,
    channels: Annotated[
        str,
        typer.Option(help="Widths of the initial block, stage 1 and stages 2-5 (ENet: 16,64,128)."),
    ] = "16,64,128",
    instance_norm: Annotated[
        bool,
        typer.Option(
            help="Half instance norm (IBN-a) in the initial block and stage 1: per-image "
            "contrast and colour removed where appearance lives."
        ),
    ] = False,
    device: str = "auto",
    workers: int = 2,
    seed: int = 0,
    resume: Annotated[bool, typer.Option(help="Continue from OUT/last.pt if present.")] = True,
    hold_out: Annotated[
        str,
        typer.Option(
            help="Sequences (comma-separated, e.g. 0006R0) trained on by no image and validated "
            "on instead of the val folder: how the model does on streets it has never seen."
        ),
    ] = "",
    scale_min: Annotated[float, typer.Option(help="Random scale range, low end.")] = 0.75,
    scale_max: Annotated[float, typer.Option(help="Random scale range, high end.")] = 1.5,
    strong_augmentation: Annotated[
        bool, typer.Option(help="Rotation, white balance, gamma, blur and noise as well.")
    ] = False,
    rare_crop: Annotated[
        float,
        typer.Option(min=0.0, max=1.0, help="Chance a crop is centred on a rare class's pixel."),
    ] = 0.0,
    teacher: Annotated[
        Path | None,
        typer.Option(
            help="Distil from this checkpoint (or run folder): a wider network trained with "
            "the same classes and --hold-out."
        ),
    ] = None,
    distill_weight: Annotated[
        float, typer.Option(min=0.0, max=0.99, help="The teacher's share of the loss.")
    ] = 0.5,
    distill_temperature: Annotated[
        float, typer.Option(min=0.1, help="Softens both networks' class scores.")
    ] = 2.0,
) -> None:
    """Train the segmentation network (resumable; torchrun for several GPUs)."""
    from pydantic import ValidationError
    from rich.progress import BarColumn, Progress, TextColumn

    from semnav.config import format_validation_error
    from semnav.segmentation.train import TrainConfig, train

    try:
        config = TrainConfig(
            data=data,
            out=out,
            dataset=dataset,
            class_table=class_table,
            epochs=epochs,
            batch_size=batch_size,
            learning_rate=learning_rate,
            crop=(crop_height, crop_width),
            base_scale=scale,
            repeated_stages=repeated_stages,
            channels=_channels(channels),
            instance_norm=instance_norm,
            device=device,
            workers=workers,
            seed=seed,
            hold_out=tuple(_names(hold_out)),
            scale_range=(scale_min, scale_max),
            strong_augmentation=strong_augmentation,
            rare_crop=rare_crop,
            teacher=teacher,
            distill_weight=distill_weight,
            distill_temperature=distill_temperature,
        )
    except ValidationError as error:
        raise ConfigError(f"train-seg: {format_validation_error(error)}") from None
    with Progress(
        TextColumn("[bold]epoch"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TextColumn("loss {task.fields[loss]:.3f}  val mIoU {task.fields[miou]:.1%}"),
    ) as bar:
        task = bar.add_task("train", total=epochs, loss=float("nan"), miou=0.0)

        def progress(record: dict) -> None:
            bar.update(
                task,
                completed=record["epoch"] + 1,
                loss=record["loss"],
                miou=record.get("val_miou", 0.0),
            )

        try:
            train(config, resume=resume, progress=progress)
        except RuntimeError as error:
            if "DataLoader worker" not in str(error):
                raise
            # Killed from outside (the kernel's OOM killer, a signal): not a bug, and resumable.
            last = out / "last.pt"
            where = f"from {last}" if last.is_file() else "from the start (no epoch was finished)"
            raise SourceError(
                f"train-seg: {error}; run the same command again to go on {where} (fewer "
                "--workers or a smaller --batch-size use less memory)"
            ) from None


@app.command("export-seg")
@user_facing
def export_seg(
    checkpoint: Annotated[Path, typer.Argument(help="Training checkpoint (.pt).")],
    out: Annotated[Path, typer.Argument(help="ONNX file to write.")],
    height: Annotated[
        int, typer.Option(min=16, max=4096, help="Input height (multiple of 8).")
    ] = 472,
    width: Annotated[
        int, typer.Option(min=16, max=4096, help="Input width (multiple of 8).")
    ] = 472,
    check_data: Annotated[
        Path | None, typer.Option(help="Data set folder: compare with PyTorch on val images.")
    ] = None,
    dataset: DatasetOption = "camvid",
    class_table: ClassTableOption = "camvid",
) -> None:
    """Export a checkpoint to ONNX (static 1x3xHxW; outputs labels and confidence)."""
    from semnav.segmentation.export import agreement, export_onnx

    if out.is_dir():
        raise ConfigError(f"{out}: is a folder; name the .onnx file to write")
    path = export_onnx(checkpoint, out, height, width)
    typer.echo(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
    if check_data is not None:
        from semnav.segmentation.classes import load_class_table
        from semnav.segmentation.datasets import train_and_val

        _, val = train_and_val(dataset, check_data, load_class_table(class_table))
        share = agreement(checkpoint, path, [val[i].image for i in range(min(10, len(val)))])
        typer.echo(f"ONNX Runtime and PyTorch agree on {share:.4%} of pixels")


def _iou_by_class(metrics, names: list[str]) -> dict[str, float | None]:
    """Per-class IoU for JSON: None for a class that never occurs (nan)."""
    return {name: float(v) if math.isfinite(v) else None for name, v in zip(names, metrics.iou)}


@app.command("eval-seg")
@user_facing
def eval_seg(
    model: Annotated[Path, typer.Argument(help="ONNX model.")],
    data: DataOption,
    dataset: DatasetOption = "camvid",
    class_table: ClassTableOption = "camvid",
    split: Annotated[str, typer.Option(help="val or train.")] = "val",
    hold_out: Annotated[
        str | None,
        typer.Option(
            help="Sequences (comma-separated) to score as well, as a split of their own; default: "
            "the sequences the model was trained without (its metadata)."
        ),
    ] = None,
    out: Annotated[
        Path | None, typer.Option(help="Folder for metrics.json, table and confusion PNG.")
    ] = None,
    threads: Annotated[int, typer.Option(min=1, max=64, help="ONNX Runtime threads.")] = 2,
) -> None:
    """mIoU, pixel accuracy and per-class IoU of an ONNX model on a data set split, and on the
    sequences it never saw beside it (CamVid's val folder shares a sequence with its training
    folder, so only the held-out sequences say how it does on unseen streets)."""
    import numpy as np

    from semnav.errors import SourceError
    from semnav.segmentation.classes import load_class_table
    from semnav.segmentation.datasets import (
        SEQUENCE_LAYOUTS,
        sequence_of,
        split_by_sequence,
        train_and_val,
    )
    from semnav.segmentation.metrics import plot_confusion, score_segmenter
    from semnav.segmentation.segmenter import OnnxSegmenter

    if split not in ("train", "val"):
        raise ConfigError(f"--split '{split}': expected val or train")
    if not data.exists():
        raise ConfigError(f"--data {data}: not found")
    if out is not None and out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    classes = load_class_table(class_table)
    samples = train_and_val(dataset, data, classes)[split == "val"]
    segmenter = OnnxSegmenter(model, classes, threads=threads)
    held = segmenter.held_out if hold_out is None else _names(hold_out)
    m = score_segmenter(segmenter, samples, classes.num_classes)
    if not np.isfinite(m.pixel_accuracy):
        raise SourceError(
            f"{data}: no labelled pixel in the {split} split (are the label ids those of the "
            f"class table '{classes.name}' {classes.classes}?)"
        )
    where = f"{split} split"
    if dataset in SEQUENCE_LAYOUTS:
        folder_sequences = sorted({sequence_of(image.stem) for image, _ in samples.pairs})
        seen = [s for s in folder_sequences if s not in segmenter.held_out]
        trained = "sequences the model was trained on: " + ", ".join(seen) if seen else "held out"
        where = f"{split} folder ({', '.join(folder_sequences)}; {trained})"
    typer.echo(
        f"{where}: mIoU {m.mean_iou:.1%}  pixel accuracy {m.pixel_accuracy:.1%}  "
        f"({len(samples)} images)"
    )
    typer.echo(m.table(classes.classes))
    report: dict = {
        "split": split,
        "mean_iou": m.mean_iou,
        "pixel_accuracy": m.pixel_accuracy,
        "iou": _iou_by_class(m, classes.classes),
        "held_out_by_model": segmenter.held_out,
    }
    if held:
        _, held_samples = split_by_sequence(dataset, data, classes, held)
        h = score_segmenter(segmenter, held_samples, classes.num_classes)
        never_seen = set(held) <= set(segmenter.held_out)
        typer.echo(
            f"held-out sequences {', '.join(held)} "
            f"({'never seen in training' if never_seen else 'NOT held out by this model'}): "
            f"mIoU {h.mean_iou:.1%}  pixel accuracy {h.pixel_accuracy:.1%}  "
            f"({len(held_samples)} images); gap to the {split} folder "
            f"{(h.mean_iou - m.mean_iou) * 100:+.1f} points mIoU"
        )
        typer.echo(h.table(classes.classes))
        report["held_out"] = {
            "sequences": held,
            "never_seen": never_seen,
            "mean_iou": h.mean_iou,
            "pixel_accuracy": h.pixel_accuracy,
            "iou": _iou_by_class(h, classes.classes),
            "images": len(held_samples),
        }
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        from semnav.outputs import write_json

        write_json(out / "metrics.json", report)
        plot_confusion(m, classes.classes, out / "confusion.png")


if __name__ == "__main__":
    app()


vocab_app = typer.Typer(
    no_args_is_help=True, help="Bag-of-words vocabularies for place recognition."
)
app.add_typer(vocab_app, name="vocab")


@vocab_app.command("train")
@user_facing
def vocab_train(
    folders: Annotated[
        list[Path], typer.Argument(help="Image folders (a recording's rgb/ is used when present).")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Vocabulary file to write.")],
    branching: Annotated[int, typer.Option(min=2, max=64, help="Children per node.")] = 10,
    depth: Annotated[int, typer.Option(min=1, max=8, help="Levels of the tree.")] = 5,
    max_images: Annotated[
        int, typer.Option(min=0, help="Use at most this many images, evenly spread (0: all).")
    ] = 0,
    seed: Annotated[int, typer.Option(min=0, help="Clustering seed.")] = 1,
) -> None:
    """Train a vocabulary on the ORB features of images (k-majority tree, idf weights)."""
    from semnav.vocabulary import train_vocabulary

    if out.is_dir():
        raise ConfigError(f"{out}: is a folder; name the vocabulary file to write")
    done = train_vocabulary(folders, out, branching, depth, max_images, seed)
    typer.echo(
        f"wrote {out}: {done['words']} words from {done['images']} images "
        f"({done['bytes'] / 1e6:.1f} MB, trained in {done['train_s']} s, loads in "
        f"{done['load_ms']} ms, fingerprint {done['fingerprint']})"
    )


@vocab_app.command("info")
@user_facing
def vocab_info(
    path: Annotated[Path, typer.Argument(help="Vocabulary file.")],
) -> None:
    """Check a vocabulary file and print its size and fingerprint."""
    import time

    from semnav import _core

    start = time.perf_counter()
    try:
        vocabulary = _core.Vocabulary.load(str(path))
    except ValueError as error:
        raise SourceError(str(error)) from None
    ms = 1000 * (time.perf_counter() - start)
    typer.echo(
        f"{path}: {vocabulary.num_words} words, branching {vocabulary.branching}, depth "
        f"{vocabulary.depth}, fingerprint {vocabulary.fingerprint:016x}, loaded in {ms:.0f} ms"
    )
