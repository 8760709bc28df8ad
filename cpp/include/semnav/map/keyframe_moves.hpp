#pragma once
#include <map>
#include <optional>

#include "semnav/map/keyframe.hpp"

namespace semnav {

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

}  // namespace semnav
