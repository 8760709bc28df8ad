#include "semnav/features/orb_extractor.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "semnav/core/error.hpp"
#include "semnav/features/keypoint_distribution.hpp"

namespace semnav {
namespace {
constexpr int kPatchSize = 31;
constexpr int kHalfPatch = 15;
constexpr int kEdge = 19;       // matches OpenCV ORB's edgeThreshold, so none is dropped later
constexpr int kCellSize = 30;   // FAST grid cell (pixels at the level)
}  // namespace

OrbExtractor::OrbExtractor(const OrbConfig& config) : config_(config), pyramid_(config) {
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

    // Rows of the circular patch for the intensity centroid.
    umax_.resize(kHalfPatch + 1);
    const int vmax = static_cast<int>(std::floor(kHalfPatch * std::sqrt(2.0) / 2 + 1));
    const int vmin = static_cast<int>(std::ceil(kHalfPatch * std::sqrt(2.0) / 2));
    for (int v = 0; v <= vmax; ++v)
        umax_[v] = static_cast<int>(std::round(std::sqrt(double(kHalfPatch * kHalfPatch - v * v))));
    for (int v = kHalfPatch, v0 = 0; v >= vmin; --v) {  // make the patch symmetric
        while (umax_[v0] == umax_[v0 + 1]) ++v0;
        umax_[v] = v0;
        ++v0;
    }
    descriptor_ = cv::ORB::create(config_.num_features, static_cast<float>(config_.scale_factor),
                                  config_.num_levels, kEdge, 0, 2, cv::ORB::HARRIS_SCORE,
                                  kPatchSize, config_.fast_threshold);
}

float OrbExtractor::orientation(const cv::Mat& image, const cv::Point2f& pt) const {
    // Intensity centroid (Rosin): angle of the moment vector (m10, m01) over the patch.
    const uchar* center = &image.at<uchar>(cvRound(pt.y), cvRound(pt.x));
    int m01 = 0, m10 = 0;
    for (int u = -kHalfPatch; u <= kHalfPatch; ++u) m10 += u * center[u];
    const int step = static_cast<int>(image.step1());
    for (int v = 1; v <= kHalfPatch; ++v) {
        int v_sum = 0;
        const int d = umax_[v];
        for (int u = -d; u <= d; ++u) {
            const int plus = center[u + v * step], minus = center[u - v * step];
            v_sum += plus - minus;
            m10 += u * (plus + minus);
        }
        m01 += v * v_sum;
    }
    float angle = cv::fastAtan2(static_cast<float>(m01), static_cast<float>(m10));
    return angle;
}

void OrbExtractor::detect_level(const cv::Mat& image, int level,
                                std::vector<cv::KeyPoint>& out) const {
    const int min_x = kEdge - 3, min_y = kEdge - 3;
    const int max_x = image.cols - kEdge + 3, max_y = image.rows - kEdge + 3;
    if (max_x - min_x < kCellSize / 2 || max_y - min_y < kCellSize / 2) return;
    const int cols = std::max(1, (max_x - min_x) / kCellSize);
    const int rows = std::max(1, (max_y - min_y) / kCellSize);
    const int cell_w = static_cast<int>(std::ceil(double(max_x - min_x) / cols));
    const int cell_h = static_cast<int>(std::ceil(double(max_y - min_y) / rows));

    std::vector<cv::KeyPoint> candidates;
    std::vector<cv::KeyPoint> cell_points;
    for (int r = 0; r < rows; ++r) {
        const int y0 = min_y + r * cell_h;
        if (y0 >= max_y - 3) continue;
        const int y1 = std::min(y0 + cell_h + 6, max_y);  // 3 px FAST radius overlap
        for (int c = 0; c < cols; ++c) {
            const int x0 = min_x + c * cell_w;
            if (x0 >= max_x - 6) continue;
            const int x1 = std::min(x0 + cell_w + 6, max_x);
            const cv::Mat cell = image(cv::Range(y0, y1), cv::Range(x0, x1));
            cell_points.clear();
            cv::FAST(cell, cell_points, config_.fast_threshold, true);
            if (cell_points.empty()) cv::FAST(cell, cell_points, config_.fast_min_threshold, true);
            for (cv::KeyPoint& kp : cell_points) {
                kp.pt.x += x0;
                kp.pt.y += y0;
                // Keep the descriptor patch inside the image.
                if (kp.pt.x < kEdge || kp.pt.y < kEdge || kp.pt.x >= image.cols - kEdge ||
                    kp.pt.y >= image.rows - kEdge)
                    continue;
                candidates.push_back(kp);
            }
        }
    }
    const cv::Rect2f area(min_x, min_y, max_x - min_x, max_y - min_y);
    std::vector<cv::KeyPoint> kept = distribute_quadtree(candidates, area, features_per_level_[level]);
    const double scale = pyramid_.scale[level];
    for (cv::KeyPoint& kp : kept) {
        kp.angle = orientation(image, kp.pt);
        kp.octave = level;
        kp.size = static_cast<float>(kPatchSize * scale);
        kp.pt.x = static_cast<float>(kp.pt.x * scale);
        kp.pt.y = static_cast<float>(kp.pt.y * scale);
        out.push_back(kp);
    }
}

void OrbExtractor::extract(const cv::Mat& gray, std::vector<cv::KeyPoint>& keypoints,
                           cv::Mat& descriptors) const {
    if (gray.empty() || gray.type() != CV_8UC1)
        throw InputError("ORB extractor: expected a non-empty 8-bit single-channel image");
    keypoints.clear();
    cv::Mat level_image = gray;
    for (int level = 0; level < config_.num_levels; ++level) {
        if (level > 0) {
            const double s = pyramid_.scale[level];
            const cv::Size size(cvRound(gray.cols / s), cvRound(gray.rows / s));
            cv::resize(gray, level_image, size, 0, 0, cv::INTER_LINEAR);
        }
        detect_level(level_image, level, keypoints);
    }
    if (keypoints.empty()) {
        descriptors = cv::Mat(0, 32, CV_8U);
        return;
    }
    // OpenCV sorts by level, which our order already is, and blurs before sampling pairs.
    descriptor_->compute(gray, keypoints, descriptors);
}

}  // namespace semnav
