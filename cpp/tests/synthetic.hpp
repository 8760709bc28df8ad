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

/// A box room (x -2..2, y -1.5..1.5 with the floor at y = 1.5, z -2..2.5) with five pieces of
/// furniture (benchmarks/synthetic_room.py's lights-off room), every surface textured with its
/// own part of `texture` at 400 texels a metre, seen from T_c_w: colour and the depth along the
/// optical axis in metres. Depth alone constrains the pose in every view direction.
inline void render_room(const cv::Mat& texture, const PinholeCamera& cam, const SE3& T_c_w, cv::Mat& rgb,
                        cv::Mat& depth) {
    struct Box {
        Vec3 lo, hi;
    };
    static const Box room{{-2.0, -1.5, -2.0}, {2.0, 1.5, 2.5}};
    static const Box furniture[] = {{{-1.2, 0.75, 1.0}, {-0.2, 1.5, 1.8}}, {{0.6, 0.0, 1.2}, {1.4, 1.5, 1.6}},
                                    {{0.3, 0.7, -1.6}, {1.2, 1.5, -0.9}},  {{1.0, 0.9, 0.3}, {1.9, 1.5, 0.9}},
                                    {{-1.9, 0.5, -0.3}, {-1.5, 1.5, 0.5}}};
    constexpr double kTexelsPerMetre = 400.0;
    cv::Mat map_x(cam.height, cam.width, CV_32F), map_y(cam.height, cam.width, CV_32F);
    depth.create(cam.height, cam.width, CV_32F);
    const SE3 T_w_c = T_c_w.inverse();
    const Vec3 o = T_w_c.translation();
    for (int v = 0; v < cam.height; ++v) {
        for (int u = 0; u < cam.width; ++u) {
            const Vec3 d = T_w_c.linear() * Vec3((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
            // Inside the room: the nearest wall the ray leaves by.
            double nearest = 1e9;
            int axis = 0, surface = 0;
            for (int a = 0; a < 3; ++a) {
                if (std::abs(d[a]) < 1e-12) continue;
                const double t = ((d[a] > 0 ? room.hi[a] : room.lo[a]) - o[a]) / d[a];
                if (t > 0 && t < nearest) nearest = t, axis = a, surface = 2 * a + (d[a] > 0);
            }
            // Furniture: the face the ray enters by (slabs).
            for (int k = 0; k < 5; ++k) {
                double enter = -1e9, leave = 1e9;
                int entered = 0;
                for (int a = 0; a < 3; ++a) {
                    if (std::abs(d[a]) < 1e-12) {
                        if (o[a] < furniture[k].lo[a] || o[a] > furniture[k].hi[a]) enter = 1e9;
                        continue;
                    }
                    double t0 = (furniture[k].lo[a] - o[a]) / d[a], t1 = (furniture[k].hi[a] - o[a]) / d[a];
                    if (t0 > t1) std::swap(t0, t1);
                    if (t0 > enter) enter = t0, entered = a;
                    leave = std::min(leave, t1);
                }
                if (enter <= leave && enter > 0 && enter < nearest) nearest = enter, axis = entered, surface = 6 + k;
            }
            const Vec3 p = o + nearest * d;
            const int ua = (axis + 1) % 3, va = (axis + 2) % 3;
            // Each surface its own part of the texture, so no two look alike.
            map_x.at<float>(v, u) = static_cast<float>(
                std::fmod(p[ua] * kTexelsPerMetre + 397.0 * surface + 1e5, static_cast<double>(texture.cols)));
            map_y.at<float>(v, u) = static_cast<float>(
                std::fmod(p[va] * kTexelsPerMetre + 263.0 * surface + 1e5, static_cast<double>(texture.rows)));
            depth.at<float>(v, u) = static_cast<float>(nearest);  // rays have z = 1 in the camera
        }
    }
    cv::Mat gray;
    cv::remap(texture, gray, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_WRAP);
    cv::cvtColor(gray, rgb, cv::COLOR_GRAY2RGB);
}

}  // namespace semnav::test
