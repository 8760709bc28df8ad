#pragma once
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <vector>

#include "semnav/features/orb_config.hpp"

namespace semnav {

/// ORB features spread over the image: an 8-level pyramid, FAST per grid cell with an
/// initial and a fallback threshold, a quadtree per level to spread corners evenly,
/// orientation by intensity centroid and 256-bit rBRIEF descriptors (OpenCV's routine).
class OrbExtractor {
public:
    explicit OrbExtractor(const OrbConfig& config = {});

    /// Extracts from an 8-bit grayscale image. Keypoints are in level-0 pixel coordinates,
    /// `octave` is the pyramid level and `angle` the orientation in degrees.
    void extract(const cv::Mat& gray, std::vector<cv::KeyPoint>& keypoints,
                 cv::Mat& descriptors) const;

    const OrbConfig& config() const { return config_; }
    const ScalePyramid& pyramid() const { return pyramid_; }
    /// Number of features assigned to each level (geometric in the level's area).
    const std::vector<int>& features_per_level() const { return features_per_level_; }

private:
    void detect_level(const cv::Mat& image, int level, std::vector<cv::KeyPoint>& out) const;
    float orientation(const cv::Mat& image, const cv::Point2f& pt) const;

    OrbConfig config_;
    ScalePyramid pyramid_;
    std::vector<int> features_per_level_;
    std::vector<int> umax_;  ///< half-width of the circular patch per row
    cv::Ptr<cv::ORB> descriptor_;
};

}  // namespace semnav
