#include "semnav/tracking/tracking_config.hpp"

#include "semnav/core/error.hpp"

namespace semnav {

void TrackingConfig::validate() const {
    if (min_init_features < 10) throw InputError("tracking.min_init_features must be >= 10");
    if (min_inliers < 6) throw InputError("tracking.min_inliers must be >= 6");
    if (min_inliers_after_relocal < min_inliers)
        throw InputError("tracking.min_inliers_after_relocal must be >= tracking.min_inliers");
    if (!(close_depth_factor > 0)) throw InputError("tracking.close_depth_factor must be positive");
    if (max_frames_between_keyframes < 1)
        throw InputError("tracking.max_frames_between_keyframes must be >= 1");
    if (!(keyframe_tracked_ratio > 0 && keyframe_tracked_ratio < 1))
        throw InputError("tracking.keyframe_tracked_ratio must be in (0, 1)");
    if (local_keyframes < 1) throw InputError("tracking.local_keyframes must be >= 1");
    if (!(projection_radius > 0) || !(local_radius > 0))
        throw InputError("tracking search radii must be positive");
    if (!(descriptor_ratio > 0 && descriptor_ratio <= 1))
        throw InputError("tracking.descriptor_ratio must be in (0, 1]");
    if (descriptor_max_distance < 1 || descriptor_max_distance > 256)
        throw InputError("tracking.descriptor_max_distance must be in [1, 256]");
    if (relocalization_keyframes < 1) throw InputError("tracking.relocalization_keyframes must be >= 1");
    if (relocalization_candidates < 0) throw InputError("tracking.relocalization_candidates must be >= 0");
    if (!(new_map_after_s >= 0)) throw InputError("tracking.new_map_after_s must be >= 0");
    if (new_map_after_frames < 1) throw InputError("tracking.new_map_after_frames must be >= 1");
    if (!(depth_tracking_max_s >= 0)) throw InputError("tracking.depth_tracking_max_s must be >= 0 (0: off)");
    if (!(depth_min_overlap > 0 && depth_min_overlap <= 1))
        throw InputError("tracking.depth_min_overlap must be in (0, 1]");
    if (!(depth_max_rmse > 0)) throw InputError("tracking.depth_max_rmse must be positive");
    if (!(depth_min_constraint >= 0)) throw InputError("tracking.depth_min_constraint must be >= 0");
}

}  // namespace semnav
