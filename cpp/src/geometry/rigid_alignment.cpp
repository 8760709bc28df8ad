#include "semnav/geometry/rigid_alignment.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

namespace semnav {

bool align_rigid(const std::vector<Vec3>& src, const std::vector<Vec3>& dst, SE3& T_dst_src) {
    const size_t n = src.size();
    if (n < 3 || dst.size() != n) return false;
    Eigen::Matrix3Xd a(3, n), b(3, n);
    for (size_t i = 0; i < n; ++i) {
        a.col(i) = src[i];
        b.col(i) = dst[i];
    }
    // Degenerate (collinear) samples give a rank-deficient cross-covariance.
    const Eigen::Matrix3Xd ac = a.colwise() - a.rowwise().mean();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(ac * ac.transpose());
    if (svd.singularValues()(1) < 1e-10 * std::max(1.0, svd.singularValues()(0))) return false;
    const Mat4 T = Eigen::umeyama(a, b, false);
    if (!T.allFinite()) return false;
    T_dst_src.matrix() = T;
    return true;
}

int rigid_inliers(const SE3& T_dst_src, const std::vector<Vec3>& src, const std::vector<Vec3>& dst,
                  const std::vector<double>& tolerance, std::vector<int>* inliers) {
    int count = 0;
    for (size_t i = 0; i < src.size(); ++i) {
        if ((dst[i] - T_dst_src * src[i]).norm() < tolerance[i]) {
            ++count;
            if (inliers) inliers->push_back(static_cast<int>(i));
        }
    }
    return count;
}

int ransac_draws_needed(int consensus, int pairs, double confidence) {
    if (!(confidence > 0.0 && confidence < 1.0))
        throw std::invalid_argument("RANSAC confidence must lie in (0, 1), not " + std::to_string(confidence));
    if (consensus < 3 || pairs < 3) return std::numeric_limits<int>::max();
    const double m = std::min(consensus, pairs), n = pairs;
    const double all_in = m * (m - 1) * (m - 2) / (n * n * n);  // < 1: three distinct of n
    const double draws = std::log(1.0 - confidence) / std::log1p(-all_in);
    return draws >= std::numeric_limits<int>::max() ? std::numeric_limits<int>::max()
                                                     : static_cast<int>(std::ceil(draws));
}

RigidRansacResult ransac_rigid(const std::vector<Vec3>& src, const std::vector<Vec3>& dst,
                               const std::vector<double>& tolerance, const RigidRansacOptions& options) {
    RigidRansacResult result;
    const int n = static_cast<int>(src.size());
    if (n < 3 || static_cast<int>(dst.size()) != n || static_cast<int>(tolerance.size()) != n) return result;
    const int min_inliers = std::max(3, options.min_inliers);
    if (n < min_inliers) return result;
    std::mt19937 rng(options.seed);
    std::uniform_int_distribution<int> pick(0, n - 1);
    auto count_inliers = [&](const SE3& T, std::vector<int>* inliers) {
        return rigid_inliers(T, src, dst, tolerance, inliers);
    };
    // Two inliers of one rigid motion keep their distance within the sum of their tolerances
    // (the triangle inequality), so no all-inlier triple is skipped. Half as much again is
    // allowed: a triple just beyond that can still give the best hypothesis (its fit spreads
    // one noisy pair's error over three), and at 1.0 the cabinet keyframes of
    // benchmarks/atlas.py came out 10.7 cm off instead of 5.9.
    constexpr double kDistanceSlack = 1.5;
    auto may_both_be_inliers = [&](int a, int b) {
        return std::abs((src[a] - src[b]).norm() - (dst[a] - dst[b]).norm()) <
               kDistanceSlack * (tolerance[a] + tolerance[b]);
    };
    auto draws_for = [&](int best_count) {
        const int needed = ransac_draws_needed(std::max(best_count, min_inliers), n, options.confidence);
        return std::clamp(needed, options.min_iterations, std::max(options.min_iterations, options.max_iterations));
    };
    int best_count = 0;
    int draws = draws_for(0);
    SE3 best = SE3::Identity();
    for (int it = 0; it < draws; ++it) {
        result.draws = it + 1;
        const int i = pick(rng), j = pick(rng), k = pick(rng);
        if (i == j || j == k || i == k) continue;
        if (!may_both_be_inliers(i, j) || !may_both_be_inliers(j, k) || !may_both_be_inliers(i, k)) continue;
        SE3 T;
        if (!align_rigid({src[i], src[j], src[k]}, {dst[i], dst[j], dst[k]}, T)) continue;
        const int count = count_inliers(T, nullptr);
        if (count > best_count) {
            best_count = count;
            best = T;
            draws = draws_for(best_count);
        }
    }
    if (best_count < min_inliers) return result;
    // Refine on the inliers, then re-collect them under the refined transform.
    std::vector<int> inliers;
    count_inliers(best, &inliers);
    std::vector<Vec3> s, d;
    for (int i : inliers) {
        s.push_back(src[i]);
        d.push_back(dst[i]);
    }
    SE3 refined;
    if (align_rigid(s, d, refined)) best = refined;
    result.inliers.clear();
    count_inliers(best, &result.inliers);
    result.success = static_cast<int>(result.inliers.size()) >= min_inliers;
    result.T_dst_src = best;
    return result;
}

}  // namespace semnav
