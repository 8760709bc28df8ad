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
    /// The same search guided by the vocabulary's direct index: only features under the same
    /// node are compared (ORB-SLAM's SearchByBoW), about 1 % of the pairs. Needs the feature
    /// vectors of both (keyframe.feature_vector(), current.feature_vector).
    int search_by_bow(const KeyFrame& keyframe, Frame& current, float ratio, int max_distance,
                      std::vector<std::pair<int, int>>* matches = nullptr) const;

    /// Projects `points` with current.T_c_w and matches each in a window of `radius` pixels
    /// (times its predicted level's scale). Unlike search_local_points it keeps no state in
    /// the points, so any thread may call it (under the map's shared lock).
    int search_points_by_projection(Frame& current, const std::vector<std::shared_ptr<MapPoint>>& points,
                                    double radius) const;

    /// Pairs (index in kf1, index in kf2) of keypoints without map points that match by
    /// descriptor (ratio 0.6, TH_LOW) and satisfy the epipolar constraint of the two poses
    /// (chi-square 1 dof at 95%), for triangulating new points.
    std::vector<std::pair<int, int>> search_for_triangulation(const KeyFrame& kf1, const KeyFrame& kf2) const;

    /// Projects `points` into `keyframe` and merges each with the keypoint it matches: an
    /// unmatched keypoint gains the observation, a keypoint with another point keeps the one
    /// with more observations (the other is replaced in the map). Caller holds the map's
    /// exclusive lock. Returns the number of fused points.
    int fuse(KeyFrame& keyframe, const std::vector<std::shared_ptr<MapPoint>>& points, double radius,
             class Map& map) const;

    /// Whether `point` is in the frustum of `frame` (cosine of the viewing angle above
    /// `min_view_cos`); fills the point's projection scratch fields.
    bool is_in_frustum(MapPoint& point, const Frame& frame, double min_view_cos) const;

private:
    int match_keyframe(const KeyFrame& keyframe, Frame& current, float ratio, int max_distance,
                       const std::vector<const std::vector<int>*>* allowed,
                       std::vector<std::pair<int, int>>* matches) const;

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
