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

// Calls f(i) for the source cells a fit samples: every step-th along rows and columns, valid
// ones, in row order.
template <typename F>
void for_each_sampled_cell(const DepthSurface& source, int step, F&& f) {
    for (int r = 0; r < source.rows; r += step) {
        for (int c = 0; c < source.cols; c += step) {
            const size_t i = static_cast<size_t>(r) * source.cols + c;
            if (source.is_valid(i)) f(i);
        }
    }
}

// One pass of association and linearisation at the estimate T (first target <- source). The
// perturbation is on the left, T <- exp(xi) T with xi = (rho, omega), so a moved point q
// changes by rho + omega x q and its distance along the target normal n by n.rho + (q x n).omega
// (both in the first target's camera). Each source point pairs with the nearest agreeing cell
// among the targets. Distances are weighed by the depth noise at the target point, sigma =
// 2 mm + k z^2 (k: the camera's depth_noise), relative to a point 1 m away: far readings are
// noisier.
Normal linearise(const DepthSurface& source, const std::vector<DepthTarget>& targets, const SE3& T, double gate,
                 double cos_angle, double huber, int step) {
    Normal normal;
    const double k = targets.front().surface->camera.depth_noise > 0 ? targets.front().surface->camera.depth_noise
                                                                       : 0.0025;
    const auto sigma = [k](double z) { return 0.002 + k * z * z; };
    const double sigma_1m = sigma(1.0);
    std::vector<SE3> T_k_source(targets.size()), T_first_k(targets.size());
    for (size_t t = 0; t < targets.size(); ++t) {
        T_k_source[t] = targets[t].T_target_first * T;
        T_first_k[t] = targets[t].T_target_first.inverse();
    }
    for_each_sampled_cell(source, step, [&](size_t i) {
        const Vec3 point = source.points[i].cast<double>();
        const Vec3 normal_s = source.normals[i].cast<double>();
        const Vec3 q = T * point;  // in the first target's camera, where the perturbation is
        bool lands = false;
        double best = gate;
        Vec3 p = Vec3::Zero(), n = Vec3::Zero();  // set with target_z, read only then
        double target_z = 0;
        for (size_t t = 0; t < targets.size(); ++t) {
            const DepthSurface& target = *targets[t].surface;
            const Vec3 q_k = t == 0 ? q : T_k_source[t] * point;
            const int cell = target.cell_of(q_k);
            if (cell < 0 || !target.is_valid(cell)) continue;
            lands = true;
            const Vec3 p_k = target.points[cell].cast<double>();
            const double distance = (q_k - p_k).norm();
            if (distance > best) continue;
            const Vec3 n_k = target.normals[cell].cast<double>();
            if ((T_k_source[t].linear() * normal_s).dot(n_k) < cos_angle) continue;
            best = distance;
            p = t == 0 ? p_k : T_first_k[t] * p_k;
            n = t == 0 ? n_k : T_first_k[t].linear() * n_k;
            target_z = p_k.z();
        }
        if (lands) ++normal.overlapping;
        if (target_z <= 0) return;
        const double e = n.dot(q - p);
        Vec6 J;
        J.head<3>() = n;
        J.tail<3>() = q.cross(n);
        const double scale = sigma_1m / sigma(target_z);
        const double scaled = scale * std::abs(e);
        const double w = scale * scale * (scaled <= huber ? 1.0 : huber / scaled);
        normal.H.noalias() += w * J * J.transpose();
        normal.b.noalias() += w * e * J;
        normal.information.noalias() += J * J.transpose();
        normal.squared += e * e;
        ++normal.inliers;
    });
    return normal;
}

}  // namespace

DepthAlignment align_depth(const DepthSurface& source, const DepthSurface& target, const SE3& T_target_source_guess,
                           const DepthAlignmentConfig& config) {
    return align_depth(source, std::vector<DepthTarget>{{&target, SE3::Identity()}}, T_target_source_guess, config);
}

DepthAlignment align_depth(const DepthSurface& source, const std::vector<DepthTarget>& targets,
                           const SE3& T_first_source_guess, const DepthAlignmentConfig& config) {
    DepthAlignment result;
    result.T_target_source = T_first_source_guess;
    const int step = std::max(1, config.source_step);
    for_each_sampled_cell(source, step, [&](size_t) { ++result.candidates; });
    const bool any_target = std::any_of(targets.begin(), targets.end(),
                                        [](const DepthTarget& t) { return t.surface && t.surface->valid > 0; });
    if (result.candidates == 0 || !any_target) return result;
    const double cos_angle = std::cos(config.max_normal_angle_deg * M_PI / 180.0);
    const int iterations = std::max(1, config.iterations);
    for (int it = 0; it < iterations; ++it) {
        // The gate shrinks over the first half, then stays at its final width.
        const double t = std::min(1.0, 2.0 * it / iterations);
        const double gate = config.start_distance + t * (config.final_distance - config.start_distance);
        const Normal normal =
            linearise(source, targets, result.T_target_source, gate, cos_angle, config.huber, step);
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
    const Normal normal = linearise(source, targets, result.T_target_source, config.verdict_distance, cos_angle,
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

std::vector<bool> cells_in_view(const DepthSurface& source, const DepthSurface& target, const SE3& T_target_source,
                                const DepthAlignmentConfig& config) {
    std::vector<bool> in_view;
    for_each_sampled_cell(source, std::max(1, config.source_step), [&](size_t i) {
        const int cell = target.cell_of(T_target_source * source.points[i].cast<double>());
        in_view.push_back(cell >= 0 && target.is_valid(cell));
    });
    return in_view;
}

}  // namespace semnav
