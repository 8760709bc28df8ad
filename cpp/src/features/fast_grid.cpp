#include "semnav/features/fast_grid.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/features2d.hpp>

namespace semnav {
namespace {
constexpr int kEdge = 19;      // OpenCV ORB's edge threshold: the descriptor's room
constexpr int kFastRadius = 3;
constexpr int kCellSize = 30;  // grid cell (pixels at the level)
}  // namespace

cv::Rect FastGridDetector::area(const cv::Size& level) {
    const int margin = kEdge - kFastRadius;
    return cv::Rect(margin, margin, std::max(0, level.width - 2 * margin), std::max(0, level.height - 2 * margin));
}

void FastGridDetector::detect(const cv::Mat& level, int threshold, int fallback_threshold,
                              std::vector<cv::KeyPoint>& out) {
    out.clear();
    const cv::Rect roi = area(level.size());
    if (roi.width < kCellSize / 2 || roi.height < kCellSize / 2) return;
    const int cols = std::max(1, roi.width / kCellSize), rows = std::max(1, roi.height / kCellSize);
    const int cell_w = static_cast<int>(std::ceil(double(roi.width) / cols));
    const int cell_h = static_cast<int>(std::ceil(double(roi.height) / rows));

    // FAST reads 3 px around a corner, so inside the ROI corners lie >= 3 px from its sides:
    // in level pixels [19, size - 19), as the per-cell detector's cells, which overlap by 6 px.
    corners_.clear();
    cv::FAST(level(roi), corners_, fallback_threshold, true);

    const int cells = cols * rows;
    cell_of_.resize(corners_.size());
    strong_.assign(cells, 0);
    start_.assign(cells + 1, 0);
    for (size_t i = 0; i < corners_.size(); ++i) {
        const cv::Point2f& p = corners_[i].pt;
        const int c = std::min(cols - 1, (static_cast<int>(p.x) - kFastRadius) / cell_w);
        const int r = std::min(rows - 1, (static_cast<int>(p.y) - kFastRadius) / cell_h);
        cell_of_[i] = r * cols + c;
        if (corners_[i].response >= threshold) ++strong_[cell_of_[i]];
    }
    // Counting sort by cell keeps FAST's row-major order inside each cell.
    for (size_t i = 0; i < corners_.size(); ++i) {
        const int cell = cell_of_[i];
        if (strong_[cell] == 0 || corners_[i].response >= threshold) ++start_[cell + 1];
    }
    for (int cell = 0; cell < cells; ++cell) start_[cell + 1] += start_[cell];
    out.resize(start_[cells]);
    for (size_t i = 0; i < corners_.size(); ++i) {
        const int cell = cell_of_[i];
        if (strong_[cell] != 0 && corners_[i].response < threshold) continue;
        cv::KeyPoint& kp = out[start_[cell]++];
        kp = corners_[i];
        kp.pt.x += roi.x;
        kp.pt.y += roi.y;
    }
}

}  // namespace semnav
