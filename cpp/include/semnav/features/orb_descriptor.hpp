#pragma once
#include <array>
#include <opencv2/core.hpp>
#include <vector>

namespace semnav {

/// The 256 point-pair tests of rBRIEF (Rublee et al., ICCV 2011), in pixels around the
/// keypoint, as OpenCV's ORB uses them.
struct OrbPattern {
    /// x and y of the 512 test points; the pair of bit i is points 2i and 2i+1 and the bit is
    /// set when the first is darker. Floats, because the rotation is computed in float.
    std::array<float, 512> x{}, y{};

    /// The pattern of the OpenCV we link, read from it once per process (~20 ms, see the .cpp)
    /// and checked: descriptors computed with it equal cv::ORB's on a test image at every
    /// angle (bit for bit with Debian's OpenCV; up to 0.5 % of bits may differ elsewhere,
    /// where a build blurs a pixel differently). Throws std::runtime_error naming what failed.
    /// Thread-safe.
    static const OrbPattern& opencv();
};

/// Orientation by the intensity centroid (Rosin; ORB eq. 2-3): the angle in degrees of the
/// moment vector (m10, m01) over the circular patch of radius 15 around integer pixel
/// (x, y). The patch must lie inside the image (16 px margin). Bit-identical to OpenCV's.
float intensity_centroid_angle(const cv::Mat& image, int x, int y);

/// A level blurred exactly as OpenCV's ORB blurs it (7x7 Gaussian, sigma 2, reflected border,
/// computed as a region of a padded image, for which OpenCV takes its floating-point Gaussian;
/// its fixed-point one, which blur_levels uses, differs by 1 in ~2 % of pixels).
cv::Mat blur_as_opencv_orb(const cv::Mat& image);

/// rBRIEF descriptors on a blurred pyramid level: for each keypoint (integer level
/// pixel, angle in degrees) the pattern is rotated by the angle, rounded to pixels, and the
/// 256 pairs compared. Writes 32 bytes per keypoint into consecutive rows of `out` from `row`.
/// Keypoints need 19 px of margin. Bit-identical to cv::ORB::compute on the same blurred level.
void compute_orb_descriptors(const cv::Mat& blurred, const std::vector<cv::Point>& pixels,
                             const std::vector<float>& angles_deg, const OrbPattern& pattern,
                             cv::Mat& out, int row);

}  // namespace semnav
