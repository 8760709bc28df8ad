#pragma once
#include "semnav/camera/pinhole_camera.hpp"
#include "semnav/core/chi2.hpp"
#include "semnav/features/orb_config.hpp"
#include "semnav/map/frame.hpp"

namespace semnav {

/// Pose-only optimisation of `frame.T_c_w` against its matched map points (fixed).
/// Residual per match: pixel error (u, v), plus the virtual right coordinate for keypoints
/// with depth (ORB-SLAM's RGB-D model), weighted by the inverse level variance, with a Huber
/// kernel. Four rounds re-classify outliers by chi-square; outliers are flagged in
/// `frame.outlier`. The 6x6 normal equations are solved directly with Levenberg-Marquardt
/// damping (a full solver's per-problem set-up would dominate this tiny problem).
/// Returns the number of inliers.
int optimize_pose(Frame& frame, const PinholeCamera& camera, const ScalePyramid& pyramid);

}  // namespace semnav
