#pragma once
#include <opencv2/core.hpp>
#include <vector>

namespace semnav {

/// FAST corners of one pyramid level over a grid of ~30 px cells (ORB-SLAM's scheme): a cell
/// keeps its corners at the initial threshold, or those at the fallback threshold when it
/// has none, so weakly textured parts of the image still get features.
///
/// One FAST pass over the whole level at the fallback threshold gives both: a corner with
/// non-maximum suppression at threshold t is exactly one found at a lower threshold whose
/// score is >= t (a weaker neighbour never suppresses a stronger corner), so a cell's corners
/// at the initial threshold are its fallback corners with score >= it. Corners come out cell
/// by cell, row-major, as a per-cell detector would give them; unlike one, suppression also
/// works across cell borders. Holds its buffers between calls; one per thread.
class FastGridDetector {
public:
    /// Corners in level pixels, 19 px or more from the border (room for the descriptor).
    void detect(const cv::Mat& level, int threshold, int fallback_threshold, std::vector<cv::KeyPoint>& out);
    /// The area whose corners detect() returns (what the quadtree spreads them over).
    static cv::Rect area(const cv::Size& level);

    /// FAST-9 corners of the whole image with non-maximum suppression, as cv::FAST with
    /// TYPE_9_16 gives them (same corners, responses and order), appended to `out`.
    void fast9(const cv::Mat& image, int threshold, std::vector<cv::KeyPoint>& out);

private:
    std::vector<cv::KeyPoint> corners_;
    std::vector<uchar> response_rows_;
    std::vector<int> cell_of_, strong_, start_;
};

}  // namespace semnav
