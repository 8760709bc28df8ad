#include "semnav/camera/depth_agreement.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace semnav {

DepthAgreement depth_agreement(const CoarseDepth& depth, const SE3& T_c_w, const std::vector<Vec3>& points_w,
                               double min_depth, double max_depth) {
    DepthAgreement agreement;
    if (depth.empty()) return agreement;
    const cv::Mat& nearest = depth.nearest_m;
    const cv::Mat& farthest = depth.farthest_m;
    for (const Vec3& p_w : points_w) {
        const Vec3 p_c = T_c_w * p_w;
        const double z = p_c.z();
        if (!(z >= min_depth && z <= max_depth)) continue;
        Vec2 uv;  // the depth image is raw (distorted), like the colour image it is registered to
        if (!depth.camera.raw_pixel(p_c, uv)) continue;
        const long u = std::lround(uv.x()), v = std::lround(uv.y());
        if (u < 0 || v < 0 || u >= nearest.cols || v >= nearest.rows) continue;
        const double near = nearest.at<float>(static_cast<int>(v), static_cast<int>(u));
        if (!(near > 0)) continue;
        const double far = farthest.at<float>(static_cast<int>(v), static_cast<int>(u));
        const double tolerance = agreement_tolerance(z);
        if (near > z + tolerance) ++agreement.seen_through;
        else if (far >= z - tolerance) ++agreement.confirmed;
        else ++agreement.occluded;
    }
    return agreement;
}

CoarseDepth CoarseDepth::sample(const cv::Mat& depth_m, const PinholeCamera& camera, int factor) {
    CoarseDepth out;
    out.camera = camera;
    if (depth_m.empty() || depth_m.type() != CV_32FC1 || factor < 1) return out;
    const int cols = depth_m.cols / factor, rows = depth_m.rows / factor;
    out.nearest_m.create(rows, cols, CV_32FC1);
    out.farthest_m.create(rows, cols, CV_32FC1);
    for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c) {
            float near = std::numeric_limits<float>::infinity(), far = 0;
            for (int y = r * factor; y < (r + 1) * factor; ++y) {
                const float* row = depth_m.ptr<float>(y);
                for (int x = c * factor; x < (c + 1) * factor; ++x)
                    if (row[x] > 0 && std::isfinite(row[x])) {
                        near = std::min(near, row[x]);
                        far = std::max(far, row[x]);
                    }
            }
            out.nearest_m.at<float>(r, c) = far > 0 ? near : 0.0f;
            out.farthest_m.at<float>(r, c) = far;
        }
    PinholeCamera& scaled = out.camera;
    scaled.width = cols;
    scaled.height = rows;
    scaled.fx /= factor;
    scaled.fy /= factor;
    // Pixel centres are whole numbers: block c spans [c f - 0.5, (c + 1) f - 0.5) and its
    // centre c f + (f - 1) / 2 maps to c.
    scaled.cx = (scaled.cx + 0.5) / factor - 0.5;
    scaled.cy = (scaled.cy + 0.5) / factor - 0.5;
    return out;
}

}  // namespace semnav
