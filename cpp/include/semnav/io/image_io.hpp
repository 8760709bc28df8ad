#pragma once
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace semnav {

/// No image semnav reads is larger; a bigger file is refused before it is read.
constexpr uint64_t kMaxImageFileBytes = 256ull << 20;
/// Nor has more pixels: the header is checked before decoding, so a small file that claims
/// a huge image cannot take gigabytes of memory.
constexpr uint64_t kMaxImagePixels = 64ull << 20;

/// The bytes of a regular file of at most kMaxImageFileBytes. Throws InputError naming the
/// file when it is missing, empty, too large or not a regular file (a FIFO would block).
std::vector<uint8_t> read_image_file(const std::string& path);

/// Reads a colour image as 8-bit RGB. Throws InputError naming the file when it is missing,
/// corrupt or truncated (any JPEG decoder warning counts), or not a colour image. Nothing
/// is printed by the decoders.
cv::Mat read_rgb(const std::string& path);
/// Reads a depth image exactly as stored: 16-bit unsigned (CV_16UC1) or 32-bit float.
/// Throws InputError naming the file when it is missing, corrupt or of another type.
cv::Mat read_depth_raw(const std::string& path);

}  // namespace semnav
