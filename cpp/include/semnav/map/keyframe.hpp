#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <vector>

#include "semnav/map/frame_features.hpp"
#include "semnav/map/map_point.hpp"

namespace semnav {

/// A frame kept in the map: its features, its pose and the map points it observes.
class KeyFrame {
public:
    KeyFrame(uint64_t id, uint64_t frame_id, double timestamp, const SE3& T_c_w,
             std::shared_ptr<const FrameFeatures> features);

    uint64_t id() const { return id_; }
    uint64_t frame_id() const { return frame_id_; }
    double timestamp() const { return timestamp_; }
    const SE3& T_c_w() const { return T_c_w_; }
    SE3 T_w_c() const { return T_c_w_.inverse(); }
    Vec3 camera_center() const { return T_c_w_.inverse().translation(); }
    void set_pose(const SE3& T_c_w) { T_c_w_ = T_c_w; }
    const FrameFeatures& features() const { return *features_; }

    const std::vector<std::shared_ptr<MapPoint>>& points() const { return points_; }
    const std::shared_ptr<MapPoint>& point(size_t index) const { return points_[index]; }
    void set_point(size_t index, std::shared_ptr<MapPoint> point) { points_[index] = std::move(point); }
    /// Number of points observed by at least `min_observations` keyframes.
    int tracked_points(size_t min_observations) const;

    /// Recomputes covisibility weights (shared map points) with the other keyframes.
    void update_connections();
    const std::map<KeyFrame*, int, KeyFrameIdLess>& connections() const { return connections_; }
    /// Up to `n` covisible keyframes, most shared points first.
    std::vector<KeyFrame*> best_covisible(size_t n) const;

    // Tracking scratch.
    uint64_t local_map_frame = 0;

private:
    uint64_t id_, frame_id_;
    double timestamp_;
    SE3 T_c_w_;
    std::shared_ptr<const FrameFeatures> features_;
    std::vector<std::shared_ptr<MapPoint>> points_;
    std::map<KeyFrame*, int, KeyFrameIdLess> connections_;
};

}  // namespace semnav
