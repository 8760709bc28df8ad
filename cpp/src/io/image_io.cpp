#include "semnav/io/image_io.hpp"

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "semnav/core/error.hpp"

namespace semnav {
namespace {
void require_file(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    if (!f) throw InputError(path + ": file not found or unreadable");
}
}  // namespace

cv::Mat read_rgb(const std::string& path) {
    require_file(path);
    cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED);
    if (image.empty()) throw InputError(path + ": not a readable image (corrupt or truncated?)");
    if (image.depth() != CV_8U) throw InputError(path + ": colour image must be 8-bit per channel");
    cv::Mat rgb;
    switch (image.channels()) {
        case 3: cv::cvtColor(image, rgb, cv::COLOR_BGR2RGB); break;
        case 4: cv::cvtColor(image, rgb, cv::COLOR_BGRA2RGB); break;
        default: throw InputError(path + ": colour image has " + std::to_string(image.channels()) + " channel(s), expected 3");
    }
    return rgb;
}

cv::Mat read_depth_raw(const std::string& path) {
    require_file(path);
    cv::Mat depth = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
    if (depth.empty()) throw InputError(path + ": not a readable image (corrupt or truncated?)");
    if (depth.channels() != 1)
        throw InputError(path + ": depth must have one channel, found " + std::to_string(depth.channels()));
    if (depth.type() != CV_16UC1 && depth.type() != CV_32FC1)
        throw InputError(path + ": depth must be 16-bit unsigned or 32-bit float, found 8-bit");
    return depth;
}

}  // namespace semnav
