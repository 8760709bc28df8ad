#include "semnav/features/orb_extractor.hpp"

#include <algorithm>
#include <cmath>

#include "semnav/core/error.hpp"
#include "semnav/features/descriptor.hpp"
#include "semnav/features/image_pyramid.hpp"
#include "semnav/features/keypoint_distribution.hpp"

namespace semnav {
namespace {
constexpr int kPatchSize = 31;
}  // namespace

OrbExtractor::OrbExtractor(const OrbConfig& config)
    : config_(config), pyramid_(config), pattern_(OrbPattern::opencv()) {
    config_.validate();
    // Features per level proportional to the level's area: n_l = N (1-f) / (1-f^L) f^l.
    const double f = 1.0 / config_.scale_factor;
    double per_level = config_.num_features * (1 - f) / (1 - std::pow(f, config_.num_levels));
    int assigned = 0;
    for (int level = 0; level < config_.num_levels - 1; ++level) {
        features_per_level_.push_back(static_cast<int>(std::round(per_level)));
        assigned += features_per_level_.back();
        per_level *= f;
    }
    features_per_level_.push_back(std::max(config_.num_features - assigned, 0));
    level_pixels_.resize(config_.num_levels);
    level_angles_.resize(config_.num_levels);
    level_used_.resize(config_.num_levels);
}

void OrbExtractor::extract(const cv::Mat& gray, std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors) {
    if (gray.empty() || gray.type() != CV_8UC1)
        throw InputError("ORB extractor: expected a non-empty 8-bit single-channel image");
    keypoints.clear();
    build_pyramid(gray, pyramid_, levels_);
    for (int level = 0; level < config_.num_levels; ++level) {
        const cv::Mat& image = levels_[level];
        fast_.detect(image, config_.fast_threshold, config_.fast_min_threshold, candidates_);
        distributor_.distribute(candidates_, cv::Rect2f(FastGridDetector::area(image.size())),
                                features_per_level_[level], kept_);
        std::vector<cv::Point>& pixels = level_pixels_[level];
        std::vector<float>& angles = level_angles_[level];
        pixels.clear();
        angles.clear();
        const double scale = pyramid_.scale[level];
        for (cv::KeyPoint kp : kept_) {
            const cv::Point pixel(cvRound(kp.pt.x), cvRound(kp.pt.y));
            kp.angle = intensity_centroid_angle(image, pixel.x, pixel.y);
            kp.octave = level;
            kp.size = static_cast<float>(kPatchSize * scale);
            kp.pt.x = static_cast<float>(kp.pt.x * scale);
            kp.pt.y = static_cast<float>(kp.pt.y * scale);
            keypoints.push_back(kp);
            pixels.push_back(pixel);
            angles.push_back(kp.angle);
        }
        level_used_[level] = !pixels.empty();
    }
    if (keypoints.empty()) {
        descriptors = cv::Mat(0, kDescriptorBytes, CV_8U);
        return;
    }
    descriptors.create(static_cast<int>(keypoints.size()), kDescriptorBytes, CV_8U);
    blur_levels(levels_, level_used_, blurred_);
    int row = 0;
    for (int level = 0; level < config_.num_levels; ++level) {
        compute_orb_descriptors(blurred_[level], level_pixels_[level], level_angles_[level], pattern_, descriptors, row);
        row += static_cast<int>(level_pixels_[level].size());
    }
}

}  // namespace semnav
