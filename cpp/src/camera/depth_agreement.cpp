#include "semnav/camera/depth_agreement.hpp"

#include <cmath>

namespace semnav {

DepthAgreement depth_agreement(const CoarseDepth& depth, const SE3& T_c_w, const std::vector<Vec3>& points_w,
                               double min_depth, double max_depth) {
    DepthAgreement agreement;
    const cv::Mat& depth_m = depth.depth_m;
    if (depth_m.empty() || depth_m.type() != CV_32FC1) return agreement;
    for (const Vec3& p_w : points_w) {
        const Vec3 p_c = T_c_w * p_w;
        const double z = p_c.z();
        if (!(z >= min_depth && z <= max_depth)) continue;
        Vec2 uv;  // the depth image is raw (distorted), like the colour image it is registered to
        if (!depth.camera.raw_pixel(p_c, uv)) continue;
        const long u = std::lround(uv.x()), v = std::lround(uv.y());
        if (u < 0 || v < 0 || u >= depth_m.cols || v >= depth_m.rows) continue;
        const double d = depth_m.at<float>(static_cast<int>(v), static_cast<int>(u));
        if (!(d > 0) || !std::isfinite(d)) continue;
        const double tolerance = agreement_tolerance(z);
        if (std::abs(d - z) <= tolerance) ++agreement.confirmed;
        else if (d > z + tolerance) ++agreement.seen_through;
        else ++agreement.occluded;
    }
    return agreement;
}

CoarseDepth CoarseDepth::sample(const cv::Mat& depth_m, const PinholeCamera& camera, int factor) {
    CoarseDepth out;
    out.camera = camera;
    if (depth_m.empty() || depth_m.type() != CV_32FC1 || factor < 1) return out;
    const int cols = depth_m.cols / factor, rows = depth_m.rows / factor;
    out.depth_m.create(rows, cols, CV_32FC1);
    // The block's centre pixel: a reading, not a mix of both sides of an edge.
    for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c)
            out.depth_m.at<float>(r, c) = depth_m.at<float>(r * factor + factor / 2, c * factor + factor / 2);
    PinholeCamera& scaled = out.camera;
    scaled.width = cols;
    scaled.height = rows;
    scaled.fx /= factor;
    scaled.fy /= factor;
    // Block c holds pixels [c, c + 1) * factor: pixel u lands at u / factor - 0.5, which
    // rounds to its block.
    scaled.cx = scaled.cx / factor - 0.5;
    scaled.cy = scaled.cy / factor - 0.5;
    return out;
}

}  // namespace semnav
