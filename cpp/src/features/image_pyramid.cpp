#include "semnav/features/image_pyramid.hpp"

#include <opencv2/imgproc.hpp>

namespace semnav {

void build_pyramid(const cv::Mat& gray, const ScalePyramid& scales, std::vector<cv::Mat>& levels) {
    levels.resize(scales.levels());
    levels[0] = gray;
    for (int level = 1; level < scales.levels(); ++level) {
        const double s = scales.scale[level];
        const cv::Size size(cvRound(gray.cols / s), cvRound(gray.rows / s));
        cv::resize(levels[level - 1], levels[level], size, 0, 0, cv::INTER_LINEAR_EXACT);  // reuses a same-size buffer
    }
}

void blur_levels(const std::vector<cv::Mat>& levels, const std::vector<bool>& needed,
                 std::vector<cv::Mat>& blurred) {
    blurred.resize(levels.size());
    for (size_t level = 0; level < levels.size(); ++level)
        if (needed[level])
            cv::GaussianBlur(levels[level], blurred[level], cv::Size(7, 7), 2, 2, cv::BORDER_REFLECT_101);
}

}  // namespace semnav
