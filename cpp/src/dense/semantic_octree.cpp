#include "semnav/dense/semantic_octree.hpp"

#include <chrono>
#include <cstdio>
#include <octomap/ColorOcTree.h>
#include <unordered_map>

#include "semnav/core/error.hpp"

namespace semnav {

struct SemanticOctree::Impl {
    explicit Impl(double resolution) : tree(resolution) {}
    octomap::ColorOcTree tree;
    std::unordered_map<octomap::OcTreeKey, LabelVotes, octomap::OcTreeKey::KeyHash> votes;
};

SemanticOctree::SemanticOctree(double resolution, double max_range)
    : impl_(std::make_unique<Impl>(resolution)), resolution_(resolution), max_range_(max_range) {
    if (!(resolution >= 0.01 && resolution <= 1.0)) throw InputError("dense.voxel must be in [0.01, 1] m");
    if (!(max_range > 0)) throw InputError("dense.max_range must be positive");
}

SemanticOctree::~SemanticOctree() = default;

void SemanticOctree::insert(const Vec3& origin_w, const std::vector<Vec3>& points_w,
                            const std::vector<uint8_t>& classes) {
    const auto start = std::chrono::steady_clock::now();
    octomap::Pointcloud cloud;
    cloud.reserve(points_w.size());
    for (const Vec3& p : points_w)
        if (p.allFinite()) cloud.push_back(float(p.x()), float(p.y()), float(p.z()));
    const octomap::point3d origin(float(origin_w.x()), float(origin_w.y()), float(origin_w.z()));
    impl_->tree.insertPointCloud(cloud, origin, max_range_, /*lazy_eval=*/true, /*discretize=*/true);
    impl_->tree.updateInnerOccupancy();
    for (size_t i = 0; i < points_w.size() && i < classes.size(); ++i) {
        if (classes[i] == kUnclassified || !points_w[i].allFinite()) continue;
        if ((points_w[i] - origin_w).norm() > max_range_) continue;
        octomap::OcTreeKey key;
        if (!impl_->tree.coordToKeyChecked(points_w[i].x(), points_w[i].y(), points_w[i].z(), key)) continue;
        impl_->votes[key].add(classes[i], 1.0f);
    }
    ++stats_.scans;
    stats_.points += points_w.size();
    stats_.insert_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
}

uint8_t SemanticOctree::label_at(const Vec3& p) const {
    if (!occupied_at(p)) return kUnclassified;
    const octomap::OcTreeKey key = impl_->tree.coordToKey(p.x(), p.y(), p.z());
    const auto it = impl_->votes.find(key);
    LabelFusionConfig majority;
    majority.min_votes = 1;
    return it == impl_->votes.end() ? kUnclassified : it->second.label(majority);
}

bool SemanticOctree::occupied_at(const Vec3& p) const {
    const octomap::ColorOcTreeNode* node = impl_->tree.search(p.x(), p.y(), p.z());
    return node && impl_->tree.isNodeOccupied(node);
}

void SemanticOctree::write(const std::string& path, const std::vector<std::array<uint8_t, 3>>& palette) const {
    octomap::ColorOcTree& tree = impl_->tree;
    LabelFusionConfig majority;
    majority.min_votes = 1;
    for (auto it = tree.begin_leafs(); it != tree.end_leafs(); ++it) {
        if (!tree.isNodeOccupied(*it)) continue;
        const auto v = impl_->votes.find(it.getKey());
        const uint8_t cls = v == impl_->votes.end() ? kUnclassified : v->second.label(majority);
        const std::array<uint8_t, 3> rgb = cls < palette.size() ? palette[cls] : std::array<uint8_t, 3>{128, 128, 128};
        it->setColor(rgb[0], rgb[1], rgb[2]);
    }
    const std::string tmp = path + ".tmp";
    if (!tree.write(tmp)) throw std::runtime_error(path + ": cannot write the octree");
    if (std::rename(tmp.c_str(), path.c_str()) != 0) throw std::runtime_error(path + ": cannot move the octree into place");
}

OctreeStats SemanticOctree::stats() const {
    OctreeStats s = stats_;
    octomap::ColorOcTree& tree = impl_->tree;
    for (auto it = tree.begin_leafs(); it != tree.end_leafs(); ++it)
        if (tree.isNodeOccupied(*it)) ++s.occupied_leaves;
    s.labelled_voxels = impl_->votes.size();
    s.memory_bytes = tree.memoryUsage() + impl_->votes.size() * (sizeof(octomap::OcTreeKey) + sizeof(LabelVotes) + 16);
    return s;
}

}  // namespace semnav
