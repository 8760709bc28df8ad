#include "semnav/map/keyframe.hpp"

#include <algorithm>

#include "semnav/map/map_point.hpp"

namespace semnav {

bool KeyFrameIdLess::operator()(const KeyFrame* a, const KeyFrame* b) const { return a->id() < b->id(); }

KeyFrame::KeyFrame(uint64_t id, uint64_t frame_id, double timestamp, const SE3& T_c_w,
                   std::shared_ptr<const FrameFeatures> features, uint32_t map_id)
    : id_(id), frame_id_(frame_id), timestamp_(timestamp), T_c_w_(T_c_w), center_(T_c_w.inverse().translation()),
      features_(std::move(features)), map_id_(map_id) {
    points_.resize(features_->size());
}

int KeyFrame::tracked_points(int min_observations) const {
    int count = 0;
    for (const auto& p : points_)
        if (p && !p->is_bad() && p->observation_weight() >= min_observations) ++count;
    return count;
}

void KeyFrame::update_connections() {
    std::map<KeyFrame*, int, KeyFrameIdLess> counts;
    for (const auto& p : points_) {
        if (!p || p->is_bad()) continue;
        for (const auto& [kf, index] : p->observations())
            if (kf != this && !kf->is_bad()) ++counts[kf];
    }
    // Keep edges above the threshold; with none, keep the strongest so the graph stays connected.
    // The spanning-tree parent is the strongest older neighbour, so the tree can never cycle.
    KeyFrame* best = nullptr;
    KeyFrame* best_older = nullptr;
    int best_weight = 0, best_older_weight = 0;
    for (const auto& [kf, weight] : counts) {
        if (weight > best_weight) {
            best_weight = weight;
            best = kf;
        }
        if (kf->id() < id_ && weight > best_older_weight) {
            best_older_weight = weight;
            best_older = kf;
        }
    }
    for (auto& [kf, weight] : connections_)
        if (!counts.count(kf)) kf->erase_connection(this);
    connections_.clear();
    for (const auto& [kf, weight] : counts) {
        if (weight < kMinCovisibility && kf != best) {
            kf->erase_connection(this);
            continue;
        }
        connections_[kf] = weight;
        kf->connections_[this] = weight;  // symmetric
    }
    if (!parent_ && best_older) set_parent(best_older->shared_from_this());
}

std::vector<KeyFrame*> KeyFrame::best_covisible(size_t n) const {
    std::vector<std::pair<int, KeyFrame*>> sorted;
    for (const auto& [kf, weight] : connections_)
        if (!kf->is_bad()) sorted.emplace_back(weight, kf);
    std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) {
        return a.first != b.first ? a.first > b.first : a.second->id() < b.second->id();
    });
    std::vector<KeyFrame*> out;
    for (size_t i = 0; i < sorted.size() && i < n; ++i) out.push_back(sorted[i].second);
    return out;
}

void KeyFrame::set_parent(std::shared_ptr<KeyFrame> parent) {
    if (parent_) parent_->children_.erase(this);
    parent_ = std::move(parent);
    if (parent_) parent_->children_.insert(this);
}

void KeyFrame::set_bad() {
    if (parent_) T_c_parent_ = T_c_w_ * parent_->T_w_c();
    bad_.store(true, std::memory_order_release);
}

SE3 KeyFrame::resolved_T_w_c() const {
    if (!is_bad() || !parent_) return T_w_c();
    return parent_->resolved_T_w_c() * T_c_parent_.inverse();
}

uint32_t KeyFrame::resolved_map_id() const {
    if (!is_bad() || !parent_) return map_id_;
    return parent_->resolved_map_id();
}

}  // namespace semnav
