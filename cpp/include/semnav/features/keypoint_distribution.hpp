#pragma once
#include <opencv2/core.hpp>
#include <vector>

namespace semnav {

/// Keeps at most `target` keypoints spread evenly over `area`: a quadtree is split until it
/// has `target` non-empty cells (ORB-SLAM's scheme), then the strongest corner of every cell
/// survives (the first of equals in input order). Holds its buffers between calls, so a
/// running extractor allocates nothing; one per thread.
class QuadtreeDistributor {
public:
    void distribute(const std::vector<cv::KeyPoint>& keypoints, const cv::Rect2f& area, int target,
                    std::vector<cv::KeyPoint>& kept);

private:
    struct Node {
        cv::Rect2f box;
        int begin, end;  ///< the node's keypoints: indices_[begin, end)
        int size() const { return end - begin; }
    };
    void split(const Node& node, const std::vector<cv::KeyPoint>& keypoints);

    std::vector<int> indices_;
    std::vector<Node> nodes_, next_;
    std::vector<int> splittable_;
    std::vector<char> was_split_;
};

/// One-off form of QuadtreeDistributor::distribute.
std::vector<cv::KeyPoint> distribute_quadtree(const std::vector<cv::KeyPoint>& keypoints,
                                              const cv::Rect2f& area, int target);

}  // namespace semnav
