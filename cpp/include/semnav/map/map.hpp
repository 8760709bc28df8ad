#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include "semnav/map/keyframe.hpp"
#include "semnav/map/map_point.hpp"

namespace semnav {

/// The single owner of keyframes and map points. Containers are ordered by id so that
/// anything iterating them (optimisation, saving) is deterministic.
class Map {
public:
    std::shared_ptr<KeyFrame> create_keyframe(uint64_t frame_id, double timestamp, const SE3& T_c_w,
                                              std::shared_ptr<const FrameFeatures> features);
    std::shared_ptr<MapPoint> create_point(const Vec3& p_w, KeyFrame* reference, size_t index,
                                           const ScalePyramid& pyramid);

    std::vector<std::shared_ptr<KeyFrame>> keyframes() const;
    std::vector<std::shared_ptr<MapPoint>> points() const;
    size_t num_keyframes() const;
    size_t num_points() const;
    void clear();

private:
    mutable std::mutex mutex_;
    uint64_t next_keyframe_id_ = 0, next_point_id_ = 0;
    std::map<uint64_t, std::shared_ptr<KeyFrame>> keyframes_;
    std::map<uint64_t, std::shared_ptr<MapPoint>> points_;
};

}  // namespace semnav
