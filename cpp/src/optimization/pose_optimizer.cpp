#include "semnav/optimization/pose_optimizer.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <vector>

#include "semnav/map/map_point.hpp"

namespace semnav {
namespace {

struct Observation {
    size_t index;
    Vec3 p_w;
    double u, v, u_right;  // u_right < 0: no depth, 2D residual only
    double information;    // 1 / sigma^2 of the keypoint's level
    double disparity_sigma;  // px; 0: ORB-SLAM's u_right residual
};

// Scale of the depth row relative to the pixel rows, so one `information` whitens all three:
// with a depth noise model the row is the disparity (bf / z) residual and its sigma is the
// camera's disparity_sigma; without, ORB-SLAM's virtual right-image residual, whitened as a
// keypoint.
double depth_row_scale(const Observation& o) {
    return o.disparity_sigma > 0 ? 1.0 / (o.disparity_sigma * std::sqrt(o.information)) : 1.0;
}

// Residual of one observation at the point p_c (camera coordinates, in front of the camera).
Eigen::Vector3d residual(const Observation& o, const Vec3& p, const PinholeCamera& cam) {
    const double iz = 1.0 / p.z();
    const double u = cam.fx * p.x() * iz + cam.cx;
    const double v = cam.fy * p.y() * iz + cam.cy;
    double depth = 0.0;
    if (o.u_right >= 0)
        depth = o.disparity_sigma > 0 ? depth_row_scale(o) * ((o.u - o.u_right) - cam.bf() * iz)
                                      : o.u_right - (u - cam.bf() * iz);
    return {o.u - u, o.v - v, depth};
}

// Residual and Jacobian (w.r.t. a left perturbation of T_c_w, xi = (rho, omega)) of one
// observation. Returns false when the point is behind the camera.
bool linearize(const Observation& o, const SE3& T_c_w, const PinholeCamera& cam,
               Eigen::Vector3d& r, Eigen::Matrix<double, 3, 6>& J) {
    const Vec3 p = T_c_w * o.p_w;
    if (p.z() <= 1e-6) return false;
    const double iz = 1.0 / p.z(), iz2 = iz * iz;
    r = residual(o, p, cam);
    Eigen::Matrix<double, 3, 3> dproj;  // d(u, v, u_right or disparity)/d(p_c)
    dproj << cam.fx * iz, 0, -cam.fx * p.x() * iz2, 0, cam.fy * iz, -cam.fy * p.y() * iz2,
        cam.fx * iz, 0, -cam.fx * p.x() * iz2 + cam.bf() * iz2;
    if (o.disparity_sigma > 0) dproj.row(2) << 0, 0, -depth_row_scale(o) * cam.bf() * iz2;
    if (o.u_right < 0) dproj.row(2).setZero();
    Eigen::Matrix<double, 3, 6> dp;  // d(p_c)/d(xi) = [I, -[p]x]
    dp.leftCols<3>().setIdentity();
    dp.rightCols<3>() = -hat(p);
    J = -dproj * dp;  // residual = measured - predicted
    return true;
}

// Whitened squared residual; used for every cost evaluation and outlier test, so it skips
// the Jacobian.
double chi2(const Observation& o, const SE3& T, const PinholeCamera& cam) {
    const Vec3 p = T * o.p_w;
    if (p.z() <= 1e-6) return 1e12;
    return residual(o, p, cam).squaredNorm() * o.information;
}

double huber_weight(double chi2_value, double delta2) {
    // IRLS weight of the Huber kernel on the whitened residual.
    return chi2_value <= delta2 ? 1.0 : std::sqrt(delta2 / chi2_value);
}

}  // namespace

int optimize_pose(Frame& frame, const PinholeCamera& camera, const ScalePyramid& pyramid) {
    std::vector<Observation> obs;
    const FrameFeatures& f = *frame.features;
    for (size_t i = 0; i < frame.points.size(); ++i) {
        if (!frame.points[i]) continue;
        frame.outlier[i] = frame.points[i]->is_dynamic();  // a moving thing is no landmark
        if (frame.outlier[i]) continue;
        const cv::KeyPoint& kp = f.keypoints[i];
        obs.push_back({i, frame.points[i]->position(), kp.pt.x, kp.pt.y, f.u_right[i],
                       pyramid.inv_sigma2[kp.octave], f.disparity_sigma(i, camera)});
    }
    if (obs.size() < 3) return 0;
    const std::vector<Observation> measured = obs;
    std::vector<bool> outlier(obs.size(), false);
    SE3 T = frame.T_c_w;
    constexpr int kRounds = 4, kIterations = 10;
    for (int round = 0; round < kRounds; ++round) {
        const bool robust = round < kRounds - 1;  // last round: plain least squares on inliers
        double lambda = 1e-4;
        auto cost = [&](const SE3& pose) {
            double c = 0;
            for (size_t k = 0; k < obs.size(); ++k) {
                if (outlier[k]) continue;
                const double e = chi2(obs[k], pose, camera);
                const double d2 = obs[k].u_right >= 0 ? kChi2Stereo : kChi2Mono;
                c += (robust && e > d2) ? 2 * std::sqrt(d2 * e) - d2 : e;
            }
            return c;
        };
        double current_cost = cost(T);
        for (int it = 0; it < kIterations; ++it) {
            Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
            Vec6 g = Vec6::Zero();
            Eigen::Vector3d r;
            Eigen::Matrix<double, 3, 6> J;
            for (size_t k = 0; k < obs.size(); ++k) {
                if (outlier[k] || !linearize(obs[k], T, camera, r, J)) continue;
                const double e = r.squaredNorm() * obs[k].information;
                const double d2 = obs[k].u_right >= 0 ? kChi2Stereo : kChi2Mono;
                const double w = obs[k].information * (robust ? huber_weight(e, d2) : 1.0);
                H.noalias() += w * J.transpose() * J;
                g.noalias() += w * J.transpose() * r;
            }
            bool accepted = false;
            double step = 0;
            for (int attempt = 0; attempt < 5 && !accepted; ++attempt) {
                Eigen::Matrix<double, 6, 6> A = H;
                A.diagonal() *= (1.0 + lambda);
                const Vec6 delta = A.ldlt().solve(-g);
                if (!delta.allFinite()) break;
                const SE3 candidate = se3_exp(delta) * T;
                const double new_cost = cost(candidate);
                if (new_cost < current_cost) {
                    T = candidate;
                    current_cost = new_cost;
                    lambda = std::max(lambda * 0.1, 1e-7);
                    step = delta.norm();
                    accepted = true;
                } else {
                    lambda *= 10;
                }
            }
            if (!accepted || step < 1e-7) break;
        }
        // Re-classify every observation against the updated pose (outliers may come back).
        for (size_t k = 0; k < obs.size(); ++k) {
            obs[k] = measured[k];
            const double d2 = obs[k].u_right >= 0 ? kChi2Stereo : kChi2Mono;
            outlier[k] = chi2(obs[k], T, camera) > d2;
            if (outlier[k] && obs[k].disparity_sigma > 0) {
                // Under a depth noise model a keypoint whose depth disagrees but whose pixel
                // agrees is a bad depth reading (an edge, a reflection), not a bad match: it
                // counts as a 2D observation this round (its depth may agree again later).
                obs[k].u_right = -1;
                outlier[k] = chi2(obs[k], T, camera) > kChi2Mono;
                if (outlier[k]) obs[k] = measured[k];
            }
        }
    }
    frame.T_c_w = normalized(T);
    int inliers = 0;
    for (size_t k = 0; k < obs.size(); ++k) {
        frame.outlier[obs[k].index] = outlier[k];
        if (!outlier[k]) ++inliers;
    }
    return inliers;
}

}  // namespace semnav
