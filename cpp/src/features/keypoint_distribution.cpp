#include "semnav/features/keypoint_distribution.hpp"

#include <algorithm>
#include <cmath>

namespace semnav {

void QuadtreeDistributor::split(const Node& node, const std::vector<cv::KeyPoint>& keypoints) {
    // Four children in place: partition the node's range by y, then each half by x.
    const float hw = node.box.width / 2, hh = node.box.height / 2;
    const float mx = node.box.x + hw, my = node.box.y + hh;
    int* first = indices_.data() + node.begin;
    int* last = indices_.data() + node.end;
    int* bottom = std::partition(first, last, [&](int i) { return keypoints[i].pt.y < my; });
    int* top_right = std::partition(first, bottom, [&](int i) { return keypoints[i].pt.x < mx; });
    int* bottom_right = std::partition(bottom, last, [&](int i) { return keypoints[i].pt.x < mx; });
    const int* bounds[5] = {first, top_right, bottom, bottom_right, last};
    for (int child = 0; child < 4; ++child) {
        if (bounds[child] == bounds[child + 1]) continue;
        next_.push_back({cv::Rect2f(node.box.x + (child % 2) * hw, node.box.y + (child / 2) * hh, hw, hh),
                         static_cast<int>(bounds[child] - indices_.data()),
                         static_cast<int>(bounds[child + 1] - indices_.data())});
    }
}

void QuadtreeDistributor::distribute(const std::vector<cv::KeyPoint>& keypoints, const cv::Rect2f& area,
                                     int target, std::vector<cv::KeyPoint>& kept) {
    kept.clear();
    if (target <= 0 || keypoints.empty()) return;
    // Start with roughly square root cells across the width; each root's keypoints in order.
    const int roots = std::max(1, static_cast<int>(std::round(area.width / area.height)));
    const float root_w = area.width / roots;
    auto root_of = [&](const cv::KeyPoint& kp) {
        return std::clamp(static_cast<int>((kp.pt.x - area.x) / root_w), 0, roots - 1);
    };
    indices_.resize(keypoints.size());
    std::vector<int>& counts = splittable_;  // borrowed for the counting sort
    counts.assign(roots + 1, 0);
    for (const cv::KeyPoint& kp : keypoints) ++counts[root_of(kp) + 1];
    for (int r = 0; r < roots; ++r) counts[r + 1] += counts[r];
    nodes_.clear();
    for (int r = 0; r < roots; ++r)
        if (counts[r + 1] > counts[r])
            nodes_.push_back({cv::Rect2f(area.x + r * root_w, area.y, root_w, area.height), counts[r], counts[r + 1]});
    for (int i = 0; i < static_cast<int>(keypoints.size()); ++i) indices_[counts[root_of(keypoints[i])]++] = i;

    // Breadth-first splitting keeps the cells of one round the same size, so the survivors
    // are spread evenly; the last round splits the most populated cells first.
    while (static_cast<int>(nodes_.size()) < target) {
        splittable_.clear();
        for (int n = 0; n < static_cast<int>(nodes_.size()); ++n)
            if (nodes_[n].size() > 1 && nodes_[n].box.width > 1.0f) splittable_.push_back(n);
        if (splittable_.empty()) break;
        std::sort(splittable_.begin(), splittable_.end(),
                  [&](int a, int b) { return nodes_[a].size() > nodes_[b].size(); });
        next_.clear();
        was_split_.assign(nodes_.size(), 0);
        int count = static_cast<int>(nodes_.size());
        for (int n : splittable_) {
            if (count >= target) break;
            const size_t before = next_.size();
            split(nodes_[n], keypoints);
            count += static_cast<int>(next_.size() - before) - 1;
            was_split_[n] = 1;
        }
        for (size_t n = 0; n < nodes_.size(); ++n)
            if (!was_split_[n]) next_.push_back(nodes_[n]);
        std::swap(nodes_, next_);
    }

    kept.reserve(nodes_.size());
    for (const Node& n : nodes_) {
        // Strongest, and of equals the first in input order (partitioning reorders a range).
        int best = indices_[n.begin];
        for (int k = n.begin + 1; k < n.end; ++k) {
            const int i = indices_[k];
            const float r = keypoints[i].response, rb = keypoints[best].response;
            if (r > rb || (r == rb && i < best)) best = i;
        }
        kept.push_back(keypoints[best]);
    }
    if (static_cast<int>(kept.size()) > target) {
        std::nth_element(kept.begin(), kept.begin() + target, kept.end(),
                         [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
        kept.resize(target);
    }
}

std::vector<cv::KeyPoint> distribute_quadtree(const std::vector<cv::KeyPoint>& keypoints,
                                              const cv::Rect2f& area, int target) {
    QuadtreeDistributor distributor;
    std::vector<cv::KeyPoint> kept;
    distributor.distribute(keypoints, area, target, kept);
    return kept;
}

}  // namespace semnav
