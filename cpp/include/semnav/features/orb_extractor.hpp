#pragma once
#include <opencv2/core.hpp>
#include <vector>

#include "semnav/features/fast_grid.hpp"
#include "semnav/features/keypoint_distribution.hpp"
#include "semnav/features/orb_config.hpp"
#include "semnav/features/orb_descriptor.hpp"

namespace semnav {

/// ORB features spread over the image: an 8-level pyramid, FAST per grid cell with an
/// initial and a fallback threshold, a quadtree per level to spread corners evenly,
/// orientation by intensity centroid and 256-bit rBRIEF descriptors (OpenCV's tests).
///
/// Keeps its buffers between frames (a running tracker allocates nothing per frame), so one
/// extractor serves one thread at a time.
class OrbExtractor {
public:
    explicit OrbExtractor(const OrbConfig& config = {});

    /// Extracts from an 8-bit grayscale image. Keypoints are in level-0 pixel coordinates,
    /// `octave` is the pyramid level, `angle` the orientation in degrees, `response` the
    /// FAST score; they come level by level, descriptors in the same order.
    void extract(const cv::Mat& gray, std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors);

    const OrbConfig& config() const { return config_; }
    const ScalePyramid& pyramid() const { return pyramid_; }
    /// Number of features assigned to each level (geometric in the level's area).
    const std::vector<int>& features_per_level() const { return features_per_level_; }

private:
    OrbConfig config_;
    ScalePyramid pyramid_;
    std::vector<int> features_per_level_;
    const OrbPattern& pattern_;

    // Per-frame buffers, reused.
    std::vector<cv::Mat> levels_, blurred_;
    FastGridDetector fast_;
    QuadtreeDistributor distributor_;
    std::vector<cv::KeyPoint> candidates_, kept_;
    std::vector<std::vector<cv::Point>> level_pixels_;
    std::vector<std::vector<float>> level_angles_;
    std::vector<bool> level_used_;
};

}  // namespace semnav
