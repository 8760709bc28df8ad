#pragma once
#include <cstddef>
#include <opencv2/core.hpp>

#include "semnav/map/keyframe.hpp"
#include "semnav/semantics/label_votes.hpp"

namespace semnav {

struct LabelFusionResult {
    size_t votes = 0;   ///< votes cast (one per observed map point with a usable label)
    size_t points = 0;  ///< map points the keyframe observes
};

/// Casts one keyframe's segmentation into label votes: each keypoint votes for the class at
/// its captured pixel, unless that pixel is kUnclassified (outside the segmented crop, or a
/// class not believed here) or less confident than `config.min_confidence`. The votes are
/// kept in the keyframe, and every map point observing a keypoint holds its vote, now and
/// whenever an observation is added or removed later (see MapPoint::add_observation). A
/// keyframe is labelled once; later calls change nothing. `labels` CV_8UC1 and `confidence` CV_32FC1 (or empty: all
/// 1) have the keyframe's image size. The caller holds the map's exclusive update lock.
LabelFusionResult fuse_labels(KeyFrame& keyframe, const cv::Mat& labels, const cv::Mat& confidence,
                              const LabelFusionConfig& config);

}  // namespace semnav
