#include "semnav/semantics/floor_plane.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>

namespace semnav {

Plane fit_plane(const std::vector<Vec3>& points, const Vec3& up) {
    Vec3 mean = Vec3::Zero();
    for (const Vec3& p : points) mean += p;
    mean /= static_cast<double>(std::max<size_t>(points.size(), 1));
    Mat3 cov = Mat3::Zero();
    for (const Vec3& p : points) cov += (p - mean) * (p - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Mat3> solver(cov);
    Vec3 n = solver.eigenvectors().col(0).normalized();  // smallest eigenvalue
    if (n.dot(up) < 0) n = -n;
    return {n, -n.dot(mean)};
}

std::optional<Plane> fit_floor(const std::vector<Vec3>& points, const Vec3& up_prior, const Vec3& camera,
                               const FloorFitConfig& config) {
    if (points.size() < 3) return std::nullopt;
    const Vec3 up = up_prior.normalized();
    const double min_cos = std::cos(config.max_tilt_deg * M_PI / 180.0);
    const size_t min_inliers = std::max<size_t>(3, static_cast<size_t>(config.min_inlier_share * points.size()));
    std::mt19937_64 rng(config.seed);
    std::uniform_int_distribution<size_t> pick(0, points.size() - 1);
    // Best plane in the wearer's floor band (most inliers), and the lowest supported plane
    // as the fallback when nothing lies in the band.
    std::optional<Plane> in_band, lowest;
    size_t in_band_inliers = 0;
    double lowest_drop = -1e300;
    for (int it = 0; it < config.iterations; ++it) {
        const Vec3 &a = points[pick(rng)], &b = points[pick(rng)], &c = points[pick(rng)];
        Vec3 n = (b - a).cross(c - a);
        if (n.norm() < 1e-9) continue;
        n.normalize();
        if (n.dot(up) < 0) n = -n;
        if (n.dot(up) < min_cos) continue;
        const Plane plane{n, -n.dot(a)};
        size_t inliers = 0;
        for (const Vec3& p : points)
            if (std::abs(plane.height(p)) < config.inlier_distance) ++inliers;
        if (inliers < min_inliers) continue;
        const double drop = plane.height(camera);  // how far the camera is above the plane
        if (drop >= config.min_camera_height && drop <= config.max_camera_height && inliers > in_band_inliers) {
            in_band = plane;
            in_band_inliers = inliers;
        }
        if (drop > lowest_drop + 0.05) {
            lowest = plane;
            lowest_drop = drop;
        }
    }
    const std::optional<Plane> best = in_band ? in_band : lowest;
    if (!best) return std::nullopt;
    std::vector<Vec3> inliers;
    for (const Vec3& p : points)
        if (std::abs(best->height(p)) < config.inlier_distance) inliers.push_back(p);
    return fit_plane(inliers, up);
}

}  // namespace semnav
