from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from semnav.errors import SourceError
from semnav.eval import evaluate_trajectory, plot_top_view


def _write(path: Path, stamps, positions, rotations=None) -> Path:
    lines = []
    for i, (t, p) in enumerate(zip(stamps, positions)):
        q = (rotations[i] if rotations is not None else Rotation.identity()).as_quat()
        lines.append(f"{t:.6f} {p[0]:.9f} {p[1]:.9f} {p[2]:.9f} {q[0]} {q[1]} {q[2]} {q[3]}")
    path.write_text("\n".join(lines) + "\n")
    return path


CORNERS = np.array([[1, 1, 0], [1, -1, 0], [-1, 1, 0], [-1, -1, 0]], dtype=float)
STAMPS = [1.0, 2.0, 3.0, 4.0]


def test_ate_matches_a_hand_computed_case(tmp_path: Path):
    # Checkerboard z offsets of +-e leave the best alignment at identity (they are orthogonal
    # to the corners' cross-covariance), so every error is exactly e: RMSE = mean = max = e.
    e = 0.05
    est = CORNERS + np.array([[0, 0, e], [0, 0, -e], [0, 0, -e], [0, 0, e]])
    # Move the estimate by an arbitrary rigid transform; SE3 alignment must undo it.
    R = Rotation.from_euler("xyz", [10, -20, 35], degrees=True)
    est_moved = R.apply(est) + np.array([3.0, -1.0, 0.5])
    gt = _write(tmp_path / "gt.txt", STAMPS, CORNERS)
    es = _write(tmp_path / "est.txt", STAMPS, est_moved, [R] * 4)
    m = evaluate_trajectory(gt, es)
    assert m.matched_poses == 4
    assert m.ate_rmse == pytest.approx(e, abs=1e-6)
    assert m.ate_mean == pytest.approx(e, abs=1e-6)
    assert m.ate_max == pytest.approx(e, abs=1e-6)
    # RPE between consecutive frames: |(est_j - est_i) - (gt_j - gt_i)| in the local frame.
    assert m.rpe_max == pytest.approx(2 * e, abs=1e-6)


def test_per_frame_errors_are_the_ate_frame_by_frame(tmp_path: Path):
    # The hand-computed case above: every frame exactly e off, after the same alignment.
    from semnav.eval.trajectory import aligned_position_errors

    e = 0.05
    est = CORNERS + np.array([[0, 0, e], [0, 0, -e], [0, 0, -e], [0, 0, e]])
    R = Rotation.from_euler("xyz", [10, -20, 35], degrees=True)
    gt = _write(tmp_path / "gt.txt", STAMPS + [5.0], np.vstack([CORNERS, [[0, 0, 0]]]))
    es = _write(tmp_path / "est.txt", STAMPS, R.apply(est) + np.array([3.0, -1.0, 0.5]), [R] * 4)
    stamps, errors = aligned_position_errors(gt, es)
    assert list(stamps) == STAMPS  # only the estimate's matched poses
    assert errors == pytest.approx([e] * 4, abs=1e-6)


def test_sim3_alignment_removes_scale(tmp_path: Path):
    gt = _write(tmp_path / "gt.txt", STAMPS, CORNERS)
    es = _write(tmp_path / "est.txt", STAMPS, 0.5 * CORNERS)
    assert evaluate_trajectory(gt, es, sim3=True).ate_rmse == pytest.approx(0.0, abs=1e-6)
    assert evaluate_trajectory(gt, es).ate_rmse == pytest.approx(np.sqrt(2) * 0.5, abs=1e-6)


def test_only_matching_timestamps_are_compared(tmp_path: Path):
    gt = _write(tmp_path / "gt.txt", STAMPS + [5.0], np.vstack([CORNERS, [[0, 0, 0]]]))
    es = _write(tmp_path / "est.txt", STAMPS, CORNERS)
    assert evaluate_trajectory(gt, es).matched_poses == 4


def test_errors_name_the_file(tmp_path: Path):
    gt = _write(tmp_path / "gt.txt", STAMPS, CORNERS)
    with pytest.raises(SourceError, match="not found"):
        evaluate_trajectory(gt, tmp_path / "missing.txt")
    bad = tmp_path / "bad.txt"
    bad.write_text("1.0 2.0 three\n")
    with pytest.raises(SourceError, match="bad.txt"):
        evaluate_trajectory(gt, bad)
    far = _write(tmp_path / "far.txt", [100.0, 200.0, 300.0, 400.0], CORNERS)
    with pytest.raises(SourceError, match="far.txt"):
        evaluate_trajectory(gt, far)


def test_top_view_plot_is_written(tmp_path: Path):
    t = np.linspace(0, 6, 60)
    path = np.stack([np.cos(t), np.sin(t), 0.1 * t], axis=1)
    stamps = list(1 + t)
    gt = _write(tmp_path / "gt.txt", stamps, path)
    es = _write(tmp_path / "est.txt", stamps, path * 1.02)
    out = plot_top_view(gt, es, tmp_path / "top.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_tum_row_is_the_pose_evo_reads():
    from scipy.spatial.transform import Rotation

    from semnav.eval.trajectory import pose_of_row

    rng = np.random.default_rng(3)
    for q in rng.normal(size=(20, 4)):
        row = np.concatenate([[1.0], rng.normal(size=3), 3.0 * q])  # not unit: normalised
        T = pose_of_row(row)
        assert np.allclose(T[:3, :3], Rotation.from_quat(q).as_matrix(), atol=1e-12)
        assert np.allclose(T[:3, 3], row[1:4]) and np.allclose(T[3], [0, 0, 0, 1])
