#include "semnav/features/keypoint_distribution.hpp"

#include <algorithm>
#include <cmath>

namespace semnav {
namespace {

struct Node {
    cv::Rect2f box;
    std::vector<int> members;
};

void split(const Node& node, const std::vector<cv::KeyPoint>& keypoints, std::vector<Node>& out) {
    const float hw = node.box.width / 2, hh = node.box.height / 2;
    Node children[4];
    for (int i = 0; i < 4; ++i)
        children[i].box = cv::Rect2f(node.box.x + (i % 2) * hw, node.box.y + (i / 2) * hh, hw, hh);
    const float mx = node.box.x + hw, my = node.box.y + hh;
    for (int index : node.members) {
        const cv::Point2f& p = keypoints[index].pt;
        children[(p.x >= mx ? 1 : 0) + (p.y >= my ? 2 : 0)].members.push_back(index);
    }
    for (Node& child : children)
        if (!child.members.empty()) out.push_back(std::move(child));
}

}  // namespace

std::vector<cv::KeyPoint> distribute_quadtree(const std::vector<cv::KeyPoint>& keypoints,
                                              const cv::Rect2f& area, int target) {
    if (target <= 0 || keypoints.empty()) return {};
    // Start with roughly square root cells across the width.
    const int roots = std::max(1, static_cast<int>(std::round(area.width / area.height)));
    std::vector<Node> nodes;
    const float root_w = area.width / roots;
    for (int r = 0; r < roots; ++r) nodes.push_back({cv::Rect2f(area.x + r * root_w, area.y, root_w, area.height), {}});
    for (int i = 0; i < static_cast<int>(keypoints.size()); ++i) {
        const int r = std::clamp(static_cast<int>((keypoints[i].pt.x - area.x) / root_w), 0, roots - 1);
        nodes[r].members.push_back(i);
    }
    nodes.erase(std::remove_if(nodes.begin(), nodes.end(), [](const Node& n) { return n.members.empty(); }),
                nodes.end());

    // Breadth-first splitting keeps the cells of one round the same size, so the survivors
    // are spread evenly; the last round splits the most populated cells first.
    while (static_cast<int>(nodes.size()) < target) {
        std::vector<Node*> splittable;
        for (Node& n : nodes)
            if (n.members.size() > 1 && n.box.width > 1.0f) splittable.push_back(&n);
        if (splittable.empty()) break;
        std::sort(splittable.begin(), splittable.end(),
                  [](const Node* a, const Node* b) { return a->members.size() > b->members.size(); });
        std::vector<Node> next;
        std::vector<bool> was_split(nodes.size(), false);
        int count = static_cast<int>(nodes.size());
        for (Node* n : splittable) {
            if (count >= target) break;
            const size_t before = next.size();
            split(*n, keypoints, next);
            count += static_cast<int>(next.size() - before) - 1;
            was_split[n - nodes.data()] = true;
        }
        for (size_t i = 0; i < nodes.size(); ++i)
            if (!was_split[i]) next.push_back(std::move(nodes[i]));
        nodes = std::move(next);
    }

    std::vector<cv::KeyPoint> kept;
    kept.reserve(nodes.size());
    for (const Node& n : nodes) {
        int best = n.members.front();
        for (int index : n.members)
            if (keypoints[index].response > keypoints[best].response) best = index;
        kept.push_back(keypoints[best]);
    }
    if (static_cast<int>(kept.size()) > target) {
        std::nth_element(kept.begin(), kept.begin() + target, kept.end(),
                         [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
        kept.resize(target);
    }
    return kept;
}

}  // namespace semnav
