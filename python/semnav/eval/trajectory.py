"""ATE and RPE with evo: the estimate is aligned to the ground truth (SE3, or Sim3)."""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from semnav.errors import SourceError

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


def _read(path: str | Path):
    from evo.tools import file_interface

    path = Path(path)
    if not path.is_file():
        raise SourceError(f"{path}: trajectory file not found")
    try:
        return file_interface.read_tum_trajectory_file(str(path))
    except Exception as error:  # evo raises its own FileInterfaceException and ValueErrors
        raise SourceError(f"{path}: not a TUM trajectory ({error})") from None


def _synced(groundtruth: str | Path, estimate: str | Path):
    from evo.core import sync

    ref, est = _read(groundtruth), _read(estimate)
    try:
        ref, est = sync.associate_trajectories(ref, est, max_diff=MAX_TIME_DIFFERENCE)
    except Exception as error:
        raise SourceError(f"{estimate}: no timestamps match {groundtruth} ({error})") from None
    if ref.num_poses < 3:
        raise SourceError(f"{estimate}: only {ref.num_poses} poses match the ground truth")
    return ref, est


def evaluate_trajectory(
    groundtruth: str | Path, estimate: str | Path, sim3: bool = False, rpe_delta: int = 1
) -> TrajectoryMetrics:
    """ATE after least-squares alignment (Umeyama: SE3, or Sim3 when `sim3`), and RPE."""
    from evo.core import metrics

    ref, est = _synced(groundtruth, estimate)
    est_aligned = copy.deepcopy(est)
    est_aligned.align(ref, correct_scale=sim3)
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


def plot_top_view(
    groundtruth: str | Path, estimate: str | Path, out: str | Path, sim3: bool = False
) -> Path:
    """PNG of the aligned estimate over the ground truth, seen along the axis in which the
    ground truth moves least (a top view for a walking or hand-held camera)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref, est = _synced(groundtruth, estimate)
    est.align(ref, correct_scale=sim3)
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
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out
