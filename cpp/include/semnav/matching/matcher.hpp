#pragma once
#include <memory>
#include <vector>

#include "semnav/camera/pinhole_camera.hpp"
#include "semnav/features/orb_config.hpp"
#include "semnav/map/frame.hpp"
#include "semnav/map/keyframe.hpp"
#include "semnav/map/map_point.hpp"

namespace semnav {

/// Descriptor thresholds of ORB-SLAM (Hamming distance out of 256 bits).
constexpr int kMatchThresholdHigh = 100;
constexpr int kMatchThresholdLow = 50;

/// Associates keypoints of the current frame with map points.
class Matcher {
public:
    Matcher(const PinholeCamera& camera, const ScalePyramid& pyramid) : camera_(camera), pyramid_(pyramid) {}

    /// Projects the points matched in `last` with `current.T_c_w` and searches a window of
    /// `radius` pixels (times the level scale). Returns the number of new matches.
    int search_by_projection(Frame& current, const Frame& last, double radius, bool check_orientation) const;

    /// Searches points whose `in_view` projection was prepared (local map tracking).
    int search_local_points(Frame& current, const std::vector<std::shared_ptr<MapPoint>>& points, double radius) const;

    /// Brute-force descriptor search of the keyframe's map points in `current`: best match
    /// within `max_distance` bits passing the ratio test, then rotation consistency;
    /// `matches` receives (keyframe index, current index).
    int search_by_descriptors(const KeyFrame& keyframe, Frame& current, float ratio, int max_distance,
                              std::vector<std::pair<int, int>>* matches = nullptr) const;

    /// Whether `point` is in the frustum of `frame` (cosine of the viewing angle above
    /// `min_view_cos`); fills the point's projection scratch fields.
    bool is_in_frustum(MapPoint& point, const Frame& frame, double min_view_cos) const;

private:
    const PinholeCamera& camera_;
    const ScalePyramid& pyramid_;
};

/// Keeps the matches whose keypoint rotation agrees with the dominant rotations: a 30-bin
/// histogram of angle differences, the three largest bins survive (ORB-SLAM).
class RotationHistogram {
public:
    void add(float angle_a, float angle_b, int index);
    /// Indices (as passed to add) that fall outside the dominant bins.
    std::vector<int> rejected() const;

private:
    static constexpr int kBins = 30;
    std::vector<int> bins_[kBins];
};

}  // namespace semnav
