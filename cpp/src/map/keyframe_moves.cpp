#include "semnav/map/keyframe_moves.hpp"

namespace semnav {

void KeyframeMoves::record(const KeyFrame& keyframe, const SE3& old_pose) {
    old_T_c_w[&keyframe] = old_pose;
    new_T_c_w[&keyframe] = keyframe.T_c_w();
}

std::optional<SE3> KeyframeMoves::world_change_through(const KeyFrame& keyframe) const {
    // A keyframe culled before the move left the map's lists, and its pose follows its parent
    // through the relative pose frozen at culling: its first listed ancestor's move is its own.
    const KeyFrame* through = &keyframe;
    auto it = old_T_c_w.find(through);
    while (it == old_T_c_w.end() && through->is_bad() && through->parent()) {
        through = through->parent();
        it = old_T_c_w.find(through);
    }
    if (it == old_T_c_w.end()) return std::nullopt;
    return it->second.inverse() * new_T_c_w.at(through);
}

}  // namespace semnav
