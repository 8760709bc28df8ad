#pragma once
#include <memory>
#include <optional>
#include <string>

#include "semnav/core/timing.hpp"
#include "semnav/map/frame.hpp"
#include "semnav/map/map.hpp"
#include "semnav/matching/matcher.hpp"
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
};

/// Frame-to-map RGB-D tracking: constant-velocity prediction and projection search, a
/// reference-keyframe descriptor search as fallback, local-map tracking, the keyframe
/// decision and new map points from depth at each keyframe, relocalisation against recent
/// keyframes when lost.
class Tracker {
public:
    Tracker(std::shared_ptr<Map> map, const PinholeCamera& camera, const ScalePyramid& pyramid,
            const TrackingConfig& config);

    /// Tracks a frame whose features are already built; the caller holds the map's update
    /// lock shared. `timings` receives stage times. When the result asks for a keyframe, call
    /// insert_keyframe (under the exclusive lock) before the next frame.
    TrackResult track(Frame frame, StageTimings& timings, const MapperStatus& mapper = {});
    /// Makes the last tracked frame a keyframe with new points from its depth. Exclusive lock.
    std::shared_ptr<KeyFrame> insert_keyframe();

    TrackingState state() const { return state_; }
    const Frame& last_frame() const { return last_; }
    /// Reference keyframe and relative pose of the last tracked frame.
    const std::shared_ptr<KeyFrame>& reference_keyframe() const { return reference_; }

private:
    bool initialize(Frame& frame);
    std::string initialization_failure(const Frame& frame) const;
    bool track_with_motion_model(Frame& frame);
    bool track_reference_keyframe(Frame& frame, KeyFrame* keyframe, bool relocalizing);
    bool track_local_map(Frame& frame, int min_inliers);
    void update_local_map(Frame& frame);
    bool need_keyframe(const Frame& frame, const MapperStatus& mapper) const;
    int discard_outliers(Frame& frame);

    std::shared_ptr<Map> map_;
    const PinholeCamera& camera_;
    const ScalePyramid& pyramid_;
    TrackingConfig config_;
    Matcher matcher_;

    TrackingState state_ = TrackingState::NotInitialized;
    Frame last_;
    std::optional<SE3> velocity_;  ///< T_c_last: last frame to current
    std::shared_ptr<KeyFrame> reference_;
    uint64_t last_keyframe_frame_ = 0;
    uint64_t last_relocalization_frame_ = 0;
    int inliers_ = 0;
    uint64_t local_map_token_ = 0;
    std::vector<KeyFrame*> local_keyframes_;
    std::vector<std::shared_ptr<MapPoint>> local_points_;
};

}  // namespace semnav
