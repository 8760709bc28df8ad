#include "semnav/mapping/label_fusion.hpp"

#include <cmath>

#include "semnav/map/frame_features.hpp"
#include "semnav/map/map_point.hpp"

namespace semnav {

LabelFusionResult fuse_labels(KeyFrame& keyframe, const cv::Mat& labels, const cv::Mat& confidence,
                              const LabelFusionConfig& config) {
    LabelFusionResult result;
    if (!keyframe.label_votes().empty()) return result;  // labelled already
    const FrameFeatures& features = keyframe.features();
    std::vector<LabelVote> votes(features.size());
    for (size_t i = 0; i < features.size(); ++i) {
        const cv::Point2f& pixel = features.raw_pixels[i];
        const int u = static_cast<int>(std::lround(pixel.x)), v = static_cast<int>(std::lround(pixel.y));
        if (u < 0 || v < 0 || u >= labels.cols || v >= labels.rows) continue;
        const uint8_t label = labels.at<uint8_t>(v, u);
        const float sure = confidence.empty() ? 1.0f : confidence.at<float>(v, u);
        if (label == kUnclassified || !(sure >= config.min_confidence)) continue;
        votes[i] = {label, config.confidence_weighted ? sure : 1.0f};
    }
    keyframe.set_label_votes(votes);
    for (size_t i = 0; i < features.size(); ++i) {
        const std::shared_ptr<MapPoint>& point = keyframe.point(i);
        if (!point || point->is_bad()) continue;
        const auto observation = point->observations().find(&keyframe);
        // The vote is the one add/erase_observation will account for: the observed keypoint's.
        if (observation == point->observations().end() || observation->second != i) continue;
        ++result.points;
        if (votes[i].label == kUnclassified) continue;
        point->labels().add(votes[i].label, votes[i].weight);
        ++result.votes;
    }
    return result;
}

}  // namespace semnav
