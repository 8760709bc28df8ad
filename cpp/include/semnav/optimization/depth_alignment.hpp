#pragma once
#include "semnav/camera/depth_surface.hpp"
#include "semnav/core/se3.hpp"

#include <vector>

namespace semnav {

/// Settings of point-to-plane ICP between two depth surfaces.
struct DepthAlignmentConfig {
    int iterations = 30;
    int source_step = 2;               ///< every n-th source cell along rows and columns
    double start_distance = 0.25;      ///< association gate at the first iteration (m)
    double final_distance = 0.02;      ///< ... shrinking to this by the last ones (m)
    /// Pairs within this count as agreeing in the verdict (inliers, rmse): wider than the fit's
    /// gate, since two Kinect-class readings of a surface 3 m away differ by ~2 cm.
    double verdict_distance = 0.05;
    double max_normal_angle_deg = 30;  ///< associated normals must agree this well
    /// Robust kernel width on the point-to-plane distance (m), for a point 1 m away (farther
    /// ones are weighed down by the depth noise, sigma = 2 mm + depth_noise z^2).
    double huber = 0.01;
};

/// Outcome of aligning a source surface to a target one.
struct DepthAlignment {
    SE3 T_target_source = SE3::Identity();
    int inliers = 0;               ///< source cells associated within verdict_distance
    int candidates = 0;            ///< valid source cells tried
    int overlapping = 0;           ///< ... of which land on a valid cell of the target
    double rmse = 0;               ///< point-to-plane, over the inliers (m)
    /// Weakest constraint on the motion: smallest eigenvalue of the information per inlier
    /// (rotation scaled by a metre), ~0 where the scene leaves a direction free (a single
    /// plane lets the camera slide along it), up to ~1/3 for a box corner.
    double weakest = 0;
    bool converged = false;        ///< the last update was below 0.5 mm / 0.05 degrees
    double inlier_fraction() const { return candidates > 0 ? static_cast<double>(inliers) / candidates : 0.0; }
    /// How much of the source the target sees at all (a moved view leaves it).
    double overlap() const { return candidates > 0 ? static_cast<double>(overlapping) / candidates : 0.0; }
};

/// Point-to-plane ICP with projective association (KinectFusion's): source points are moved
/// by the current estimate into the target camera, projected to a target cell and paired
/// with its point and normal; Gauss-Newton on the distances along the target normals,
/// starting from `T_target_source_guess`.
DepthAlignment align_depth(const DepthSurface& source, const DepthSurface& target, const SE3& T_target_source_guess,
                           const DepthAlignmentConfig& config = {});

/// One surface of a union target, and where its camera is relative to the first one's.
struct DepthTarget {
    const DepthSurface* surface = nullptr;
    SE3 T_target_first = SE3::Identity();
};

/// The same fit against the union of several surfaces (keyframes that each see part of the
/// view): every source point pairs with the nearest agreeing cell of any of them, and
/// `T_target_source` is the source's pose relative to the first. `overlapping` counts source
/// points that land on a valid cell of at least one.
DepthAlignment align_depth(const DepthSurface& source, const std::vector<DepthTarget>& targets,
                           const SE3& T_first_source_guess, const DepthAlignmentConfig& config = {});

/// Which of the source cells a fit samples (every config.source_step-th, valid ones, in row
/// order) land on a valid cell of `target` at T_target_source: to choose a union of targets
/// that covers the view, before fitting any.
std::vector<bool> cells_in_view(const DepthSurface& source, const DepthSurface& target, const SE3& T_target_source,
                                const DepthAlignmentConfig& config = {});

}  // namespace semnav
