#pragma once
#include <array>
#include <atomic>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "semnav/core/timing.hpp"
#include "semnav/features/orb_extractor.hpp"
#include "semnav/io/map_file.hpp"
#include "semnav/io/trajectory.hpp"
#include "semnav/loop/loop_closer.hpp"
#include "semnav/loop/map_merger.hpp"
#include "semnav/map/map.hpp"
#include "semnav/mapping/label_fusion.hpp"
#include "semnav/mapping/local_mapper.hpp"
#include "semnav/system/keyframe_queue.hpp"
#include "semnav/tracking/tracker.hpp"

namespace semnav {

struct SystemConfig {
    PinholeCamera camera;
    OrbConfig orb;
    DepthConfig depth;
    TrackingConfig tracking;
    MappingConfig mapping;
    LabelFusionConfig semantics;
    PlaceConfig places;
    /// Bag-of-words vocabulary file (Vocabulary::save). Empty: no place recognition, so
    /// relocalisation tries recent keyframes only and maps are never merged.
    std::string vocabulary;
    /// Local mapping on its own thread. Off: tracking only (visual odometry against the map).
    bool local_mapping = true;
    /// Track against a loaded map without changing it (load_map first): no keyframes, no
    /// mapping, no new maps.
    bool localization_only = false;
    /// Single-threaded with fixed seeds: mapping runs inline after each keyframe, so identical
    /// inputs give identical outputs.
    bool deterministic = false;

    void validate() const;
};

/// Per-frame record: where the frame was, relative to its reference keyframe so that later
/// keyframe corrections (bundle adjustment) move it too.
struct FrameRecord {
    uint64_t frame_id;
    double timestamp;
    TrackingState state;
    std::shared_ptr<const KeyFrame> reference;  ///< null when not tracked
    SE3 T_c_r;
    bool keyframe = false;  ///< made a keyframe: T_c_r is the identity, its pose is the keyframe's
    /// The inlier matches the frame was tracked with (keypoints without descriptors, and the
    /// points), for the pose refinement after the final bundle adjustment; empty without it.
    std::shared_ptr<const FrameFeatures> matched;
    /// Shared, not weak: a point fused into another leads to it (replaced_by), and a weak
    /// reference would pin the point's memory block anyway (make_shared).
    std::vector<std::shared_ptr<MapPoint>> matched_points;
};

/// Something that happened to tracking or the atlas, for the outside to count and log.
struct SystemEvent {
    enum class Kind { TrackingLost, Relocalised, MapCreated, MapsMerged, LoopClosed };
    Kind kind;
    double timestamp;   ///< of the frame at which it happened
    uint64_t frame_id;
    uint32_t map_id;    ///< the map concerned (merged: the map that remains)
    uint32_t other_map = 0;  ///< merged: the map that was moved into map_id
    std::string detail;
};
const char* to_string(SystemEvent::Kind kind);

/// A map of the atlas as the outside sees it.
struct MapSummary {
    uint32_t id;
    size_t keyframes = 0, frames = 0;  ///< good keyframes; tracked frames posed in it
};

/// A map point as the outside sees it (map snapshot).
struct PointSnapshot {
    uint64_t id;
    Vec3 p_w;
    uint8_t label;  ///< fused label, kUnclassified until a class has won
    float votes;    ///< total vote weight
    float share;    ///< the label's share of the votes (0 when unlabelled)
    uint32_t map_id;  ///< the atlas map it belongs to
    int observations;
};

struct RunStats {
    size_t frames = 0, tracked = 0, lost = 0, not_initialized = 0, skipped = 0;
    size_t keyframes = 0, map_points = 0;
    size_t keyframes_created = 0, points_created = 0;
    MappingStats mapping;
    size_t max_queue = 0;
    size_t mapper_wait_timeouts = 0;  ///< far-apart frames tracked before the mapper caught up
    size_t tracked_by_depth = 0;      ///< frames posed by depth alone (features failed)
    size_t tracked_by_depth_on_keyframes = 0;  ///< ... of which aligned to a keyframe's depth
    /// Poses found by appearance (relocalisations, merges, loops, tracking's fallback) that the
    /// depth refuted: places that only look alike.
    size_t places_refused_by_depth = 0;
    /// Loop candidates refused as further off than drift could take the map (look-alikes).
    size_t loops_refused_beyond_drift = 0;
    size_t frames_refined = 0;        ///< poses optimised again after the final bundle adjustment
    /// Matches kept for that refinement (memory: ~56 bytes each), held until it has run, then freed.
    size_t refinement_matches = 0;
    size_t keyframes_labelled = 0, label_votes = 0, labelled_points = 0;
    size_t maps_created = 0, maps_merged = 0, relocalisations = 0, times_lost = 0, loops_closed = 0;
    bool vocabulary = false;
    double vocabulary_load_ms = 0;
    std::map<std::string, std::vector<double>> timings_ms;
};

/// The facade: owns the map, the ORB extractor, the tracker and the local mapper with its
/// thread, and keeps the trajectory. `track` is called from one thread at a time.
class System {
public:
    explicit System(const SystemConfig& config);
    ~System();
    System(const System&) = delete;
    System& operator=(const System&) = delete;

    /// Tracks one RGB-D frame: `rgb` CV_8UC3 (RGB order), `depth_m` CV_32FC1 metres, both the
    /// camera's size. Timestamps must increase strictly. Throws InputError on bad input.
    TrackResult track(double timestamp, const cv::Mat& rgb, const cv::Mat& depth_m);
    /// Label fusion for keyframe `keyframe_id` (see fuse_labels). Returns false when the
    /// keyframe no longer exists (culled meanwhile). Thread-safe with `track`.
    bool add_labels(uint64_t keyframe_id, const cv::Mat& labels, const cv::Mat& confidence);
    /// Classes that move: map points labelled with one are kept out of tracking and BA.
    void set_dynamic_classes(const std::vector<uint8_t>& classes);
    /// Every map point with its fused label.
    std::vector<PointSnapshot> map_points() const;
    /// Records a frame the source could not deliver (corrupt file) so the report counts it.
    void skip_frame(double timestamp);
    /// Waits until local mapping has processed every queued keyframe.
    void finish();
    /// Saves the atlas (io/map_file.hpp) atomically; call finish() first. Returns the header.
    MapFileInfo save_map(const std::string& path) const;
    /// Loads a saved atlas before the first frame; tracking then relocalises against it.
    /// Throws InputError for a bad file or one made with another vocabulary or camera.
    MapFileInfo load_map(const std::string& path);

    /// Tracked frames posed in `map_id` (default: the main map, see main_map).
    std::vector<StampedPose> trajectory(std::optional<uint32_t> map_id = std::nullopt) const;
    std::vector<StampedPose> keyframe_trajectory(std::optional<uint32_t> map_id = std::nullopt) const;
    /// The map with most tracked frames (the one the others were merged into, after merges).
    uint32_t main_map() const;
    /// The maps that still exist (not merged away), with their sizes, main map first.
    std::vector<MapSummary> maps() const;
    std::vector<SystemEvent> events() const;
    /// Each frame's tracking state so far, in order (a copy taken under the map lock).
    std::vector<TrackingState> frame_states() const;
    /// Counts so far; safe from any thread (it takes the map lock for the frame records).
    RunStats stats() const;
    const SystemConfig& config() const { return config_; }
    std::shared_ptr<const Map> map() const { return map_; }

private:
    void hand_to_mapping(const std::shared_ptr<KeyFrame>& keyframe);
    void mapping_loop();
    /// Local mapping, then place recognition, for one keyframe (mapping thread or inline).
    void process_keyframe(const std::shared_ptr<KeyFrame>& keyframe, const std::atomic<bool>* abort);
    /// Moves the tracker with the merges, loop corrections and global bundle adjustments made
    /// since it last looked, in their order. Caller holds the map lock.
    void follow_map_moves();
    /// A merge, or keyframes an optimisation moved (loop correction, global bundle adjustment).
    using MapMove = std::variant<MergeResult, KeyframeMoves>;
    /// Queues a move for the tracker to follow (any thread; the mover holds the map lock).
    void follow_later(MapMove move);
    /// Optimises each tracked frame's pose again against its matched points, once they have
    /// been adjusted by the final bundle adjustment. Returns the frames refined.
    size_t refine_frame_poses();
    /// Whether finish() refines frames (after its global BA), so tracked frames keep matches.
    bool refines_frames() const {
        return mapper_ && config_.mapping.final_global_ba && config_.mapping.refine_frames;
    }
    /// Keeps the tracked frame's matches for refine_frame_poses within the memory bound.
    void keep_for_refinement(FrameRecord& record);
    void close_loop(const std::shared_ptr<KeyFrame>& keyframe, StageTimings& timings);
    void add_event(SystemEvent event);
    std::map<uint32_t, size_t> frames_per_map() const;  ///< caller holds the lock shared

    SystemConfig config_;
    OrbExtractor extractor_;
    ScalePyramid pyramid_;
    std::shared_ptr<Map> map_;
    std::unique_ptr<Tracker> tracker_;
    std::unique_ptr<LocalMapper> mapper_;
    std::shared_ptr<const Vocabulary> vocabulary_;
    double vocabulary_load_ms_ = 0;
    std::unique_ptr<MapMerger> merger_;
    std::unique_ptr<LoopCloser> loop_closer_;
    mutable std::mutex merges_mutex_;
    // Merges, loop corrections and global bundle adjustments the tracker has not followed yet,
    // in the order they were made (each is relative to the map as the one before left it).
    std::vector<MapMove> pending_moves_;  // under merges_mutex_
    std::vector<MergeCandidate> merge_requests_;  // found by tracking, merged by the mapping thread
    StageTimings merge_timings_;               // written by the mapping thread
    mutable std::mutex events_mutex_;
    std::vector<SystemEvent> events_;
    KeyFrameQueue queue_;
    std::atomic<bool> interrupt_mapping_{false};
    std::thread mapping_thread_;
    std::vector<FrameRecord> records_;
    StageTimings timings_;
    uint64_t next_frame_id_ = 0;
    // Atomic: stats() may be called from any thread while track() counts.
    std::atomic<size_t> skipped_{0}, keyframes_created_{0}, max_queue_{0};
    std::atomic<size_t> tracked_by_depth_{0};
    std::atomic<size_t> tracked_by_depth_on_keyframes_{0};
    std::atomic<size_t> recognitions_refused_by_depth_{0};  ///< tracking's recognitions, confirmed on the mapping thread
    /// Merges and loop corrections (with their bundle adjustments) running on the mapping
    /// thread, and how many ever started: frames tracked meanwhile are timed on their own.
    std::atomic<int> corrections_running_{0};
    std::atomic<uint64_t> corrections_started_{0};
    std::atomic<size_t> mapper_wait_timeouts_{0};  ///< waits for the mapper that ran out (frame tracked anyway)
    std::atomic<size_t> keyframes_labelled_{0}, label_votes_{0};
    StageTimings label_timings_;  // written by the labelling thread, not tracking
    std::array<bool, 256> dynamic_classes_{};
    double last_timestamp_ = -1e300;
    bool map_loaded_ = false;
    size_t keyframes_at_global_ba_ = 0;
    std::atomic<size_t> frames_refined_{0};
    std::atomic<size_t> refinement_matches_{0};           ///< held now, for the next refinement
    std::atomic<size_t> refinement_matches_released_{0};  ///< used by refinements and freed
    uint64_t refinement_stride_ = 1;  ///< matches are kept for frames whose id it divides
};

}  // namespace semnav
