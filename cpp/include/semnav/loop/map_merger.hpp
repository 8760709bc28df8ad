#pragma once
#include <atomic>
#include <functional>
#include <memory>
#include <optional>

#include "semnav/camera/pinhole_camera.hpp"
#include "semnav/features/orb_config.hpp"
#include "semnav/map/map.hpp"
#include "semnav/matching/matcher.hpp"

namespace semnav {

/// Place recognition between the maps of the atlas.
struct PlaceConfig {
    bool merge = true;           ///< merge maps when a keyframe recognises another map
    bool loop_closing = true;    ///< correct a map's drift when a keyframe recognises an older part
    int merge_candidates = 5;    ///< places (BoW groups) verified per keyframe
    /// Inliers of the verified pose against the other map's local points: a merge that is
    /// wrong would put the wearer in the wrong room, so the bar is high (ORB-SLAM's loop
    /// check needs 40 monocular matches; RGB-D gives far more where the place is right).
    int merge_min_inliers = 80;  ///< 3/4 of it when tracking has found the same transform

    void validate() const;
};

/// A verified recognition of another map's place by `query`.
struct MergeCandidate {
    std::shared_ptr<KeyFrame> query, match;
    uint32_t query_map = 0, match_map = 0;
    SE3 T_match_query = SE3::Identity();  ///< map of `match` from map of `query`
    int inliers = 0;
    double score = 0;
};

struct MergeResult {
    uint32_t moved = 0, anchor = 0;  ///< `moved` now lives in `anchor`'s coordinates
    SE3 T_anchor_moved = SE3::Identity();
    uint64_t query_keyframe = 0, match_keyframe = 0;
    int inliers = 0, points_fused = 0;
};

/// Map merging (ORB-SLAM3's idea with RGB-D: the alignment is an SE3, depth fixes scale).
/// For each new keyframe: BoW candidates in other maps, BoW-guided matching, 3D-3D RANSAC,
/// a pose refined against the candidate's local map; if verified, the newer map is moved
/// into the older one's coordinates, duplicate points at the seam are fused and the
/// covisibility graph joins the two. Runs on the mapping thread between keyframes, so no
/// bundle adjustment can be writing the poses it moves.
class MapMerger {
public:
    MapMerger(std::shared_ptr<Map> map, const PinholeCamera& camera, const ScalePyramid& pyramid,
              const PlaceConfig& config);

    /// Looks for another map's place in `keyframe` (takes the shared lock).
    std::optional<MergeCandidate> detect(const std::shared_ptr<KeyFrame>& keyframe) const;
    /// Merges the two maps of `candidate` (takes the exclusive lock). `on_moved` runs under
    /// that lock right after the poses moved, so whoever tracks in the moved map can follow
    /// before it sees the map again.
    MergeResult merge(const MergeCandidate& candidate, const std::function<void(const MergeResult&)>& on_moved);

    /// Candidates refused because the depth saw through the other map there (look-alikes).
    size_t refused_by_depth() const { return refused_by_depth_; }

private:
    mutable std::atomic<size_t> refused_by_depth_{0};
    std::shared_ptr<Map> map_;
    const PinholeCamera& camera_;
    const ScalePyramid& pyramid_;
    PlaceConfig config_;
    Matcher matcher_;
};

/// Geometric check that `query` sees the place of `match`: BoW-guided (else exhaustive)
/// matching, 3D-3D RANSAC with the query's depth, then a pose refined against the match's
/// covisible neighbourhood; accepted with at least `min_inliers`. The candidate's
/// T_match_query maps the query's map into the match's (the same map for a loop: the
/// correction). Caller holds the map lock shared.
/// The depth checks it both ways (see DepthAgreement): the match's neighbourhood's points in
/// the depth of the query and its neighbours, and the query's neighbourhood's points in the
/// depth of the match and its neighbours. `refused_by_depth` (may be null) is set when the
/// place passed every check but the depth's: a look-alike.
std::optional<MergeCandidate> verify_place(const Matcher& matcher, const PinholeCamera& camera,
                                           const ScalePyramid& pyramid, const std::shared_ptr<KeyFrame>& query,
                                           const std::shared_ptr<KeyFrame>& match, double score, int min_inliers,
                                           bool* refused_by_depth = nullptr);

/// Whether two estimates of one transform agree (within 10 cm and 3 deg): a recognition is
/// trusted only when a second, independent check finds the same.
bool same_transform(const SE3& a, const SE3& b);

/// Welds a seam (merge or loop): the match neighbourhood's points fused into the query's
/// neighbourhood, covisibility of both sides recomputed, so they share points and edges from
/// now on. Exclusive lock. Returns the points fused.
int weld(Map& map, const Matcher& matcher, KeyFrame& query, KeyFrame& match);

/// A keyframe's covisible neighbourhood (itself and its `n` best neighbours) and their
/// good points, each once.
std::vector<KeyFrame*> neighbourhood(KeyFrame& keyframe, size_t n);
std::vector<std::shared_ptr<MapPoint>> neighbourhood_points(const std::vector<KeyFrame*>& keyframes);

}  // namespace semnav
