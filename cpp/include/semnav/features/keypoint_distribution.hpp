#pragma once
#include <opencv2/core.hpp>
#include <vector>

namespace semnav {

/// Keeps at most `target` keypoints spread evenly over `area`: a quadtree is split until it
/// has `target` non-empty cells (ORB-SLAM's scheme), then the strongest corner of every cell
/// survives. Returns the kept keypoints, strongest first within equal cell depth.
std::vector<cv::KeyPoint> distribute_quadtree(const std::vector<cv::KeyPoint>& keypoints,
                                              const cv::Rect2f& area, int target);

}  // namespace semnav
