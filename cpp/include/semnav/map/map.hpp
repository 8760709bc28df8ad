#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <shared_mutex>
#include <vector>

#include "semnav/map/keyframe.hpp"
#include "semnav/map/keyframe_database.hpp"
#include "semnav/map/map_point.hpp"

namespace semnav {

/// The single owner of keyframes and map points. Containers are ordered by id so that
/// anything iterating them (optimisation, saving) is deterministic.
///
/// It is also the atlas: keyframes and points carry the id of the map they belong to. A new
/// map starts when tracking is lost for good; maps never share points or covisibility edges,
/// so local tracking, mapping and BA stay within one map without knowing of the others,
/// until place recognition merges two (transform_map).
///
/// Locking: `update_mutex()` guards the content of keyframes and points (poses, positions,
/// observations, connections). Tracking holds it shared while it matches and optimises a
/// frame; whoever changes the map (keyframe insertion, local mapping's write-backs) holds it
/// exclusively and briefly. The containers themselves have their own internal lock.
class Map {
public:
    std::shared_ptr<KeyFrame> create_keyframe(uint64_t frame_id, double timestamp, const SE3& T_c_w,
                                              std::shared_ptr<const FrameFeatures> features, uint32_t map_id = 0);
    /// An id for a new map (the first map is 0).
    uint32_t new_map_id();
    /// Maps created so far (merged ones included).
    uint32_t maps_created() const;
    /// Moves map `moving` into map `anchor`: every keyframe pose and point position of
    /// `moving` is re-expressed through T_anchor_moving and relabelled. Exclusive lock.
    void transform_map(uint32_t moving, uint32_t anchor, const SE3& T_anchor_moving);
    /// Keyframes (good ones) of one map.
    std::vector<std::shared_ptr<KeyFrame>> keyframes_of(uint32_t map_id) const;
    /// A keyframe or point read from a saved map, with its saved id (loading only; the map
    /// was empty). The id counters move past them.
    void restore(const std::shared_ptr<KeyFrame>& keyframe);
    void restore(const std::shared_ptr<MapPoint>& point);
    void restore_map_ids(uint32_t next_map_id);
    /// Place recognition index over the good keyframes (filled by whoever owns the loop).
    KeyFrameDatabase& places() { return places_; }
    const KeyFrameDatabase& places() const { return places_; }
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
    /// Keyframes of one map of the atlas (a young map after being lost counts its own).
    size_t num_keyframes_of(uint32_t map_id) const;
    size_t num_points() const;
    /// Points ever created (culled and fused ones included).
    size_t points_created() const;
    void clear();

    std::shared_mutex& update_mutex() const { return update_mutex_; }

private:
    mutable std::mutex mutex_;
    mutable std::shared_mutex update_mutex_;
    uint64_t next_keyframe_id_ = 0, next_point_id_ = 0;
    uint32_t next_map_id_ = 1;
    KeyFrameDatabase places_;
    std::map<uint64_t, std::shared_ptr<KeyFrame>> keyframes_;
    std::map<uint64_t, std::shared_ptr<MapPoint>> points_;
};

}  // namespace semnav
