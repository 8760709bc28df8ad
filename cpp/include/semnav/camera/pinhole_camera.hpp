#pragma once
#include <array>
#include <cmath>
#include <vector>

#include "semnav/core/se3.hpp"

namespace semnav {

/// Pinhole RGB-D camera with OpenCV radial-tangential distortion (k1 k2 p1 p2 k3).
/// Keypoints are undistorted once at extraction; everything downstream is ideal pinhole.
struct PinholeCamera {
    int width = 640;
    int height = 480;
    double fx = 525.0, fy = 525.0, cx = 319.5, cy = 239.5;
    std::array<double, 5> distortion{0, 0, 0, 0, 0};
    /// Virtual stereo baseline (m) used to turn a depth into a right-image coordinate, as
    /// ORB-SLAM does for RGB-D; ~8 cm for Kinect-like sensors.
    double baseline = 0.08;
    /// Depth noise as the sensor's sigma_z / z^2 (1/m; Kinect ~0.0014, Khoshelham 2012; a
    /// stereo camera sigma_d / (f b): 0.0025 at 0.08 px, f = 640 px, b = 5 cm). It is a constant noise on the
    /// disparity bf / z: sigma = bf * depth_noise pixels, which weighs the depth residual of
    /// pose optimisation and BA. 0: ORB-SLAM's virtual right-image residual, whitened like a
    /// keypoint (about a pixel: ten times what RGB-D depth gives), under which turning on the
    /// spot drifts 8-23 cm (benchmarks/head_turns.py); the default 0.0025 with a spread of 3
    /// keeps it within 6 cm, as accurate on redkitchen threaded (README, "How much depth").
    double depth_noise = 0.0025;
    /// With depth_noise: how much of a keypoint's depth spread (the range of depths in its 5x5
    /// neighbourhood) counts as depth noise as well, sigma_z^2 = (depth_noise z^2)^2 +
    /// (depth_spread_noise spread)^2. Near a depth edge the reading may come from either side
    /// (depth resampled into colour, or not registered exactly); on a flat surface it is 0.
    double depth_spread_noise = 3.0;

    /// No RGB-D sensor comes near this; larger sizes are typos (and overflow pixel counts).
    static constexpr int kMaxImageSide = 16384;

    /// Checks the values are usable; throws InputError naming the bad field.
    void validate() const;
    bool has_distortion() const;
    double bf() const { return baseline * fx; }
    /// Sigma of the disparity bf / z in pixels of a keypoint at depth z (m) with depth spread
    /// `spread` (m); 0 without a depth noise model.
    double disparity_sigma(double z, double spread) const {
        if (!(depth_noise > 0) || !(z > 0)) return 0.0;
        const double sigma_z = std::hypot(depth_noise * z * z, depth_spread_noise * spread);
        return bf() * sigma_z / (z * z);
    }

    Vec2 project(const Vec3& p_c) const { return {fx * p_c.x() / p_c.z() + cx, fy * p_c.y() / p_c.z() + cy}; }
    Vec3 unproject(double u, double v, double depth) const {
        return {(u - cx) / fx * depth, (v - cy) / fy * depth, depth};
    }
    bool in_image(const Vec2& uv, double border = 0.0) const {
        return uv.x() >= border && uv.y() >= border && uv.x() < width - border &&
               uv.y() < height - border;
    }

    /// Where a camera-frame point lands in the raw (distorted) image, e.g. to read the depth
    /// image there; false behind the camera or far outside the view, where the distortion
    /// polynomial can fold a point back into the image.
    bool raw_pixel(const Vec3& p_c, Vec2& uv) const;
    /// Undistorts pixel coordinates (in place). No-op without distortion.
    void undistort(std::vector<Vec2>& pixels) const;
    /// The OpenCV distortion model applied to ideal normalised coordinates.
    Vec2 distort_normalized(const Vec2& x) const;

private:
    void check_undistortion() const;
};

}  // namespace semnav
