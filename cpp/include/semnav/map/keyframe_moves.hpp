#pragma once
#include <map>
#include <optional>

#include "semnav/map/keyframe.hpp"

namespace semnav {

class Map;
struct ScalePyramid;

/// Keyframes one optimisation moved (a loop's pose graph, a global bundle adjustment): each
/// one's pose before and after, so that what was posed relative to one of them (the tracker's
/// last frame) can follow it. The poses after are kept rather than read later: a second
/// optimisation may move the keyframes again before anyone follows the first, and it has its
/// own record.
struct KeyframeMoves {
    std::map<const KeyFrame*, SE3> old_T_c_w, new_T_c_w;

    /// Records `keyframe` as moved from `old_T_c_w` to its current pose.
    void record(const KeyFrame& keyframe, const SE3& old_T_c_w);
    /// T_wold_wnew: the change of world coordinates that keeps a pose fixed relative to
    /// `keyframe`, through the keyframe itself where it was moved, or else (culled before the
    /// move, so not listed) through its first listed ancestor, which it moves with. Empty when
    /// none is listed.
    std::optional<SE3> world_change_through(const KeyFrame& keyframe) const;
};

/// Makes map `map_id` whole again after an optimisation that solved without the map lock (a
/// global bundle adjustment, a loop's pose graph): keyframes the tracker made meanwhile are not in `moves` and were
/// posed against the old poses. Each follows its spanning-tree parent's move (ORB-SLAM's global
/// BA does the same), in id order so that a parent made meanwhile is carried first, and is added
/// to `moves`, so the tracker follows it too. Then every point of the map follows its oldest
/// observer's move: what a carried keyframe made, and what the optimisation left out (points on
/// moving things); call under the map's exclusive lock before the optimised points are written,
/// so that a solved point ends at its solution. (A point made meanwhile has the keyframe that
/// made it for its oldest observer only while no mapper triangulates beside the solve: both run
/// on the mapping thread, or after it stopped.) Returns the keyframes carried.
int carry_unlisted_keyframes(Map& map, uint32_t map_id, KeyframeMoves& moves, const ScalePyramid& pyramid);

}  // namespace semnav
