#pragma once
#include <cstdint>
#include <memory>
#include <vector>

#include "semnav/camera/depth_surface.hpp"
#include "semnav/features/vocabulary.hpp"
#include "semnav/map/frame_features.hpp"

namespace semnav {

class MapPoint;
class KeyFrame;

/// The frame being tracked: shared features plus the matches and pose tracking finds.
struct Frame {
    uint64_t id = 0;
    double timestamp = 0;
    std::shared_ptr<const FrameFeatures> features;
    std::vector<std::shared_ptr<MapPoint>> points;  ///< matched landmark per keypoint or null
    std::vector<bool> outlier;
    SE3 T_c_w = SE3::Identity();
    std::shared_ptr<KeyFrame> reference_keyframe;
    /// Bag of words, computed only when needed (relocalisation, keyframes): see compute_bow.
    BowVector bow;
    FeatureVector feature_vector;
    /// The depth image (metres, a copy; empty when tracking by depth is off) and, built from
    /// it only when features fail, its points and normals for tracking by depth.
    cv::Mat depth;
    std::shared_ptr<const DepthSurface> surface;

    Frame() = default;
    Frame(uint64_t id, double timestamp, std::shared_ptr<const FrameFeatures> features);

    size_t size() const { return features->size(); }
    /// World position of keypoint `i` from its depth, or nullopt-like false without depth.
    bool unproject(size_t i, const PinholeCamera& camera, Vec3& p_w) const;
    int num_matches() const;
    void clear_matches();
    /// Swaps points fused away by mapping for their replacement and drops culled ones.
    void refresh_points();
    /// Fills bow / feature_vector once (a no-op with an empty vocabulary).
    void compute_bow(const Vocabulary& vocabulary);
};

}  // namespace semnav
