#include "semnav/map/frame_features.hpp"

#include <algorithm>
#include <cmath>

#include "semnav/core/chi2.hpp"
#include "semnav/core/error.hpp"

namespace semnav {
namespace {

float sample_depth(const cv::Mat& depth, float x, float y, const DepthConfig& cfg, float& spread) {
    spread = 0.0f;
    const int u = cvRound(x), v = cvRound(y);
    if (u < 2 || v < 2 || u >= depth.cols - 2 || v >= depth.rows - 2) return 0.0f;
    const float center = depth.at<float>(v, u);
    if (!(center >= cfg.min_depth && center <= cfg.max_depth)) return 0.0f;
    float lo = center, hi = center;
    for (int dv = -2; dv <= 2; ++dv) {
        const float* row = depth.ptr<float>(v + dv);
        for (int du = -2; du <= 2; ++du) {
            const float d = row[u + du];
            if (!(d > 0.0f)) continue;  // holes next to a valid centre are common, not edges
            lo = std::min(lo, d);
            hi = std::max(hi, d);
        }
    }
    if (hi - lo > cfg.edge_tolerance + 0.03 * center) return 0.0f;
    spread = hi - lo;
    return center;
}

}  // namespace

std::vector<int> FrameFeatures::in_area(double u, double v, double radius, int min_level,
                                        int max_level) const {
    std::vector<int> out;
    const int c0 = std::max(0, static_cast<int>(std::floor((u - radius) * grid_scale_x)));
    const int c1 = std::min(kGridCols - 1, static_cast<int>(std::floor((u + radius) * grid_scale_x)));
    const int r0 = std::max(0, static_cast<int>(std::floor((v - radius) * grid_scale_y)));
    const int r1 = std::min(kGridRows - 1, static_cast<int>(std::floor((v + radius) * grid_scale_y)));
    if (c0 > c1 || r0 > r1) return out;
    const double r2 = radius * radius;
    for (int r = r0; r <= r1; ++r) {
        for (int c = c0; c <= c1; ++c) {
            for (int index : grid[r * kGridCols + c]) {
                const cv::KeyPoint& kp = keypoints[index];
                if (min_level >= 0 && kp.octave < min_level) continue;
                if (max_level >= 0 && kp.octave > max_level) continue;
                const double dx = kp.pt.x - u, dy = kp.pt.y - v;
                if (dx * dx + dy * dy <= r2) out.push_back(index);
            }
        }
    }
    return out;
}

bool FrameFeatures::reprojection_consistent(size_t i, const Vec2& uv, double predicted_u_right,
                                            const ScalePyramid& pyramid) const {
    const cv::KeyPoint& kp = keypoints[i];
    const double ex = uv.x() - kp.pt.x, ey = uv.y() - kp.pt.y;
    double chi2 = ex * ex + ey * ey;
    const bool stereo = u_right[i] >= 0;
    if (stereo) chi2 += (predicted_u_right - u_right[i]) * (predicted_u_right - u_right[i]);
    return chi2 * pyramid.inv_sigma2[kp.octave] <= (stereo ? kChi2Stereo : kChi2Mono);
}

std::shared_ptr<const FrameFeatures> FrameFeatures::build(const cv::Mat& gray, const cv::Mat& depth_m,
                                                          const PinholeCamera& camera,
                                                          OrbExtractor& extractor,
                                                          const DepthConfig& depth_config) {
    if (gray.cols != camera.width || gray.rows != camera.height)
        throw InputError("image is " + std::to_string(gray.cols) + "x" + std::to_string(gray.rows) +
                         " but the camera is " + std::to_string(camera.width) + "x" +
                         std::to_string(camera.height));
    if (depth_m.type() != CV_32FC1 || depth_m.size() != gray.size())
        throw InputError("depth must be float32 metres with the size of the colour image");

    auto f = std::make_shared<FrameFeatures>();
    extractor.extract(gray, f->keypoints, f->descriptors);
    const size_t n = f->keypoints.size();
    f->depth.resize(n);
    f->u_right.resize(n);
    f->depth_spread.assign(n, 0.0f);
    // Depth is registered to the raw (distorted) colour pixels, so sample before undistorting.
    const double bx = depth_config.border_fraction * camera.width;
    const double by = depth_config.border_fraction * camera.height;
    for (size_t i = 0; i < n; ++i) {
        const double x = f->keypoints[i].pt.x, y = f->keypoints[i].pt.y;
        const bool inside = x >= bx && y >= by && x < camera.width - bx && y < camera.height - by;
        f->depth[i] = inside ? sample_depth(depth_m, static_cast<float>(x), static_cast<float>(y), depth_config,
                                            f->depth_spread[i])
                             : 0.0f;
    }
    f->raw_pixels.resize(n);
    for (size_t i = 0; i < n; ++i) f->raw_pixels[i] = f->keypoints[i].pt;
    if (camera.has_distortion()) {
        std::vector<Vec2> pixels(n);
        for (size_t i = 0; i < n; ++i) pixels[i] = Vec2(f->keypoints[i].pt.x, f->keypoints[i].pt.y);
        camera.undistort(pixels);
        for (size_t i = 0; i < n; ++i) f->keypoints[i].pt = cv::Point2f(pixels[i].x(), pixels[i].y());
    }
    for (size_t i = 0; i < n; ++i)
        f->u_right[i] = f->depth[i] > 0 ? static_cast<float>(f->keypoints[i].pt.x - camera.bf() / f->depth[i]) : -1.0f;

    f->assign_grid(camera);
    return f;
}

void FrameFeatures::assign_grid(const PinholeCamera& camera) {
    grid.assign(kGridCols * kGridRows, {});
    grid_scale_x = kGridCols / static_cast<double>(camera.width);
    grid_scale_y = kGridRows / static_cast<double>(camera.height);
    for (size_t i = 0; i < keypoints.size(); ++i) {
        const int c = static_cast<int>(keypoints[i].pt.x * grid_scale_x);
        const int r = static_cast<int>(keypoints[i].pt.y * grid_scale_y);
        if (c < 0 || r < 0 || c >= kGridCols || r >= kGridRows) continue;  // undistorted outside
        grid[r * kGridCols + c].push_back(static_cast<int>(i));
    }
}

}  // namespace semnav
