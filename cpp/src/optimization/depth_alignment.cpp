#include "semnav/optimization/depth_alignment.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace semnav {
namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;

struct Normal {
    Mat6 H = Mat6::Zero();            ///< weighted, for the solve
    Vec6 b = Vec6::Zero();
    Mat6 information = Mat6::Zero();  ///< unweighted J J^T of the inliers, for the verdict
    int inliers = 0;
    int overlapping = 0;  ///< source points that land on a valid target cell
    double squared = 0;
};

// One pass of association and linearisation at the estimate T (target <- source). The
// perturbation is on the left, T <- exp(xi) T with xi = (rho, omega), so a moved point q
// changes by rho + omega x q and its distance along the target normal n by n.rho + (q x n).omega.
// Distances are weighed by the depth noise at the target point, sigma = 2 mm + k z^2 (k: the
// camera's depth_noise), relative to a point 1 m away: far readings are noisier.
Normal linearise(const DepthSurface& source, const DepthSurface& target, const SE3& T, double gate, double cos_angle,
                 double huber, int step) {
    Normal normal;
    const Mat3 R = T.linear();
    const double k = target.camera.depth_noise > 0 ? target.camera.depth_noise : 0.0025;
    const auto sigma = [k](double z) { return 0.002 + k * z * z; };
    const double sigma_1m = sigma(1.0);
    for (int r = 0; r < source.rows; r += step) {
        for (int c = 0; c < source.cols; c += step) {
            const size_t i = static_cast<size_t>(r) * source.cols + c;
            if (!source.is_valid(i)) continue;
            const Vec3 q = T * source.points[i].cast<double>();
            const int cell = target.cell_of(q);
            if (cell < 0 || !target.is_valid(cell)) continue;
            ++normal.overlapping;
            const Vec3 p = target.points[cell].cast<double>();
            const Vec3 n = target.normals[cell].cast<double>();
            if ((q - p).norm() > gate) continue;
            if ((R * source.normals[i].cast<double>()).dot(n) < cos_angle) continue;
            const double e = n.dot(q - p);
            Vec6 J;
            J.head<3>() = n;
            J.tail<3>() = q.cross(n);
            const double scale = sigma_1m / sigma(p.z());
            const double scaled = scale * std::abs(e);
            const double w = scale * scale * (scaled <= huber ? 1.0 : huber / scaled);
            normal.H.noalias() += w * J * J.transpose();
            normal.b.noalias() += w * e * J;
            normal.information.noalias() += J * J.transpose();
            normal.squared += e * e;
            ++normal.inliers;
        }
    }
    return normal;
}

}  // namespace

DepthAlignment align_depth(const DepthSurface& source, const DepthSurface& target, const SE3& T_target_source_guess,
                           const DepthAlignmentConfig& config) {
    DepthAlignment result;
    result.T_target_source = T_target_source_guess;
    const int step = std::max(1, config.source_step);
    for (int r = 0; r < source.rows; r += step)
        for (int c = 0; c < source.cols; c += step)
            if (source.is_valid(static_cast<size_t>(r) * source.cols + c)) ++result.candidates;
    if (result.candidates == 0 || target.valid == 0) return result;
    const double cos_angle = std::cos(config.max_normal_angle_deg * M_PI / 180.0);
    const int iterations = std::max(1, config.iterations);
    for (int it = 0; it < iterations; ++it) {
        // The gate shrinks over the first half, then stays at its final width.
        const double t = std::min(1.0, 2.0 * it / iterations);
        const double gate = config.start_distance + t * (config.final_distance - config.start_distance);
        const Normal normal =
            linearise(source, target, result.T_target_source, gate, cos_angle, config.huber, step);
        if (normal.inliers < 6) return result;
        // Damped: a direction the associated points leave free (early on, with few pairs, or
        // a scene that is a plane) takes no step instead of a wild one.
        const Mat6 damped = normal.H + 1e-3 * normal.H.trace() / 6.0 * Mat6::Identity();
        Vec6 xi = damped.ldlt().solve(-normal.b);
        // Steps of at most 5 cm and 3 degrees: association is only right near the estimate.
        const double scale = std::max({1.0, xi.head<3>().norm() / 0.05, xi.tail<3>().norm() / (3.0 * M_PI / 180.0)});
        xi /= scale;
        if (!xi.allFinite()) return result;
        result.T_target_source = normalized(se3_exp(xi) * result.T_target_source);
        if (xi.head<3>().norm() < 5e-4 && xi.tail<3>().norm() < 0.05 * M_PI / 180.0 && t >= 1.0) {
            result.converged = true;
            break;
        }
    }
    // The verdict at the final gate, at the final estimate.
    const Normal normal = linearise(source, target, result.T_target_source, config.verdict_distance, cos_angle,
                                    config.huber, step);
    result.inliers = normal.inliers;
    result.overlapping = normal.overlapping;
    if (normal.inliers < 6) {
        result.converged = false;
        return result;
    }
    result.rmse = std::sqrt(normal.squared / normal.inliers);
    const Eigen::SelfAdjointEigenSolver<Mat6> eigen(normal.information / normal.inliers, Eigen::EigenvaluesOnly);
    result.weakest = eigen.eigenvalues()(0);
    return result;
}

}  // namespace semnav
