#pragma once
#include <cstdint>
#include <optional>
#include <vector>

#include "semnav/core/se3.hpp"

namespace semnav {

/// A plane n·p + d = 0 with unit normal n pointing up (away from below the floor).
struct Plane {
    Vec3 normal = Vec3::UnitZ();
    double d = 0;
    double height(const Vec3& p) const { return normal.dot(p) + d; }
};

struct FloorFitConfig {
    double max_tilt_deg = 45;   ///< the floor's normal is within this of the up prior (a chest camera looks down)
    double inlier_distance = 0.03;  ///< metres
    int iterations = 300;
    /// Horizontal surfaces are within this of the best-supported candidate's normal (often a
    /// counter's; with 3 deg one 60-frame test walk got a plane 0.99 m under the camera), and
    /// another level only when lower by more than `level_gap_m` at the camera. Depth bends a
    /// far floor by centimetres, so planes fitted to parts of it differ by degrees, and the one
    /// drawn lowest at the camera is not another level: with 5 cm, 32 of 64 fits of 60-frame
    /// sample walks were more than 2 deg off (up to 7.5); with 15 cm, 2 (a stair's riser is
    /// 17 cm, so stairs stay levels; 20 cm: none).
    double level_tolerance_deg = 5;
    double level_gap_m = 0.15;
    double min_inlier_share = 0.05;  ///< of the points, for a plane to count
    /// A worn camera is this far above the floor (chest: ~1.2 m, head: ~1.6 m); a table top
    /// or a seat lies closer below it, a lower floor (stairs down) farther.
    double min_camera_height = 0.9, max_camera_height = 2.2;
    /// A floor candidate needs this share of the best-supported candidate's inliers ...
    double min_relative_support = 0.05;
    /// ... and floor points within this horizontal distance of the camera's foot point.
    double max_foot_distance = 2.5;
    uint64_t seed = 1;
};

/// The floor of a point cloud seen from `camera`: among planes whose normal is within
/// max_tilt_deg of `up` and that hold min_inlier_share of the points (RANSAC), the lowest
/// one lying min..max_camera_height below the camera that reaches near the camera's foot
/// point and holds min_relative_support of the best candidate's inliers (a counter is higher,
/// a lower floor far ahead is a drop-off); then least squares on its inliers. nullopt when
/// no such plane exists: no floor is better than a counter top taken for one.
std::optional<Plane> fit_floor(const std::vector<Vec3>& points, const Vec3& up, const Vec3& camera,
                               const FloorFitConfig& config);

/// Least-squares plane through `points` (normal oriented along `up`).
Plane fit_plane(const std::vector<Vec3>& points, const Vec3& up);

}  // namespace semnav
