#pragma once
#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include "semnav/loop/map_merger.hpp"
#include "semnav/map/keyframe_moves.hpp"

namespace semnav {

/// What a loop correction did: every keyframe's pose before and after it (so whoever tracks
/// against one can follow), and the loop's two keyframes.
struct LoopCorrection {
    uint32_t map_id = 0;
    uint64_t query_keyframe = 0, match_keyframe = 0;
    int inliers = 0, points_fused = 0, keyframes_moved = 0;
    int keyframes_carried = 0;  ///< made by tracking while the pose graph was solved
    double correction_m = 0, correction_deg = 0;  ///< how far the query keyframe moved
    KeyframeMoves moves;
};

/// Loop closing within one map: a new keyframe that recognises an older keyframe of its own
/// map that it is not covisible with (drift kept them apart) is verified like a merge, then
/// the map is corrected by a pose graph over the spanning tree, the strong covisibility edges
/// (>= 100 shared points) and the loop edges, points move with their first observer, the seam
/// is fused. Runs on the mapping thread between keyframes; the pose graph is solved with no
/// map lock held (tracking goes on; keyframes it makes meanwhile follow their parents), the
/// poses and points are written under the exclusive lock.
class LoopCloser {
public:
    LoopCloser(std::shared_ptr<Map> map, const PinholeCamera& camera, const ScalePyramid& pyramid,
               const PlaceConfig& config);

    /// A loop is accepted only when two consecutive keyframes find it with the same
    /// correction (within 10 cm and 3 deg) and it turns the map by at most 20 deg: repeated
    /// structure (tiles, identical doors) can pass one geometric check at a wrong place, and
    /// a wrong loop would bend the whole map.
    std::optional<MergeCandidate> detect(const std::shared_ptr<KeyFrame>& keyframe);
    /// `on_moved` runs under the lock right after the poses moved (the tracker follows).
    LoopCorrection close(const MergeCandidate& loop, const std::function<void(const LoopCorrection&)>& on_moved);

    /// Loop candidates refused because the depth saw through the map there (look-alikes).
    size_t refused_by_depth() const { return refused_by_depth_; }
    /// Loop candidates whose correction was larger than drift over the way between the two
    /// keyframes could make (a look-alike further along: repeated texture on a flat wall).
    size_t refused_beyond_drift() const { return refused_beyond_drift_; }

private:
    std::atomic<size_t> refused_by_depth_{0};
    std::atomic<size_t> refused_beyond_drift_{0};
    struct LoopEdge {
        std::weak_ptr<KeyFrame> a, b;
        SE3 T_a_b;
    };
    std::shared_ptr<Map> map_;
    const PinholeCamera& camera_;
    const ScalePyramid& pyramid_;
    PlaceConfig config_;
    Matcher matcher_;
    std::vector<LoopEdge> loops_;
    std::optional<MergeCandidate> pending_;  ///< found by the previous keyframe, not yet confirmed
};

}  // namespace semnav
