#pragma once
#include <opencv2/core.hpp>
#include <vector>

#include "semnav/features/orb_config.hpp"

namespace semnav {

/// The extractor's image pyramid: level l is the image shrunk by scale_factor^l, each level
/// resized from the one below with OpenCV's bit-exact bilinear filter, which is the pyramid
/// OpenCV's ORB computes descriptors on (so ours differ from its only by the blur's rounding,
/// see blur_levels); one bilinear step of 3.6x from level 0 to level 7 would alias. Level 0
/// shares the input's pixels.
/// Buffers are kept between frames of one size, so a running tracker allocates nothing.
void build_pyramid(const cv::Mat& gray, const ScalePyramid& scales, std::vector<cv::Mat>& levels);

/// ORB smooths before the binary tests (7x7 Gaussian, sigma 2, reflected border, as
/// OpenCV's ORB); into reused buffers, only the levels with `needed[l]` set. OpenCV's
/// fixed-point Gaussian, where its ORB gets the floating-point one (it blurs a region of a
/// padded image): 0.2 ms faster a frame, ~2 % of pixels one grey level apart.
void blur_levels(const std::vector<cv::Mat>& levels, const std::vector<bool>& needed,
                 std::vector<cv::Mat>& blurred);

}  // namespace semnav
