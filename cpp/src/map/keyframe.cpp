#include "semnav/map/keyframe.hpp"

#include <algorithm>

#include "semnav/map/map_point.hpp"

namespace semnav {

bool KeyFrameIdLess::operator()(const KeyFrame* a, const KeyFrame* b) const { return a->id() < b->id(); }

KeyFrame::KeyFrame(uint64_t id, uint64_t frame_id, double timestamp, const SE3& T_c_w,
                   std::shared_ptr<const FrameFeatures> features)
    : id_(id), frame_id_(frame_id), timestamp_(timestamp), T_c_w_(T_c_w), features_(std::move(features)) {
    points_.resize(features_->size());
}

int KeyFrame::tracked_points(size_t min_observations) const {
    int count = 0;
    for (const auto& p : points_)
        if (p && p->num_observations() >= min_observations) ++count;
    return count;
}

void KeyFrame::update_connections() {
    std::map<KeyFrame*, int, KeyFrameIdLess> counts;
    for (const auto& p : points_) {
        if (!p) continue;
        for (const auto& [kf, index] : p->observations())
            if (kf != this) ++counts[kf];
    }
    connections_ = std::move(counts);
    // Keep the graph symmetric: every neighbour learns its weight to this keyframe.
    for (auto& [kf, weight] : connections_) kf->connections_[this] = weight;
}

std::vector<KeyFrame*> KeyFrame::best_covisible(size_t n) const {
    std::vector<std::pair<int, KeyFrame*>> sorted;
    for (const auto& [kf, weight] : connections_) sorted.emplace_back(weight, kf);
    std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) {
        return a.first != b.first ? a.first > b.first : a.second->id() < b.second->id();
    });
    std::vector<KeyFrame*> out;
    for (size_t i = 0; i < sorted.size() && i < n; ++i) out.push_back(sorted[i].second);
    return out;
}

}  // namespace semnav
