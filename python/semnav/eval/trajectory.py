"""ATE and RPE with evo: the estimate is aligned to the ground truth (SE3, or Sim3)."""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from semnav.errors import ConfigError, SourceError

MAX_TIME_DIFFERENCE = 0.02  # s, for pairing estimate and ground-truth stamps


@dataclass
class TrajectoryMetrics:
    """Translation errors in metres; RPE over consecutive pairs `rpe_delta` frames apart."""

    alignment: str
    matched_poses: int
    ate_rmse: float
    ate_mean: float
    ate_median: float
    ate_max: float
    rpe_rmse: float
    rpe_mean: float
    rpe_median: float
    rpe_max: float
    rpe_delta: int

    def to_dict(self) -> dict[str, float | int | str]:
        return asdict(self)


PLOT_FORMATS = (".png", ".pdf", ".svg", ".jpg")
MAX_COORDINATE = 1e7  # metres; beyond any place a wearer walks (UTM northings are < 1e7)
MAX_TRAJECTORY_BYTES = 256 << 20  # a day at 30 Hz is ~200 MB of TUM lines


def read_trajectory(path: str | Path):
    """A TUM trajectory file (timestamp tx ty tz qx qy qz qw per line) as an evo
    PoseTrajectory3D, every line checked: eight finite numbers, a non-zero quaternion,
    increasing timestamps. Raises SourceError naming the file and line."""
    from evo.core.trajectory import PoseTrajectory3D

    data = parse_tum(read_text(path), Path(path))
    if not len(data):
        raise SourceError(f"{path}: no poses in the file")
    quat = data[:, [7, 4, 5, 6]]  # evo wants w x y z
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return PoseTrajectory3D(
        positions_xyz=data[:, 1:4], orientations_quat_wxyz=quat, timestamps=data[:, 0]
    )


def read_text(path: str | Path) -> str:
    """A trajectory file's text; SourceError names a missing, special, huge or binary file."""
    path = Path(path)
    if not path.exists():
        raise SourceError(f"{path}: trajectory file not found")
    if not path.is_file():
        raise SourceError(f"{path}: not a regular file")
    if path.stat().st_size > MAX_TRAJECTORY_BYTES:
        raise SourceError(f"{path}: larger than 256 MiB; not a trajectory file")
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise SourceError(f"{path}: not a text file") from None
    except OSError as error:
        raise SourceError(f"{path}: cannot read ({error.strerror})") from None


def parse_tum(text: str, path: Path) -> np.ndarray:
    """(N, 8) rows of TUM trajectory text, each checked (see `read_trajectory`); N may be 0."""
    rows: list[list[float]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.replace(",", " ").split()
        if len(fields) != 8:
            raise SourceError(
                f"{path}:{number}: expected 8 numbers (timestamp tx ty tz qx qy qz qw), "
                f"found {len(fields)} fields"
            )
        try:
            values = [float(v) for v in fields]
        except ValueError:
            raise SourceError(f"{path}:{number}: not a number in '{line[:80]}'") from None
        if not all(np.isfinite(values)):
            raise SourceError(f"{path}:{number}: NaN or infinite value")
        if max(abs(v) for v in values[1:4]) > MAX_COORDINATE:
            raise SourceError(f"{path}:{number}: position beyond {MAX_COORDINATE:g} m")
        if np.linalg.norm(values[4:]) < 1e-6:
            raise SourceError(f"{path}:{number}: zero quaternion (not a rotation)")
        if rows and values[0] <= rows[-1][0]:
            raise SourceError(
                f"{path}:{number}: timestamp {values[0]:.6f} does not increase "
                f"(previous {rows[-1][0]:.6f})"
            )
        rows.append(values)
    return np.asarray(rows, dtype=np.float64).reshape(-1, 8)


def pose_of_row(row: np.ndarray) -> np.ndarray:
    """T_w_c (4x4) of one TUM row (timestamp tx ty tz qx qy qz qw). Written out rather than
    scipy's Rotation: `semnav ask` reads one pose, and importing scipy.spatial costs it 0.4 s."""
    x, y, z, w = np.asarray(row[4:8], float) / np.linalg.norm(row[4:8])
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    T[:3, 3] = row[1:4]
    return T


def _synced(groundtruth: str | Path, estimate: str | Path):
    from evo.core import sync

    ref, est = read_trajectory(groundtruth), read_trajectory(estimate)
    try:
        ref, est = sync.associate_trajectories(ref, est, max_diff=MAX_TIME_DIFFERENCE)
    except Exception as error:
        raise SourceError(f"{estimate}: no timestamps match {groundtruth} ({error})") from None
    if ref.num_poses < 3:
        raise SourceError(
            f"{estimate}: only {ref.num_poses} pose{'s' if ref.num_poses != 1 else ''} "
            f"match the ground truth {groundtruth}"
        )
    for path, trajectory in ((groundtruth, ref), (estimate, est)):
        spread = np.ptp(trajectory.positions_xyz, axis=0).max()
        if spread < 1e-9:
            raise SourceError(
                f"{path}: all {trajectory.num_poses} matched positions are identical; "
                "a trajectory that does not move cannot be aligned"
            )
    return ref, est


def _aligned(ref, est, sim3: bool, where: str = "the trajectories"):
    """A copy of `est` aligned to `ref` (Umeyama); degenerate geometry is a SourceError."""
    from evo.core.geometry import GeometryException

    aligned = copy.deepcopy(est)
    try:
        aligned.align(ref, correct_scale=sim3)
    except (GeometryException, np.linalg.LinAlgError) as error:
        raise SourceError(
            f"cannot align {where}: the matched poses are degenerate ({error}); "
            "alignment needs positions that span more than a line"
        ) from None
    return aligned


def evaluate_trajectory(
    groundtruth: str | Path, estimate: str | Path, sim3: bool = False, rpe_delta: int = 1
) -> TrajectoryMetrics:
    """ATE after least-squares alignment (Umeyama: SE3, or Sim3 when `sim3`), and RPE."""
    from evo.core import metrics

    ref, est = _synced(groundtruth, estimate)
    est_aligned = _aligned(ref, est, sim3, f"{estimate} to {groundtruth}")
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est_aligned))
    a = ape.get_all_statistics()
    rpe = metrics.RPE(
        metrics.PoseRelation.translation_part,
        delta=rpe_delta,
        delta_unit=metrics.Unit.frames,
        all_pairs=False,
    )
    rpe.process_data((ref, est))
    r = rpe.get_all_statistics()
    return TrajectoryMetrics(
        alignment="sim3" if sim3 else "se3",
        matched_poses=ref.num_poses,
        ate_rmse=a["rmse"],
        ate_mean=a["mean"],
        ate_median=a["median"],
        ate_max=a["max"],
        rpe_rmse=r["rmse"],
        rpe_mean=r["mean"],
        rpe_median=r["median"],
        rpe_max=r["max"],
        rpe_delta=rpe_delta,
    )


def aligned_position_errors(
    groundtruth: str | Path, estimate: str | Path, sim3: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Timestamps of the estimate's matched poses and each one's position error (m) after the
    alignment evaluate_trajectory makes: its ATE, frame by frame."""
    ref, est = _synced(groundtruth, estimate)
    aligned = _aligned(ref, est, sim3, f"{estimate} to {groundtruth}")
    return aligned.timestamps, np.linalg.norm(aligned.positions_xyz - ref.positions_xyz, axis=1)


def plot_top_view(
    groundtruth: str | Path, estimate: str | Path, out: str | Path, sim3: bool = False
) -> Path:
    """PNG of the aligned estimate over the ground truth, seen along the axis in which the
    ground truth moves least (a top view for a walking or hand-held camera)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref, est = _synced(groundtruth, estimate)
    est = _aligned(ref, est, sim3, f"{estimate} to {groundtruth}")
    p_ref, p_est = ref.positions_xyz, est.positions_xyz
    centred = p_ref - p_ref.mean(axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    view = axes[:2]  # the two directions of largest motion
    a, b = centred @ view.T, (p_est - p_ref.mean(axis=0)) @ view.T
    fig, ax = plt.subplots(figsize=(6, 6), dpi=100)
    ax.plot(a[:, 0], a[:, 1], "-", color="0.3", label="ground truth")
    ax.plot(b[:, 0], b[:, 1], "-", color="tab:red", label="semnav")
    ax.plot(a[0, 0], a[0, 1], "o", color="0.3")
    ax.set_aspect("equal")
    ax.set_xlabel("m")
    ax.set_ylabel("m")
    ax.legend()
    ax.set_title(f"Top view, {'Sim3' if sim3 else 'SE3'} aligned")
    out = Path(out)
    if out.suffix.lower() not in PLOT_FORMATS:
        plt.close(fig)
        raise ConfigError(
            f"--plot {out}: unsupported image type '{out.suffix}' (use {', '.join(PLOT_FORMATS)})"
        )
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out
