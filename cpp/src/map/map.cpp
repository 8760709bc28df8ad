#include "semnav/map/map.hpp"

namespace semnav {

std::shared_ptr<KeyFrame> Map::create_keyframe(uint64_t frame_id, double timestamp, const SE3& T_c_w,
                                               std::shared_ptr<const FrameFeatures> features) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto kf = std::make_shared<KeyFrame>(next_keyframe_id_++, frame_id, timestamp, T_c_w, std::move(features));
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

size_t Map::num_points() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return points_.size();
}

void Map::clear() {
    std::lock_guard<std::mutex> lock(mutex_);
    keyframes_.clear();
    points_.clear();
}

}  // namespace semnav
