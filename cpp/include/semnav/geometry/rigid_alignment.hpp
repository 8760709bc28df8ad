#pragma once
#include <cstdint>
#include <vector>

#include "semnav/core/se3.hpp"

namespace semnav {

/// Least-squares rigid transform T with dst_i ≈ T * src_i (Horn / Umeyama, no scale).
/// Needs at least 3 non-collinear pairs; returns false otherwise.
bool align_rigid(const std::vector<Vec3>& src, const std::vector<Vec3>& dst, SE3& T_dst_src);

/// The pairs T carries within their tolerance, |dst_i - T src_i| < tolerance_i (their indices
/// appended to `inliers` when given): what RANSAC counts, and what checks a pose found otherwise.
int rigid_inliers(const SE3& T_dst_src, const std::vector<Vec3>& src, const std::vector<Vec3>& dst,
                  const std::vector<double>& tolerance, std::vector<int>* inliers = nullptr);

struct RigidRansacResult {
    bool success = false;
    SE3 T_dst_src = SE3::Identity();
    std::vector<int> inliers;
};

/// RANSAC over minimal 3-point samples, refined on all inliers. A pair is an inlier when
/// |dst_i - T src_i| < tolerance_i (per pair, so depth noise can grow with distance).
/// Deterministic for a given seed.
RigidRansacResult ransac_rigid(const std::vector<Vec3>& src, const std::vector<Vec3>& dst,
                               const std::vector<double>& tolerance, int iterations,
                               int min_inliers, uint32_t seed);

}  // namespace semnav
