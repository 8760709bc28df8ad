#include "semnav/semantics/floor_plane.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <tuple>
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
    std::mt19937_64 rng(config.seed);
    // Local samples: the second and third point come from near the first (points ordered by
    // 25 cm cells), so a plane that holds 10 % of the points is drawn 1 in ~10 tries, not 1 in
    // 1000. Scoring uses at most 100k points.
    std::vector<size_t> order(points.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    auto cell = [&](size_t i) {
        const Vec3& p = points[i];
        return std::make_tuple(std::floor(p.x() / 0.25), std::floor(p.y() / 0.25), std::floor(p.z() / 0.25));
    };
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return cell(a) < cell(b); });
    std::vector<Vec3> scored;
    const size_t stride = std::max<size_t>(1, points.size() / 100000);
    for (size_t i = 0; i < points.size(); i += stride) scored.push_back(points[i]);
    const size_t min_scored = std::max<size_t>(3, static_cast<size_t>(config.min_inlier_share * scored.size()));
    std::uniform_int_distribution<size_t> pick(0, points.size() - 1);
    std::uniform_int_distribution<int> near(-40, 40);
    auto neighbour = [&](size_t k) {
        const long j = std::clamp<long>(static_cast<long>(k) + near(rng), 0, static_cast<long>(order.size()) - 1);
        return order[static_cast<size_t>(j)];
    };
    struct Candidate {
        Plane plane;
        size_t inliers;
        double drop;     // camera height above the plane
        double nearest;  // horizontal distance from below the camera to the plane's nearest inlier
    };
    std::vector<Candidate> candidates;
    for (int it = 0; it < config.iterations; ++it) {
        const size_t k = pick(rng);
        const Vec3 &a = points[order[k]], &b = points[neighbour(k)], &c = points[neighbour(k)];
        Vec3 n = (b - a).cross(c - a);
        if (n.norm() < 1e-9) continue;
        n.normalize();
        if (n.dot(up) < 0) n = -n;
        if (n.dot(up) < min_cos) continue;
        Plane plane{n, -n.dot(a)};
        // Three nearby points give a rough normal: refit once on the plane's inliers.
        std::vector<Vec3> support;
        for (const Vec3& p : scored)
            if (std::abs(plane.height(p)) < 2 * config.inlier_distance) support.push_back(p);
        if (support.size() < min_scored) continue;
        plane = fit_plane(support, up);
        if (plane.normal.dot(up) < min_cos) continue;
        size_t inliers = 0;
        double nearest = 1e300;
        const Vec3 foot = camera - plane.height(camera) * plane.normal;
        for (const Vec3& p : scored)
            if (std::abs(plane.height(p)) < config.inlier_distance) {
                ++inliers;
                nearest = std::min(nearest, (p - foot).squaredNorm());
            }
        if (inliers >= min_scored) candidates.push_back({plane, inliers, plane.height(camera), std::sqrt(nearest)});
    }
    if (candidates.empty()) return std::nullopt;
    // The floor is what the wearer stands on: in the band below the camera, reaching near the
    // camera's foot, well supported; the lowest such plane (a counter or table is higher; a
    // lower floor far ahead is a drop-off, not where the wearer stands).
    // Horizontal surfaces (floor, counter, table) share gravity's normal: take it from the
    // best-supported candidate, and drop candidates tilted from it (a plane cutting across a
    // floor and a lower level can look lower at the camera than the floor itself).
    const Candidate* dominant = &candidates.front();
    for (const Candidate& c : candidates)
        if (c.inliers > dominant->inliers) dominant = &c;
    const Vec3 vertical = dominant->plane.normal;
    const double max_tilt = std::cos(config.level_tolerance_deg * M_PI / 180.0);
    std::vector<Candidate> level;
    for (const Candidate& c : candidates)
        if (c.plane.normal.dot(vertical) >= max_tilt) level.push_back(c);
    candidates.swap(level);
    size_t best_support = 0;
    for (const Candidate& c : candidates)
        if (c.drop >= config.min_camera_height && c.drop <= config.max_camera_height)
            best_support = std::max(best_support, c.inliers);
    const Candidate* chosen = nullptr;
    for (const Candidate& c : candidates) {
        const bool in_band = c.drop >= config.min_camera_height && c.drop <= config.max_camera_height;
        if (!in_band || c.inliers < config.min_relative_support * best_support || c.nearest > config.max_foot_distance)
            continue;
        if (!chosen || c.drop > chosen->drop + config.level_gap_m ||
            (std::abs(c.drop - chosen->drop) <= config.level_gap_m && c.inliers > chosen->inliers))
            chosen = &c;
    }
    // Nothing where a floor must be: better no floor than a counter top taken for one (every
    // obstacle height would be wrong).
    if (!chosen) return std::nullopt;
    std::vector<Vec3> inliers;
    for (const Vec3& p : points)
        if (std::abs(chosen->plane.height(p)) < config.inlier_distance) inliers.push_back(p);
    return fit_plane(inliers, up);
}

}  // namespace semnav
