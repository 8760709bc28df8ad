#include "semnav/map/frame.hpp"

#include "semnav/map/keyframe.hpp"
#include "semnav/map/map_point.hpp"

namespace semnav {

Frame::Frame(uint64_t id_, double timestamp_, std::shared_ptr<const FrameFeatures> features_)
    : id(id_), timestamp(timestamp_), features(std::move(features_)) {
    points.resize(features->size());
    outlier.assign(features->size(), false);
}

bool Frame::unproject(size_t i, const PinholeCamera& camera, Vec3& p_w) const {
    const float z = features->depth[i];
    if (z <= 0) return false;
    const cv::Point2f& pt = features->keypoints[i].pt;
    p_w = T_c_w.inverse() * camera.unproject(pt.x, pt.y, z);
    return true;
}

int Frame::num_matches() const {
    int n = 0;
    for (size_t i = 0; i < points.size(); ++i)
        if (points[i] && !outlier[i]) ++n;
    return n;
}

void Frame::refresh_points() {
    for (size_t i = 0; i < points.size(); ++i) {
        if (!points[i] || !points[i]->is_bad()) continue;
        std::shared_ptr<MapPoint> replacement = points[i]->replaced_by();
        while (replacement && replacement->is_bad()) replacement = replacement->replaced_by();
        points[i] = replacement;
    }
}

void Frame::clear_matches() {
    std::fill(points.begin(), points.end(), nullptr);
    outlier.assign(points.size(), false);
}

void Frame::compute_bow(const Vocabulary& vocabulary) {
    if (!bow.empty() || vocabulary.empty()) return;
    vocabulary.transform(features->descriptors, bow, &feature_vector, kBowLevelsUp);
}

}  // namespace semnav
