#pragma once
#include <opencv2/core.hpp>
#include <string>

namespace semnav {

/// Reads a colour image as 8-bit RGB. Throws InputError naming the file when it is missing,
/// corrupt or not a colour image.
cv::Mat read_rgb(const std::string& path);
/// Reads a depth image exactly as stored: 16-bit unsigned (CV_16UC1) or 32-bit float.
/// Throws InputError naming the file when it is missing, corrupt or of another type.
cv::Mat read_depth_raw(const std::string& path);

}  // namespace semnav
