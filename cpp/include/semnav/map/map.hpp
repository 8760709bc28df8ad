#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <shared_mutex>
#include <vector>

#include "semnav/map/keyframe.hpp"
#include "semnav/map/map_point.hpp"

namespace semnav {

/// The single owner of keyframes and map points. Containers are ordered by id so that
/// anything iterating them (optimisation, saving) is deterministic.
///
/// Locking: `update_mutex()` guards the content of keyframes and points (poses, positions,
/// observations, connections). Tracking holds it shared while it matches and optimises a
/// frame; whoever changes the map (keyframe insertion, local mapping's write-backs) holds it
/// exclusively and briefly. The containers themselves have their own internal lock.
class Map {
public:
    std::shared_ptr<KeyFrame> create_keyframe(uint64_t frame_id, double timestamp, const SE3& T_c_w,
                                              std::shared_ptr<const FrameFeatures> features);
    std::shared_ptr<MapPoint> create_point(const Vec3& p_w, KeyFrame* reference, size_t index,
                                           const ScalePyramid& pyramid);

    /// Removes a point: unlinks it from every keyframe and marks it bad. Exclusive lock.
    void erase_point(const std::shared_ptr<MapPoint>& point);
    /// Fuses `old_point` into `keep` (observations move over). Exclusive lock.
    void replace_point(const std::shared_ptr<MapPoint>& old_point, const std::shared_ptr<MapPoint>& keep);
    /// Removes a keyframe: its observations, covisibility edges, and reattaches its children
    /// to its parent in the spanning tree. Points left unobserved are erased. The keyframe
    /// object stays alive (bad) for frames that refer to it. Exclusive lock.
    void erase_keyframe(const std::shared_ptr<KeyFrame>& keyframe);

    std::vector<std::shared_ptr<KeyFrame>> keyframes() const;
    /// The keyframe with this id, or null if there is none (never created, or erased).
    std::shared_ptr<KeyFrame> keyframe(uint64_t id) const;
    std::vector<std::shared_ptr<MapPoint>> points() const;
    size_t num_keyframes() const;
    size_t num_points() const;
    /// Points ever created (culled and fused ones included).
    size_t points_created() const;
    void clear();

    std::shared_mutex& update_mutex() const { return update_mutex_; }

private:
    mutable std::mutex mutex_;
    mutable std::shared_mutex update_mutex_;
    uint64_t next_keyframe_id_ = 0, next_point_id_ = 0;
    std::map<uint64_t, std::shared_ptr<KeyFrame>> keyframes_;
    std::map<uint64_t, std::shared_ptr<MapPoint>> points_;
};

}  // namespace semnav
