#include "semnav/map/map.hpp"

#include <algorithm>

namespace semnav {

std::shared_ptr<KeyFrame> Map::create_keyframe(uint64_t frame_id, double timestamp, const SE3& T_c_w,
                                               std::shared_ptr<const FrameFeatures> features, uint32_t map_id) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto kf = std::make_shared<KeyFrame>(next_keyframe_id_++, frame_id, timestamp, T_c_w, std::move(features), map_id);
    keyframes_.emplace(kf->id(), kf);
    return kf;
}

std::shared_ptr<MapPoint> Map::create_point(const Vec3& p_w, KeyFrame* reference, size_t index,
                                           const ScalePyramid& pyramid) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto p = std::make_shared<MapPoint>(next_point_id_++, p_w, reference, index, pyramid);
    points_.emplace(p->id(), p);
    return p;
}

void Map::erase_point(const std::shared_ptr<MapPoint>& point) {
    if (!point || point->is_bad()) return;
    point->set_bad();
    const Observations observations = point->observations();
    for (const auto& [kf, index] : observations) {
        if (kf->point(index) == point) kf->set_point(index, nullptr);
        point->erase_observation(kf);
    }
    std::lock_guard<std::mutex> lock(mutex_);
    points_.erase(point->id());
}

void Map::replace_point(const std::shared_ptr<MapPoint>& old_point, const std::shared_ptr<MapPoint>& keep) {
    if (!old_point || !keep || old_point == keep || old_point->is_bad() || keep->is_bad()) return;
    const Observations observations = old_point->observations();
    for (const auto& [kf, index] : observations) {
        if (!keep->observed_by(kf)) {
            kf->set_point(index, keep);
            keep->add_observation(kf, index);
        } else if (kf->point(index) == old_point) {
            kf->set_point(index, nullptr);  // the keyframe already sees `keep` elsewhere
        }
        old_point->erase_observation(kf);
    }
    keep->increase_found(old_point->found());
    keep->increase_visible(old_point->visible());
    keep->update_descriptor();
    old_point->set_replaced_by(keep);
    old_point->set_bad();
    std::lock_guard<std::mutex> lock(mutex_);
    points_.erase(old_point->id());
}

void Map::erase_keyframe(const std::shared_ptr<KeyFrame>& keyframe) {
    if (!keyframe || keyframe->is_bad()) return;
    for (size_t i = 0; i < keyframe->points().size(); ++i) {
        const std::shared_ptr<MapPoint> point = keyframe->point(i);
        if (!point || point->is_bad()) continue;
        point->erase_observation(keyframe.get());
        keyframe->set_point(i, nullptr);
        if (point->num_observations() == 0) {
            point->set_bad();
            std::lock_guard<std::mutex> lock(mutex_);
            points_.erase(point->id());
        }
    }
    for (const auto& [kf, weight] : keyframe->connections()) kf->erase_connection(keyframe.get());
    // Children move to the culled keyframe's parent: an ancestor, so the tree stays acyclic.
    std::shared_ptr<KeyFrame> parent = keyframe->parent() ? keyframe->parent()->shared_from_this() : nullptr;
    const std::set<KeyFrame*, KeyFrameIdLess> children = keyframe->children();
    for (KeyFrame* child : children) child->set_parent(parent);
    places_.erase(keyframe.get());
    keyframe->set_bad();  // freezes the pose relative to the parent first
    if (parent) parent->erase_child(keyframe.get());  // it keeps its parent for its pose
    std::lock_guard<std::mutex> lock(mutex_);
    keyframes_.erase(keyframe->id());
}

std::vector<std::shared_ptr<KeyFrame>> Map::keyframes() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<std::shared_ptr<KeyFrame>> out;
    out.reserve(keyframes_.size());
    for (const auto& [id, kf] : keyframes_) out.push_back(kf);
    return out;
}

std::vector<std::shared_ptr<MapPoint>> Map::points() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<std::shared_ptr<MapPoint>> out;
    out.reserve(points_.size());
    for (const auto& [id, p] : points_) out.push_back(p);
    return out;
}

size_t Map::num_keyframes() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return keyframes_.size();
}

size_t Map::num_keyframes_of(uint32_t map_id) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<size_t>(std::count_if(keyframes_.begin(), keyframes_.end(),
                                             [map_id](const auto& entry) { return entry.second->map_id() == map_id; }));
}

size_t Map::num_points() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return points_.size();
}

size_t Map::points_created() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return next_point_id_;
}

void Map::clear() {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, keyframe] : keyframes_) places_.erase(keyframe.get());
    keyframes_.clear();
    points_.clear();
}

std::shared_ptr<KeyFrame> Map::keyframe(uint64_t id) const {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = keyframes_.find(id);
    return it == keyframes_.end() ? nullptr : it->second;
}

uint32_t Map::new_map_id() {
    std::lock_guard<std::mutex> lock(mutex_);
    return next_map_id_++;
}

uint32_t Map::maps_created() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return next_map_id_;
}

void Map::transform_map(uint32_t moving, uint32_t anchor, const SE3& T_anchor_moving) {
    const SE3 T_moving_anchor = T_anchor_moving.inverse();
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, kf] : keyframes_) {
        if (kf->map_id() != moving) continue;
        kf->set_pose(kf->T_c_w() * T_moving_anchor);
        kf->set_map_id(anchor);
    }
    for (const auto& [id, p] : points_) {
        if (p->map_id() != moving) continue;
        p->set_position(T_anchor_moving * p->position());
        p->set_map_id(anchor);
    }
}

std::vector<std::shared_ptr<KeyFrame>> Map::keyframes_of(uint32_t map_id) const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<std::shared_ptr<KeyFrame>> out;
    for (const auto& [id, kf] : keyframes_)
        if (kf->map_id() == map_id) out.push_back(kf);
    return out;
}

void Map::restore(const std::shared_ptr<KeyFrame>& keyframe) {
    std::lock_guard<std::mutex> lock(mutex_);
    keyframes_[keyframe->id()] = keyframe;
    next_keyframe_id_ = std::max(next_keyframe_id_, keyframe->id() + 1);
}

void Map::restore(const std::shared_ptr<MapPoint>& point) {
    std::lock_guard<std::mutex> lock(mutex_);
    points_[point->id()] = point;
    next_point_id_ = std::max(next_point_id_, point->id() + 1);
}

void Map::restore_map_ids(uint32_t next_map_id) {
    std::lock_guard<std::mutex> lock(mutex_);
    next_map_id_ = std::max(next_map_id_, next_map_id);
}

}  // namespace semnav
