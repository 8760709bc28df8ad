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
    int draws = 0;  ///< triples drawn
};

struct RigidRansacOptions {
    int min_iterations = 200;    ///< always drawn, however strong the consensus found early
    int max_iterations = 10000;  ///< bound on the draws added for a weak consensus
    double confidence = 0.999;   ///< of drawing one all-inlier triple of a consensus of min_inliers
    int min_inliers = 3;
    uint32_t seed = 0;
};

/// RANSAC over minimal 3-point samples, refined on all inliers. A pair is an inlier when
/// |dst_i - T src_i| < tolerance_i (per pair, so depth noise can grow with distance).
/// The number of draws adapts: enough that a consensus as large as the best found so far, and
/// at least min_inliers, is sampled with the given confidence, within the bounds (10 of up to
/// ~100 pairs at 99.9 %; beyond, max_iterations binds: 10 of 150 pairs 88 %, of 200 59 %). A triple
/// whose pairwise distances differ by far more than the tolerances allow is skipped before
/// fitting, so the extra draws cost little. Deterministic for a given seed.
RigidRansacResult ransac_rigid(const std::vector<Vec3>& src, const std::vector<Vec3>& dst,
                               const std::vector<double>& tolerance, const RigidRansacOptions& options);

/// Draws needed to sample, with `confidence`, one triple of distinct pairs all from a consensus
/// of `consensus` among `pairs` (ordered draws with replacement, as ransac_rigid draws).
/// Throws std::invalid_argument unless 0 < confidence < 1.
int ransac_draws_needed(int consensus, int pairs, double confidence);

}  // namespace semnav
