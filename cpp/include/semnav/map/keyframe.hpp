#pragma once
#include "semnav/semantics/label_votes.hpp"
#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <vector>

#include "semnav/camera/depth_agreement.hpp"
#include "semnav/camera/depth_surface.hpp"
#include "semnav/features/vocabulary.hpp"
#include "semnav/map/frame_features.hpp"
#include "semnav/map/map_point.hpp"

namespace semnav {

/// A frame kept in the map: its features, its pose, the map points it observes, its
/// covisibility edges (weight = shared points) and its place in the spanning tree.
/// Mutable state changes only under the map's exclusive update lock.
class KeyFrame : public std::enable_shared_from_this<KeyFrame> {
public:
    /// Covisibility edges below this weight are not kept (ORB-SLAM's threshold).
    static constexpr int kMinCovisibility = 15;

    KeyFrame(uint64_t id, uint64_t frame_id, double timestamp, const SE3& T_c_w,
             std::shared_ptr<const FrameFeatures> features, uint32_t map_id = 0);

    uint64_t id() const { return id_; }
    uint64_t frame_id() const { return frame_id_; }
    double timestamp() const { return timestamp_; }
    const SE3& T_c_w() const { return T_c_w_; }
    SE3 T_w_c() const { return T_c_w_.inverse(); }
    /// Kept with the pose: every point's normal reads each of its observers' (a loop
    /// correction recomputes them all under the map lock).
    Vec3 camera_center() const { return center_; }
    void set_pose(const SE3& T_c_w) {
        T_c_w_ = T_c_w;
        center_ = T_c_w.inverse().translation();
    }
    const FrameFeatures& features() const { return *features_; }
    const std::shared_ptr<const FrameFeatures>& shared_features() const { return features_; }

    /// The map (of the atlas) this keyframe belongs to; changes when maps are merged.
    uint32_t map_id() const { return map_id_; }
    void set_map_id(uint32_t map_id) { map_id_ = map_id; }
    /// The first keyframe of its map: its pose is the map's gauge, never culled.
    bool is_origin() const { return origin_; }
    void set_origin() { origin_ = true; }

    /// Bag-of-words vector and direct index (empty without a vocabulary). Set once, when the
    /// keyframe is created, before anyone else can see it.
    const BowVector& bow() const { return bow_; }
    const FeatureVector& feature_vector() const { return feature_vector_; }
    void set_bow(BowVector bow, FeatureVector features) {
        bow_ = std::move(bow);
        feature_vector_ = std::move(features);
    }

    /// The keyframe's depth, coarse (38 kB at VGA): a place recognised from this keyframe is
    /// checked against it (repeated texture). Empty in keyframes loaded from a map file (not
    /// saved: only the keyframe a recognition starts from needs it, and that one is always this
    /// run's). Set once, when the keyframe is created.
    const CoarseDepth& coarse_depth() const { return coarse_depth_; }
    void set_coarse_depth(CoarseDepth depth) { coarse_depth_ = std::move(depth); }
    /// The keyframe's depth surface, packed (38 kB at VGA): tracking by depth in the dark aligns
    /// to it, so the poses there hang from this keyframe's, not from a chain of frames. Saved in
    /// map files (format 3), so a loaded map anchors the dark too. Set once, when the keyframe
    /// is created or loaded.
    const PackedDepthSurface& depth_surface() const { return depth_surface_; }
    void set_depth_surface(PackedDepthSurface surface) { depth_surface_ = std::move(surface); }

    const std::vector<std::shared_ptr<MapPoint>>& points() const { return points_; }
    const std::shared_ptr<MapPoint>& point(size_t index) const { return points_[index]; }
    void set_point(size_t index, std::shared_ptr<MapPoint> point) { points_[index] = std::move(point); }

    /// Each keypoint's class vote from this keyframe's segmentation (empty until labelled).
    /// Every point observing a keypoint holds its vote, so a point's counts are always the
    /// sum over the keyframes that observe it now. Set once, under the exclusive map lock.
    const std::vector<LabelVote>& label_votes() const { return label_votes_; }
    void set_label_votes(std::vector<LabelVote> votes) { label_votes_ = std::move(votes); }
    LabelVote label_vote(size_t index) const { return index < label_votes_.size() ? label_votes_[index] : LabelVote{}; }
    /// Number of good points whose observation weight is at least `min_observations`.
    int tracked_points(int min_observations) const;

    /// Recomputes covisibility weights with the other keyframes (both directions) and, the
    /// first time, attaches this keyframe to the spanning tree under its strongest older
    /// neighbour (parents are always older, so the tree has no cycles).
    void update_connections();
    void erase_connection(KeyFrame* other) { connections_.erase(other); }
    const std::map<KeyFrame*, int, KeyFrameIdLess>& connections() const { return connections_; }
    /// Up to `n` covisible keyframes, most shared points first (ties by id).
    std::vector<KeyFrame*> best_covisible(size_t n) const;

    KeyFrame* parent() const { return parent_.get(); }
    const std::set<KeyFrame*, KeyFrameIdLess>& children() const { return children_; }
    void set_parent(std::shared_ptr<KeyFrame> parent);
    void erase_child(KeyFrame* child) { children_.erase(child); }

    /// Culled keyframes stay alive for the frames that refer to them: their pose follows
    /// their parent through the relative pose frozen at culling time.
    bool is_bad() const { return bad_.load(std::memory_order_acquire); }
    void set_bad();
    /// Camera-to-world pose, following the parent chain for culled keyframes.
    SE3 resolved_T_w_c() const;
    /// The map, following the parent chain for culled keyframes: a merge relabels only the
    /// keyframes still in the map, so a culled one's own map_id() may name a merged-away map.
    uint32_t resolved_map_id() const;

    // Tracking scratch.
    uint64_t local_map_frame = 0;
    // Mapping scratch.
    uint64_t ba_window = 0, ba_fixed = 0;

private:
    uint64_t id_, frame_id_;
    double timestamp_;
    SE3 T_c_w_;
    Vec3 center_;  ///< T_c_w_.inverse().translation()
    std::shared_ptr<const FrameFeatures> features_;
    uint32_t map_id_ = 0;
    bool origin_ = false;
    BowVector bow_;
    FeatureVector feature_vector_;
    CoarseDepth coarse_depth_;
    PackedDepthSurface depth_surface_;
    std::vector<std::shared_ptr<MapPoint>> points_;
    std::vector<LabelVote> label_votes_;
    std::map<KeyFrame*, int, KeyFrameIdLess> connections_;
    std::shared_ptr<KeyFrame> parent_;
    std::set<KeyFrame*, KeyFrameIdLess> children_;
    SE3 T_c_parent_ = SE3::Identity();
    std::atomic<bool> bad_{false};
};

}  // namespace semnav
