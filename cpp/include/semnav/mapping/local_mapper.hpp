#pragma once
#include <atomic>
#include <list>
#include <memory>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "semnav/map/map.hpp"
#include "semnav/matching/matcher.hpp"

namespace semnav {

struct MappingConfig {
    bool local_ba = true;
    /// Bundle adjustment over every keyframe of each map when the run finishes (finish()).
    bool final_global_ba = true;
    /// After that bundle adjustment, each tracked frame's pose is optimised again against the
    /// adjusted points it matched when it was tracked (kept per frame for this: see FrameRecord).
    bool refine_frames = true;
    /// Matches kept for that at most (~56 bytes each; redkitchen keeps ~250 a frame, so the
    /// default holds ~8000 frames, ~110 MB). Past it every second frame's are dropped (those
    /// frames follow their keyframe as without refinement), then every fourth, and so on.
    int refine_max_matches = 2000000;
    /// A frame with fewer inlier matches than this keeps following its keyframe: so few points,
    /// each seen by few keyframes, leave the pose free to slide (7-Scenes and rendered frames
    /// under 80 inliers came out worse on average: README, "Why 80 inliers").
    int refine_min_inliers = 80;
    /// Second-order covisible keyframes added to the local BA window (redkitchen: 4.95 -> 4.6 cm
    /// ATE in deterministic mode with 10).
    int ba_extra_keyframes = 10;
    int triangulation_neighbours = 10;  ///< covisible keyframes searched for new points (RGB-D)
    double min_found_ratio = 0.25;      ///< points found in fewer of the frames that should see them are culled
    /// ... and points whose observation weight (2 per keyframe with depth, 1 without) is at
    /// most this two keyframes after their creation; also the redundancy test's bar.
    int min_observations = 3;
    double redundant_ratio = 0.9;       ///< keyframes whose points are this much seen elsewhere are culled
    double close_depth = 3.2;           ///< metres; only close points count for keyframe redundancy
    /// A frame further than this (s) from the one before waits, before it is tracked, for local
    /// mapping to finish the keyframes it was given: each such frame moved far, and tracking it
    /// against a map the mapper has not caught up with drifted 1-40 cm on every 10th redkitchen
    /// frame fed faster than 3 Hz (1.1 cm when waiting), and a head turning 10 degrees a frame
    /// at 10 Hz 3.6-31 cm (max error; 3.5 cm when waiting). At 30 Hz it never waits.
    double wait_for_mapper_gap_s = 0.05;
    double wait_for_mapper_max_s = 0.5;  ///< the longest such wait (0: never; live cameras)

    void validate() const;
};

struct MappingStats {
    size_t keyframes_processed = 0, keyframes_culled = 0;
    size_t points_triangulated = 0, points_culled = 0, points_fused = 0;
    size_t ba_outliers = 0;
    /// Local BAs cut short for a newer keyframe (what they solved is kept), and keyframes
    /// whose local BA never started for one.
    size_t ba_interrupted = 0, ba_skipped = 0;
    /// Milliseconds per keyframe of each mapping stage (triangulate, fuse, local_ba, ...).
    std::map<std::string, std::vector<double>> stage_ms;
};

/// The mapping half of SLAM: for each new keyframe, culls bad recent points, triangulates
/// new ones with covisible keyframes, fuses duplicates, runs local bundle adjustment and culls
/// redundant keyframes. `process` is synchronous; `system` runs it on its own thread (or
/// inline in deterministic mode). Takes the map's locks itself.
class LocalMapper {
public:
    LocalMapper(std::shared_ptr<Map> map, const PinholeCamera& camera, const ScalePyramid& pyramid,
                const MappingConfig& config);

    /// Processes one keyframe; `abort` (may be null) asks to skip or cut short the slow steps
    /// because tracking has another keyframe waiting.
    void process(const std::shared_ptr<KeyFrame>& keyframe, const std::atomic<bool>* abort = nullptr);

    MappingStats stats() const;

private:
    void collect_new_points(KeyFrame& keyframe);
    void cull_points(const KeyFrame& keyframe);
    void triangulate(KeyFrame& keyframe);
    void fuse_neighbours(KeyFrame& keyframe);
    void cull_keyframes(KeyFrame& keyframe);

    std::shared_ptr<Map> map_;
    const PinholeCamera& camera_;
    const ScalePyramid& pyramid_;
    MappingConfig config_;
    Matcher matcher_;
    std::list<std::shared_ptr<MapPoint>> recent_points_;
    mutable std::mutex stats_mutex_;
    MappingStats stats_;
};

}  // namespace semnav
