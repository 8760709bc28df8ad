#pragma once
#include <cstdint>

namespace semnav {

/// Tracking parameters (defaults follow ORB-SLAM2's RGB-D mode).
struct TrackingConfig {
    int min_init_features = 500;       ///< features with depth needed to start the map
    /// Local-map inliers for a frame to count as tracked, and after a relocalisation (ORB-SLAM's
    /// values). Lower bars (20 / 30) track most cabinet keyframes but some with errors of
    /// 20-50 cm: a pose reported as tracked must be trustworthy, so the bars stay.
    int min_inliers = 30;
    int min_inliers_after_relocal = 50;
    double close_depth_factor = 40.0;  ///< "close" points: depth < factor * baseline
    int max_frames_between_keyframes = 30;
    double keyframe_tracked_ratio = 0.75;  ///< new keyframe when inliers < ratio * reference
    int local_keyframes = 80;
    double projection_radius = 7.0;    ///< motion-model search window (pixels at level 0)
    double local_radius = 3.0;         ///< local-map search window
    int relocalization_keyframes = 8;  ///< recent keyframes tried when lost
    /// Place-recognition candidates (bag of words, any map of the atlas) tried when lost.
    int relocalization_candidates = 10;
    /// Lost for at least this long and this many frames (both): a new map starts from the
    /// current frame, so the wearer is never without a pose for long.
    double new_map_after_s = 0.5;
    int new_map_after_frames = 5;
    /// Brute-force matching against a keyframe (fallback and relocalisation). Looser than
    /// ORB-SLAM's 0.7 / 50 because every match set is verified by 3D-3D RANSAC; large motion
    /// in low texture (TUM cabinet at 1.5 Hz) needs it.
    double descriptor_ratio = 0.9;
    int descriptor_max_distance = 80;
    /// Where features fail but depth does not (lights off, a blank wall, motion blur), the
    /// frame is posed by aligning its depth to a keyframe's near by or to the last tracked
    /// frame's (point-to-plane ICP), for at most this long after the last frame tied to the
    /// map (tracked by features, or aligned to a keyframe's depth): drift grows while nothing
    /// anchors the pose to the map; 0 off.
    double depth_tracking_max_s = 10.0;
    /// A depth pose is believed only when this share of the frame's depth agrees with the
    /// surface it was aligned to (within 5 cm, normals within 30 degrees), ...
    double depth_min_overlap = 0.6;
    double depth_max_rmse = 0.015;  ///< ... the fit's point-to-plane RMSE is at most this (m), ...
    /// ... and the scene pins every direction of motion: the weakest eigenvalue of the fit's
    /// information per point (a blank wall lets the camera slide along it: ~0).
    double depth_min_constraint = 0.01;
    uint32_t seed = 42;

    void validate() const;
};

}  // namespace semnav
