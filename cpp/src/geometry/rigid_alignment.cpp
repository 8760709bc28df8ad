#include "semnav/geometry/rigid_alignment.hpp"

#include <Eigen/Geometry>
#include <random>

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

RigidRansacResult ransac_rigid(const std::vector<Vec3>& src, const std::vector<Vec3>& dst,
                               const std::vector<double>& tolerance, int iterations,
                               int min_inliers, uint32_t seed) {
    RigidRansacResult result;
    const int n = static_cast<int>(src.size());
    if (n < 3 || static_cast<int>(dst.size()) != n || static_cast<int>(tolerance.size()) != n) return result;
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> pick(0, n - 1);
    auto count_inliers = [&](const SE3& T, std::vector<int>* inliers) {
        return rigid_inliers(T, src, dst, tolerance, inliers);
    };
    int best_count = 0;
    SE3 best = SE3::Identity();
    for (int it = 0; it < iterations; ++it) {
        const int i = pick(rng), j = pick(rng), k = pick(rng);
        if (i == j || j == k || i == k) continue;
        SE3 T;
        if (!align_rigid({src[i], src[j], src[k]}, {dst[i], dst[j], dst[k]}, T)) continue;
        const int count = count_inliers(T, nullptr);
        if (count > best_count) {
            best_count = count;
            best = T;
        }
    }
    if (best_count < std::max(3, min_inliers)) return result;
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
    result.success = static_cast<int>(result.inliers.size()) >= std::max(3, min_inliers);
    result.T_dst_src = best;
    return result;
}

}  // namespace semnav
