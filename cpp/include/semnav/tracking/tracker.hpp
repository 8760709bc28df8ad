#pragma once
#include <atomic>
#include <memory>
#include <optional>
#include <string>

#include "semnav/core/timing.hpp"
#include "semnav/map/frame.hpp"
#include "semnav/map/keyframe_moves.hpp"
#include "semnav/map/map.hpp"
#include "semnav/matching/matcher.hpp"
#include "semnav/optimization/depth_alignment.hpp"
#include "semnav/tracking/tracking_config.hpp"

namespace semnav {

enum class TrackingState { NotInitialized, Ok, Lost };
const char* to_string(TrackingState state);

/// What tracking needs to know of local mapping to decide on keyframes.
struct MapperStatus {
    bool idle = true;    ///< nothing queued or being processed
    size_t queued = 0;   ///< keyframes waiting
};

/// Outcome of tracking one frame.
struct TrackResult {
    TrackingState state = TrackingState::NotInitialized;
    SE3 T_w_c = SE3::Identity();  ///< valid when state == Ok
    bool new_keyframe = false;  ///< the frame should become a keyframe (see insert_keyframe)
    bool initialized = false;   ///< this frame started the map (its keyframe exists already)
    int inliers = 0;
    std::string reason;  ///< why the frame is not tracked, empty when Ok
    /// Id of the keyframe this frame became (it started the map or was inserted), else -1.
    int64_t keyframe_id = -1;
    uint32_t map_id = 0;       ///< the map (of the atlas) the pose is in
    bool new_map = false;      ///< this frame started a new map after tracking was lost
    bool relocalized = false;  ///< found again after being lost
    bool lost_now = false;     ///< tracked before, lost at this frame
    /// Posed by its depth alone (features failed): no map points matched, no keyframe.
    bool by_depth = false;
    /// ... aligned to a keyframe's depth: the pose hangs from that keyframe's (no drift).
    bool depth_on_keyframe = false;
};

/// The current frame posed in the current map and in another map of the atlas at once: the
/// two maps' relation, for merging them (tracking finds it; the mapping thread merges).
struct MapRecognition {
    std::shared_ptr<KeyFrame> current, other;  ///< reference keyframes in the two maps
    SE3 T_other_current = SE3::Identity();     ///< the other map's coordinates from the current's
    int inliers = 0;
};

/// Frame-to-map RGB-D tracking: constant-velocity prediction and projection search, a
/// reference-keyframe descriptor search as fallback, local-map tracking, the keyframe
/// decision and new map points from depth at each keyframe, relocalisation against recent
/// keyframes when lost.
class Tracker {
public:
    /// `vocabulary` (may be null) enables relocalisation over the whole atlas by place
    /// recognition; without it only recent keyframes are tried.
    Tracker(std::shared_ptr<Map> map, const PinholeCamera& camera, const ScalePyramid& pyramid,
            const TrackingConfig& config, std::shared_ptr<const Vocabulary> vocabulary = nullptr);

    /// Tracks a frame whose features are already built; the caller holds the map's update
    /// lock shared, or exclusively when may_create_map(timestamp) said so (the frame may
    /// start a map). `timings` receives stage times. When the result asks for a keyframe,
    /// call insert_keyframe (under the exclusive lock) before the next frame.
    TrackResult track(Frame frame, StageTimings& timings, const MapperStatus& mapper = {},
                      bool may_create_map = false);
    /// Whether a frame at `timestamp` may start a map (the first, or a new one after being
    /// lost long enough): the caller then takes the exclusive lock.
    bool may_create_map(double timestamp) const;
    /// Map `moved` was re-expressed in map `anchor` (a merge): moves the last frame with it.
    /// Caller holds the map lock (either kind).
    void reanchor(uint32_t moved, uint32_t anchor, const SE3& T_anchor_moved);
    /// Keyframes moved by a loop correction or a global bundle adjustment: the last frame
    /// keeps its pose relative to its reference keyframe. Follow each record once, in the order
    /// they were made. Caller holds the map lock.
    void follow_correction(const KeyframeMoves& moves);
    uint32_t map_id() const { return map_id_; }
    /// Poses found by appearance (relocalisation, the reference-keyframe fallback) that the
    /// depth refuted: look-alike places. Any thread may read it.
    size_t refused_by_depth() const { return refused_by_depth_; }
    /// A recognition of another map found by the last track() call (taken once).
    std::optional<MapRecognition> take_recognition() {
        std::optional<MapRecognition> r = std::move(recognition_);
        recognition_.reset();
        return r;
    }
    /// A map was loaded: track by relocalising against it (the state becomes Lost).
    void start_in_loaded_map(uint32_t map_id);
    /// Depth readings used when tracking by depth (the system's depth range; default 0.2-6 m).
    void set_depth_range(double min_depth, double max_depth) {
        min_depth_ = min_depth;
        max_depth_ = max_depth;
    }
    /// Track against the map without changing it: no keyframes, no new maps.
    void set_localization_only(bool on) { localization_only_ = on; }
    /// Makes the last tracked frame a keyframe with new points from its depth. Exclusive lock.
    std::shared_ptr<KeyFrame> insert_keyframe();

    TrackingState state() const { return state_; }
    const Frame& last_frame() const { return last_; }
    /// Reference keyframe and relative pose of the last tracked frame.
    const std::shared_ptr<KeyFrame>& reference_keyframe() const { return reference_; }

private:
    /// Starts a map at `frame` (the first map, or with `new_map` a new one beside the others);
    /// false when it has too few features with depth.
    bool initialize(Frame& frame, bool new_map);
    bool relocalize(Frame& frame, std::string& reason, bool other_maps_only = false);
    /// In a map started after being lost, every few frames: is this frame also in an older map?
    void recognise_other_maps(const Frame& frame);
    std::string initialization_failure(const Frame& frame) const;
    bool track_with_motion_model(Frame& frame);
    bool track_reference_keyframe(Frame& frame, KeyFrame* keyframe, bool relocalizing, bool by_bow = false);
    bool track_local_map(Frame& frame, int min_inliers);
    void update_local_map(Frame& frame);
    bool need_keyframe(const Frame& frame, const MapperStatus& mapper) const;
    /// Poses the frame by aligning its depth to the depth anchor (the last frame tracked by
    /// features, a nearby keyframe, or a later depth-tracked frame once the overlap shrinks);
    /// appends to `reason`.
    bool track_by_depth(Frame& frame, std::string& reason);
    /// Whether a depth fit is one to pose a frame by (tracking.depth_* bars).
    bool trusted(const DepthAlignment& fit) const;
    /// ... and strong enough to hold a frame to `keyframes` keyframes (kTieOverlap, and
    /// kTieInliers for one, kUnionTieInliers for a union).
    bool ties_to_keyframe(const DepthAlignment& fit, size_t keyframes) const;
    static double tie_inliers(size_t keyframes) { return keyframes > 1 ? kUnionTieInliers : kTieInliers; }
    /// The bars of a fit that holds a frame to a keyframe: the share of the frame the keyframe
    /// sees, and the share within 5 cm of its surface. Keyframes whose colour poses place
    /// their depth a centimetre or two apart (a real depth camera's registration) agree less
    /// with each other than one does with itself, so their union's inlier bar is lower.
    static constexpr double kTieOverlap = 0.8, kTieInliers = 0.7, kUnionTieInliers = 0.6;
    /// Re-anchors tracking by depth to a nearby keyframe of the map whose depth the frame
    /// aligns to well, and re-poses the frame by it; false where none does.
    bool anchor_to_keyframe(Frame& frame);
    /// Whether the frame's relocalised pose (in depth mode) is one the camera can have reached
    /// since the last tracked frame, in the same map.
    bool plausible_after(const Frame& frame, uint32_t map_before) const;
    /// The motion model's pose for the next frame (the last pose without a velocity).
    SE3 predicted_T_c_w() const;
    /// The frame's depth surface, built on first use (null without depth).
    std::shared_ptr<const DepthSurface> surface_of(Frame& frame) const;
    /// From a depth pose: finds the local map's points in the frame again (lights back on).
    bool rejoin_local_map(Frame& frame);
    /// From a depth pose, where the local map is not in view: relocalises over the atlas.
    bool relocalize_from_depth(Frame& frame);
    static int with_depth(const Frame& frame);
    /// What a new keyframe keeps of the frame's depth: the coarse depth (place checks) and
    /// the packed surface (tracking by depth).
    void keep_depth(Frame& frame, KeyFrame& kf) const;
    /// Whether the frame's depth agrees with the local map at its pose, found by matching
    /// `keyframe` (`how`, for the log: a relocalisation, the reference-keyframe fallback; see
    /// DepthAgreement); true without depth.
    bool depth_confirms(const Frame& frame, const KeyFrame& keyframe, const char* how) const;
    /// A pose within 0.2 m and 5 degrees of the depth pose (depth drifts by centimetres).
    static bool agrees_with(const SE3& T_c_w, const SE3& depth_T_c_w);
    /// What a tentative search (relocalisation, recognising other maps) changes, to put back.
    struct LocalState {
        std::shared_ptr<KeyFrame> reference;
        std::vector<KeyFrame*> keyframes;
        std::vector<std::shared_ptr<MapPoint>> points;
        int inliers = 0;
        uint64_t last_relocalization = 0;
    };
    LocalState save_local_state() const;
    void restore_local_state(const LocalState& state);
    int discard_outliers(Frame& frame);

    std::shared_ptr<Map> map_;
    const PinholeCamera& camera_;
    const ScalePyramid& pyramid_;
    TrackingConfig config_;
    Matcher matcher_;
    std::shared_ptr<const Vocabulary> vocabulary_;

    TrackingState state_ = TrackingState::NotInitialized;
    Frame last_;
    std::optional<SE3> velocity_;  ///< T_c_last: last frame to current
    std::shared_ptr<KeyFrame> reference_;
    uint64_t last_keyframe_frame_ = 0;
    uint64_t last_relocalization_frame_ = 0;
    uint32_t map_id_ = 0;
    bool localization_only_ = false;
    std::optional<MapRecognition> recognition_;
    uint64_t frames_in_young_map_ = 0;  ///< frames tracked since a new map started (0: none)
    uint32_t young_map_ = 0;
    double last_tracked_timestamp_ = 0;
    int lost_frames_ = 0;
    /// What frames in the dark are aligned to: a frame (its pose as tracked, moved with the
    /// map's corrections), or one or more keyframes (their poses read at each use: corrections
    /// move them), whose surfaces' union the frames are fitted to, relative to the first.
    struct DepthAnchor {
        std::vector<std::shared_ptr<const DepthSurface>> surfaces;  ///< one per keyframe, or the frame's
        SE3 T_c_w;                                                  ///< a frame anchor's pose
        std::vector<std::shared_ptr<KeyFrame>> keyframes;           ///< empty for a frame anchor
        static DepthAnchor frame(std::shared_ptr<const DepthSurface> surface, const SE3& T_c_w) {
            return {{std::move(surface)}, T_c_w, {}};
        }
        bool on_keyframes() const { return !keyframes.empty(); }
        SE3 pose() const { return keyframes.empty() ? T_c_w : keyframes.front()->resolved_T_w_c().inverse(); }
        /// The surfaces where the anchor's poses put them now, relative to the first.
        std::vector<DepthTarget> targets() const;
    };
    std::optional<DepthAnchor> depth_anchor_;
    /// Keyframe surfaces unpacked for tracking by depth, most recent first (by keyframe id):
    /// each re-anchoring looks at the same few keyframes near the camera again.
    std::vector<std::pair<uint64_t, std::shared_ptr<const DepthSurface>>> unpacked_;
    std::shared_ptr<const DepthSurface> unpacked_surface(const KeyFrame& keyframe);
    int depth_frames_ = 0;       ///< frames in a row posed by depth alone
    bool depth_tied_ = false;    ///< the last depth pose was aligned to a keyframe's depth
    double min_depth_ = 0.2, max_depth_ = 6.0;
    std::string relocalized_against_;  ///< the last relocalisation's keyframe, for the log
    int rejoin_in_view_ = 0;           ///< local-map points in view at the last rejoin try
    double depth_since_ = 0;     ///< timestamp of the last frame tracked by features before them
    int inliers_ = 0;
    mutable std::atomic<size_t> refused_by_depth_{0};
    uint64_t local_map_token_ = 0;
    std::vector<KeyFrame*> local_keyframes_;
    std::vector<std::shared_ptr<MapPoint>> local_points_;
};

}  // namespace semnav
