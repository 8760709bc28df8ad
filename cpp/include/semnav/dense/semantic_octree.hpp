#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "semnav/core/se3.hpp"
#include "semnav/semantics/label_votes.hpp"

namespace octomap {
class ColorOcTree;
}

namespace semnav {

struct OctreeStats {
    size_t scans = 0, points = 0, occupied_leaves = 0, labelled_voxels = 0, memory_bytes = 0;
    std::vector<double> insert_ms;  ///< per scan (keyframe)
};

/// The dense semantic map: an OctoMap occupancy octree (free space by ray casting from each
/// keyframe's camera) with class votes per occupied voxel; the winning class is the voxel's
/// colour in the written ColorOcTree (.ot, opens in octovis). Memory is OctoMap's pruned tree
/// plus one small vote list per voxel that was ever labelled.
class SemanticOctree {
public:
    SemanticOctree(double resolution, double max_range);
    ~SemanticOctree();
    SemanticOctree(const SemanticOctree&) = delete;
    SemanticOctree& operator=(const SemanticOctree&) = delete;

    /// One keyframe's points (world) seen from `origin_w`; `classes[i]` votes for point i's
    /// voxel (kUnclassified: no vote). Classes may be empty.
    void insert(const Vec3& origin_w, const std::vector<Vec3>& points_w, const std::vector<uint8_t>& classes);
    /// The winning class of the voxel holding `p_w` (kUnclassified if none or free).
    uint8_t label_at(const Vec3& p_w) const;
    bool occupied_at(const Vec3& p_w) const;
    /// Writes a ColorOcTree with `palette[class]` colours (grey when unlabelled), atomically.
    void write(const std::string& path, const std::vector<std::array<uint8_t, 3>>& palette) const;
    OctreeStats stats() const;
    double resolution() const { return resolution_; }

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    double resolution_, max_range_;
    OctreeStats stats_;
};

}  // namespace semnav
