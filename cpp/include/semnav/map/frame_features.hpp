#pragma once
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "semnav/camera/pinhole_camera.hpp"
#include "semnav/features/orb_extractor.hpp"

namespace semnav {

/// Depth sampling rules for keypoints of an RGB-D frame.
struct DepthConfig {
    double min_depth = 0.2;   ///< metres; closer readings are sensor noise
    double max_depth = 6.0;   ///< metres; farther readings are too noisy to use
    /// A keypoint whose 5x5 depth neighbourhood spans more than this (plus 3% of its depth)
    /// lies on a depth edge; where colour and depth are not registered exactly (7-Scenes) its
    /// depth may belong to the other side, so it is used as a 2D observation only.
    double edge_tolerance = 0.05;
    /// Depth is not used within this fraction of the image border, where colour/depth
    /// registration errors and lens effects are largest (7-Scenes: measured 6.0 -> 5.2 cm ATE
    /// on redkitchen). Such keypoints still constrain the pose as 2D observations.
    double border_fraction = 0.1;
    /// Beyond this the central window with depth is under 40% of each side: too little to track.
    static constexpr double kMaxBorderFraction = 0.3;
};

/// Immutable per-image features shared by a Frame and the KeyFrame made from it:
/// undistorted keypoints, descriptors, metric depth, and a grid for radius queries.
struct FrameFeatures {
    std::vector<cv::KeyPoint> keypoints;  ///< undistorted, level-0 pixel coordinates
    /// Where each keypoint is in the image as captured (distorted): per-pixel images of the
    /// frame (segmentation labels) are read here, not at the undistorted coordinates.
    std::vector<cv::Point2f> raw_pixels;
    cv::Mat descriptors;                  ///< N x 32, CV_8U
    std::vector<float> depth;             ///< metres, 0 where unknown
    std::vector<float> u_right;           ///< virtual right-camera u (ORB-SLAM RGB-D), <0 unknown
    /// Range of the valid depths in the keypoint's 5x5 neighbourhood (m), 0 without depth:
    /// how far the reading may be from the surface the keypoint is on (near a depth edge).
    std::vector<float> depth_spread;

    /// Sigma of keypoint i's disparity under the camera's depth noise model (0: none).
    double disparity_sigma(size_t i, const PinholeCamera& camera) const {
        return camera.disparity_sigma(depth[i], i < depth_spread.size() ? depth_spread[i] : 0.0);
    }

    static constexpr int kGridCols = 64;
    static constexpr int kGridRows = 48;
    std::vector<std::vector<int>> grid;  ///< kGridCols * kGridRows cells of keypoint indices
    double grid_scale_x = 0, grid_scale_y = 0;

    size_t size() const { return keypoints.size(); }
    const uint8_t* descriptor(size_t i) const { return descriptors.ptr<uint8_t>(static_cast<int>(i)); }

    /// Indices of keypoints within `radius` of (u, v) whose level is in [min_level, max_level]
    /// (negative: no bound).
    std::vector<int> in_area(double u, double v, double radius, int min_level = -1,
                             int max_level = -1) const;

    /// Whether a predicted projection `uv` (and virtual right coordinate) agrees with keypoint
    /// `i` within the 95% chi-square bound of its level: 3 dof with depth, 2 without.
    bool reprojection_consistent(size_t i, const Vec2& uv, double predicted_u_right,
                                 const ScalePyramid& pyramid) const;

    /// Fills `grid` from the keypoints (after building, or loading a saved map).
    void assign_grid(const PinholeCamera& camera);

    /// Extracts ORB from `gray`, undistorts, samples `depth_m` (CV_32F metres, same size).
    static std::shared_ptr<const FrameFeatures> build(const cv::Mat& gray, const cv::Mat& depth_m,
                                                      const PinholeCamera& camera,
                                                      OrbExtractor& extractor,
                                                      const DepthConfig& depth_config);
};

}  // namespace semnav
