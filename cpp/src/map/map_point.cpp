#include "semnav/map/map_point.hpp"

#include <algorithm>
#include <cstring>
#include <vector>

#include "semnav/features/descriptor.hpp"
#include "semnav/map/keyframe.hpp"

namespace semnav {

MapPoint::MapPoint(uint64_t id, const Vec3& p_w, KeyFrame* reference, size_t keypoint_index,
                   const ScalePyramid& pyramid)
    : id_(id), map_id_(reference->map_id()), p_w_(p_w), reference_(reference), first_keyframe_id_(reference->id()) {
    descriptor_ = reference->features().descriptors.row(static_cast<int>(keypoint_index)).clone();
    add_observation(reference, keypoint_index);
    update_normal_and_depth(pyramid);
}

namespace {
int weight_of(const KeyFrame* keyframe, size_t index) { return keyframe->features().u_right[index] >= 0 ? 2 : 1; }
}  // namespace

void MapPoint::add_observation(KeyFrame* keyframe, size_t index) {
    auto [it, inserted] = observations_.emplace(keyframe, index);
    if (!inserted) {
        observation_weight_ -= weight_of(keyframe, it->second);
        const LabelVote old = keyframe->label_vote(it->second);
        labels_.remove(old.label, old.weight);
        it->second = index;
    }
    observation_weight_ += weight_of(keyframe, index);
    const LabelVote vote = keyframe->label_vote(index);
    labels_.add(vote.label, vote.weight);
}

void MapPoint::erase_observation(KeyFrame* keyframe) {
    const auto it = observations_.find(keyframe);
    if (it == observations_.end()) return;
    observation_weight_ -= weight_of(keyframe, it->second);
    const LabelVote vote = keyframe->label_vote(it->second);
    labels_.remove(vote.label, vote.weight);
    observations_.erase(it);
    if (reference_ == keyframe && !observations_.empty()) reference_ = observations_.begin()->first;
}

void MapPoint::update_descriptor() {
    std::vector<const uint8_t*> descriptors;
    for (const auto& [kf, index] : observations_) descriptors.push_back(kf->features().descriptor(index));
    if (descriptors.size() < 2) return;
    const size_t n = descriptors.size();
    int best_median = 257;
    size_t best = 0;
    std::vector<int> distances(n);
    for (size_t i = 0; i < n; ++i) {
        for (size_t j = 0; j < n; ++j) distances[j] = hamming_distance(descriptors[i], descriptors[j]);
        std::nth_element(distances.begin(), distances.begin() + (n - 1) / 2, distances.end());
        const int median = distances[(n - 1) / 2];
        if (median < best_median) {
            best_median = median;
            best = i;
        }
    }
    std::memcpy(descriptor_.data, descriptors[best], kDescriptorBytes);
}

void MapPoint::update_normal_and_depth(const ScalePyramid& pyramid) {
    if (observations_.empty()) return;
    if (!observations_.count(reference_)) reference_ = observations_.begin()->first;
    Vec3 normal = Vec3::Zero();
    for (const auto& [kf, index] : observations_) normal += (p_w_ - kf->camera_center()).normalized();
    normal_ = normal.normalized();
    const Vec3 ray = p_w_ - reference_->camera_center();
    const auto it = observations_.find(reference_);
    const int level = it == observations_.end() ? 0 : reference_->features().keypoints[it->second].octave;
    max_distance_ = ray.norm() * pyramid.scale[level];
    min_distance_ = max_distance_ / pyramid.scale.back();
}

}  // namespace semnav
