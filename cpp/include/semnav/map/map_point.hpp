#pragma once
#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <opencv2/core.hpp>

#include "semnav/core/se3.hpp"
#include "semnav/features/orb_config.hpp"
#include "semnav/semantics/label_votes.hpp"

namespace semnav {

class KeyFrame;

/// Orders keyframes by id, not address, so that iteration is the same in every run.
struct KeyFrameIdLess {
    bool operator()(const KeyFrame* a, const KeyFrame* b) const;
};
using Observations = std::map<KeyFrame*, size_t, KeyFrameIdLess>;

/// A 3D landmark in world coordinates. Owned by Map (shared_ptr); keyframes that observe it
/// are referenced without ownership, since the Map owns those too. Geometry and observations
/// change only under the map's exclusive update lock; readers hold it shared.
class MapPoint {
public:
    /// A new point observed by `reference` at keypoint `keypoint_index`.
    MapPoint(uint64_t id, const Vec3& p_w, KeyFrame* reference, size_t keypoint_index,
             const ScalePyramid& pyramid);

    uint64_t id() const { return id_; }
    /// The map (of the atlas) the point belongs to: its creating keyframe's.
    uint32_t map_id() const { return map_id_; }
    void set_map_id(uint32_t map_id) { map_id_ = map_id; }
    const Vec3& position() const { return p_w_; }
    void set_position(const Vec3& p_w) { p_w_ = p_w; }
    const cv::Mat& descriptor() const { return descriptor_; }
    const Vec3& normal() const { return normal_; }
    double min_distance() const { return 0.8 * min_distance_; }
    double max_distance() const { return 1.2 * max_distance_; }
    KeyFrame* reference_keyframe() const { return reference_; }
    /// Id of the keyframe that created the point (for culling young points).
    uint64_t first_keyframe_id() const { return first_keyframe_id_; }

    const Observations& observations() const { return observations_; }
    void add_observation(KeyFrame* keyframe, size_t index);
    void erase_observation(KeyFrame* keyframe);
    bool observed_by(KeyFrame* keyframe) const { return observations_.count(keyframe) > 0; }
    size_t num_observations() const { return observations_.size(); }
    /// ORB-SLAM's observation count: a keyframe whose keypoint has depth counts twice (it is a
    /// stereo-like measurement), one without depth once. Thresholds on "observations" use it.
    int observation_weight() const { return observation_weight_; }

    /// The observation descriptor with the least median distance to the others.
    void update_descriptor();
    /// Mean viewing direction and the distance range over which ORB can detect the point.
    void update_normal_and_depth(const ScalePyramid& pyramid);
    int predict_level(double distance, const ScalePyramid& pyramid) const {
        return pyramid.predict_level(distance, max_distance_);
    }

    /// Removed from the map (culled or fused into another); holders of a pointer skip it.
    bool is_bad() const { return bad_.load(std::memory_order_acquire); }
    void set_bad() { bad_.store(true, std::memory_order_release); }
    /// Class votes from the keyframes that observe the point (label fusion). Changed only
    /// under the map's exclusive update lock, read under the shared one.
    LabelVotes& labels() { return labels_; }
    const LabelVotes& labels() const { return labels_; }

    /// Labelled with a class that moves (person, car): kept out of tracking and bundle
    /// adjustment (DS-SLAM's idea), so a walking pedestrian does not drag the pose.
    bool is_dynamic() const { return dynamic_.load(std::memory_order_relaxed); }
    void set_dynamic(bool dynamic) { dynamic_.store(dynamic, std::memory_order_relaxed); }

    /// The point this one was fused into, if any.
    std::shared_ptr<MapPoint> replaced_by() const { return replaced_by_; }
    void set_replaced_by(std::shared_ptr<MapPoint> p) { replaced_by_ = std::move(p); }

    // Counters for the "found / visible" ratio used to judge a point's quality; tracking
    // increments them while mapping reads them, hence atomic.
    void increase_visible(int n = 1) { visible_.fetch_add(n, std::memory_order_relaxed); }
    void increase_found(int n = 1) { found_.fetch_add(n, std::memory_order_relaxed); }
    int visible() const { return visible_.load(std::memory_order_relaxed); }
    int found() const { return found_.load(std::memory_order_relaxed); }
    double found_ratio() const { return static_cast<double>(found()) / std::max(1, visible()); }

    // Per-frame scratch used by tracking (written and read only by the tracking thread).
    uint64_t last_frame_seen = 0;  // local-map attempt tokens, see Tracker
    uint64_t local_map_frame = 0;
    bool in_view = false;
    double proj_u = 0, proj_v = 0, proj_u_right = 0, view_cos = 0;
    int predicted_level = 0;
    // Scratch of the mapping thread.
    uint64_t fuse_target = 0;
    uint64_t ba_window = 0;

private:
    uint64_t id_;
    uint32_t map_id_ = 0;
    Vec3 p_w_;
    cv::Mat descriptor_;
    Vec3 normal_ = Vec3::Zero();
    double min_distance_ = 0, max_distance_ = 0;
    KeyFrame* reference_;
    uint64_t first_keyframe_id_;
    Observations observations_;
    int observation_weight_ = 0;
    std::atomic<bool> bad_{false};
    LabelVotes labels_;
    std::atomic<bool> dynamic_{false};
    std::shared_ptr<MapPoint> replaced_by_;
    std::atomic<int> visible_{1}, found_{1};
};

}  // namespace semnav
