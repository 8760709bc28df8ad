#include "semnav/camera/pinhole_camera.hpp"

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <string>

#include "semnav/core/error.hpp"

namespace semnav {

void PinholeCamera::validate() const {
    auto fail = [](const std::string& what) { throw InputError("camera: " + what); };
    if (width <= 0 || height <= 0 || width > kMaxImageSide || height > kMaxImageSide)
        fail("width and height must be in [1, " + std::to_string(kMaxImageSide) + "]");
    if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy))
        fail("fx and fy must be positive and finite");
    if (!std::isfinite(cx) || !std::isfinite(cy)) fail("cx and cy must be finite");
    for (double d : distortion)
        if (!std::isfinite(d)) fail("distortion coefficients must be finite");
    if (!(baseline > 0) || !std::isfinite(baseline)) fail("baseline must be positive and finite");
    if (!(depth_noise >= 0 && depth_noise < 1)) fail("depth_noise must be in [0, 1) (sigma_z / z^2, 1/m)");
    if (!(depth_spread_noise >= 0 && depth_spread_noise <= 10))
        fail("depth_spread_noise must be in [0, 10] (sigma_z per metre of depth spread)");
    if (!(cx >= 0 && cx < width && cy >= 0 && cy < height))
        fail("principal point (cx " + std::to_string(cx) + ", cy " + std::to_string(cy) + ") must lie inside the " +
             std::to_string(width) + "x" + std::to_string(height) + " image");
    if (has_distortion()) check_undistortion();
}

Vec2 PinholeCamera::distort_normalized(const Vec2& x) const {
    const double k1 = distortion[0], k2 = distortion[1], p1 = distortion[2], p2 = distortion[3], k3 = distortion[4];
    const double r2 = x.squaredNorm();
    const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
    return {x.x() * radial + 2 * p1 * x.x() * x.y() + p2 * (r2 + 2 * x.x() * x.x()),
            x.y() * radial + p1 * (r2 + 2 * x.y() * x.y()) + 2 * p2 * x.x() * x.y()};
}

bool PinholeCamera::raw_pixel(const Vec3& p_c, Vec2& uv) const {
    if (!(p_c.z() > 1e-3)) return false;
    uv = project(p_c);
    if (!(std::abs(uv.x() - cx) < width && std::abs(uv.y() - cy) < height)) return false;
    if (has_distortion()) {
        const Vec2 d = distort_normalized({p_c.x() / p_c.z(), p_c.y() / p_c.z()});
        uv = {fx * d.x() + cx, fy * d.y() + cy};
    }
    return true;
}

// Undistortion must be a one-to-one map over the image, or keypoints land at wrong rays with
// no error: sample the image's rows and columns, undistort with the same routine tracking
// uses, and require that re-distorting gives the pixel back and that order along each row and
// column is kept (a fold in the distortion model reverses it).
void PinholeCamera::check_undistortion() const {
    constexpr int kSamples = 17;
    std::vector<Vec2> pixels;
    for (int j = 0; j < kSamples; ++j)
        for (int i = 0; i < kSamples; ++i)
            pixels.emplace_back((width - 1.0) * i / (kSamples - 1), (height - 1.0) * j / (kSamples - 1));
    std::vector<Vec2> ideal = pixels;
    undistort(ideal);
    double worst = 0;
    for (size_t k = 0; k < pixels.size(); ++k) {
        const Vec2 x((ideal[k].x() - cx) / fx, (ideal[k].y() - cy) / fy);
        const Vec2 d = distort_normalized(x);
        const Vec2 back(fx * d.x() + cx, fy * d.y() + cy);
        const double error = (back - pixels[k]).norm();
        worst = std::isfinite(error) ? std::max(worst, error) : 1e9;
    }
    bool ordered = true;
    for (int j = 0; j < kSamples; ++j)
        for (int i = 1; i < kSamples; ++i) {
            ordered &= ideal[j * kSamples + i].x() > ideal[j * kSamples + i - 1].x();
            ordered &= ideal[i * kSamples + j].y() > ideal[(i - 1) * kSamples + j].y();
        }
    if (worst > 0.5 || !ordered)
        throw InputError("camera: distortion [" + std::to_string(distortion[0]) + ", " + std::to_string(distortion[1]) +
                         ", " + std::to_string(distortion[2]) + ", " + std::to_string(distortion[3]) + ", " +
                         std::to_string(distortion[4]) +
                         "] cannot be undone over the image (undistortion " +
                         (ordered ? "misses pixels by up to " + std::to_string(worst) + " px" : "folds the image") +
                         "); check the coefficients and their order k1 k2 p1 p2 k3");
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
