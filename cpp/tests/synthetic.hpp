#pragma once
// Synthetic scenes with known answers for the unit tests.
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "semnav/camera/pinhole_camera.hpp"

namespace semnav::test {

/// A grey texture of random blobs and edges: plenty of corners at every scale.
inline cv::Mat make_texture(int width, int height, uint32_t seed) {
    std::mt19937 rng(seed);
    cv::Mat tex(height, width, CV_8UC1, cv::Scalar(128));
    std::uniform_int_distribution<int> x(0, width - 1), y(0, height - 1), r(3, 18), g(0, 255);
    for (int i = 0; i < width * height / 300; ++i) {
        const cv::Point c(x(rng), y(rng));
        if (i % 3 == 0)
            cv::rectangle(tex, c, c + cv::Point(r(rng), r(rng)), cv::Scalar(g(rng)), cv::FILLED);
        else
            cv::circle(tex, c, r(rng), cv::Scalar(g(rng)), cv::FILLED);
    }
    cv::GaussianBlur(tex, tex, cv::Size(3, 3), 0.8);
    return tex;
}

inline PinholeCamera test_camera() {
    PinholeCamera cam;
    cam.width = 640;
    cam.height = 480;
    cam.fx = cam.fy = 525.0;
    cam.cx = 319.5;
    cam.cy = 239.5;
    return cam;
}

/// Renders the world plane z = plane_z, textured with `texture` at `pixels_per_metre`
/// centred on the origin, seen from T_c_w. Fills an RGB image and the depth in metres.
inline void render_plane(const cv::Mat& texture, double pixels_per_metre, double plane_z,
                         const PinholeCamera& cam, const SE3& T_c_w, cv::Mat& rgb, cv::Mat& depth) {
    cv::Mat map_x(cam.height, cam.width, CV_32F), map_y(cam.height, cam.width, CV_32F);
    depth.create(cam.height, cam.width, CV_32F);
    const SE3 T_w_c = T_c_w.inverse();
    const Vec3 origin = T_w_c.translation();
    for (int v = 0; v < cam.height; ++v) {
        for (int u = 0; u < cam.width; ++u) {
            const Vec3 ray = T_w_c.linear() * Vec3((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
            const double s = (plane_z - origin.z()) / ray.z();  // depth along the optical axis
            const Vec3 p = origin + s * ray;
            map_x.at<float>(v, u) = static_cast<float>(p.x() * pixels_per_metre + texture.cols / 2.0);
            map_y.at<float>(v, u) = static_cast<float>(p.y() * pixels_per_metre + texture.rows / 2.0);
            depth.at<float>(v, u) = s > 0 ? static_cast<float>(s) : 0.0f;
        }
    }
    cv::Mat gray;
    cv::remap(texture, gray, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(128));
    cv::cvtColor(gray, rgb, cv::COLOR_GRAY2RGB);
}

}  // namespace semnav::test
