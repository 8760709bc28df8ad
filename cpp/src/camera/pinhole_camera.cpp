#include "semnav/camera/pinhole_camera.hpp"

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <string>

#include "semnav/core/error.hpp"

namespace semnav {

void PinholeCamera::validate() const {
    auto fail = [](const std::string& what) { throw InputError("camera: " + what); };
    if (width <= 0 || height <= 0) fail("width and height must be positive");
    if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy))
        fail("fx and fy must be positive and finite");
    if (!std::isfinite(cx) || !std::isfinite(cy)) fail("cx and cy must be finite");
    for (double d : distortion)
        if (!std::isfinite(d)) fail("distortion coefficients must be finite");
    if (!(baseline > 0)) fail("baseline must be positive");
}

bool PinholeCamera::has_distortion() const {
    for (double d : distortion)
        if (d != 0.0) return true;
    return false;
}

void PinholeCamera::undistort(std::vector<Vec2>& pixels) const {
    if (!has_distortion() || pixels.empty()) return;
    std::vector<cv::Point2f> in(pixels.size()), out;
    for (size_t i = 0; i < pixels.size(); ++i) in[i] = cv::Point2f(pixels[i].x(), pixels[i].y());
    const cv::Matx33d K(fx, 0, cx, 0, fy, cy, 0, 0, 1);
    const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(distortion.data()));
    cv::undistortPoints(in, out, K, dist, cv::noArray(), K);
    for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = Vec2(out[i].x, out[i].y);
}

}  // namespace semnav
