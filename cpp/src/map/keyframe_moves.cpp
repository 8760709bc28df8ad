#include "semnav/map/keyframe_moves.hpp"

#include "semnav/map/map.hpp"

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

int carry_unlisted_keyframes(Map& map, uint32_t map_id, KeyframeMoves& moves, const ScalePyramid& pyramid) {
    int carried = 0;
    for (const auto& kf : map.keyframes_of(map_id)) {  // by id: parents before children
        if (kf->is_bad() || moves.old_T_c_w.count(kf.get()) || !kf->parent()) continue;
        const std::optional<SE3> T_wold_wnew = moves.world_change_through(*kf->parent());
        if (!T_wold_wnew) continue;
        const SE3 old_T_c_w = kf->T_c_w();
        kf->set_pose(old_T_c_w * *T_wold_wnew);
        moves.record(*kf, old_T_c_w);
        ++carried;
    }
    // Every point with its oldest observer (those a carried keyframe made, and those the
    // optimisation left out: on moving things); the solved ones are written after this.
    std::map<const KeyFrame*, std::optional<SE3>> change_of;
    for (const auto& p : map.points()) {
        if (p->is_bad() || p->map_id() != map_id || p->observations().empty()) continue;
        const KeyFrame* oldest = p->observations().begin()->first;  // ordered by id
        auto it = change_of.find(oldest);
        if (it == change_of.end()) it = change_of.emplace(oldest, moves.world_change_through(*oldest)).first;
        if (!it->second) continue;
        p->set_position(it->second->inverse() * p->position());
        p->update_normal_and_depth(pyramid);
    }
    return carried;
}

}  // namespace semnav
