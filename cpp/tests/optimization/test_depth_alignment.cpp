#include <gtest/gtest.h>

#include <limits>

#include "../synthetic.hpp"
#include "semnav/core/error.hpp"
#include "semnav/optimization/depth_alignment.hpp"

using namespace semnav;

namespace {

// Depth of the inside of an axis-aligned box (a room: x in [-2, 2], y in [-1.2, 1.4], z in
// [-1, 3.5] metres) seen from T_c_w, with a cube standing in it: the walls, floor and ceiling
// pin every direction of motion.
cv::Mat render_room(const PinholeCamera& cam, const SE3& T_c_w, bool with_cube = true) {
    const SE3 T_w_c = T_c_w.inverse();
    const Vec3 lo(-2, -1.2, -1), hi(2, 1.4, 3.5);
    const Vec3 cube_lo(0.3, 0.6, 1.5), cube_hi(0.9, 1.4, 2.1);  // y grows downwards: on the floor
    cv::Mat depth(cam.height, cam.width, CV_32FC1);
    for (int v = 0; v < cam.height; ++v) {
        for (int u = 0; u < cam.width; ++u) {
            const Vec3 ray_c((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
            const Vec3 o = T_w_c.translation(), d = T_w_c.linear() * ray_c;
            double t = std::numeric_limits<double>::infinity();
            for (int a = 0; a < 3; ++a) {  // the room's walls from inside: the far one on each axis
                if (d[a] > 1e-12) t = std::min(t, (hi[a] - o[a]) / d[a]);
                if (d[a] < -1e-12) t = std::min(t, (lo[a] - o[a]) / d[a]);
            }
            if (with_cube) {  // slab test for the cube, from outside
                double t0 = 0, t1 = std::numeric_limits<double>::infinity();
                for (int a = 0; a < 3; ++a) {
                    const double inv = 1.0 / d[a];
                    double ta = (cube_lo[a] - o[a]) * inv, tb = (cube_hi[a] - o[a]) * inv;
                    if (ta > tb) std::swap(ta, tb);
                    t0 = std::max(t0, ta);
                    t1 = std::min(t1, tb);
                }
                if (t0 <= t1 && t0 > 0) t = std::min(t, t0);
            }
            depth.at<float>(v, u) = static_cast<float>(t);  // ray_c has z = 1: t is the depth
        }
    }
    return depth;
}

SE3 pose(double x, double y, double z, double yaw_deg, double pitch_deg = 0) {
    SE3 T_w_c = SE3::Identity();
    T_w_c.linear() = so3_exp(Vec3(0, yaw_deg * M_PI / 180, 0)) * so3_exp(Vec3(pitch_deg * M_PI / 180, 0, 0));
    T_w_c.translation() = Vec3(x, y, z);
    return T_w_c.inverse();  // T_c_w
}

double angle_deg(const SE3& T) { return so3_log(T.linear()).norm() * 180 / M_PI; }

}  // namespace

TEST(DepthAlignment, RecoversTheMotionBetweenTwoViewsOfARoom) {
    const PinholeCamera cam = test::test_camera();
    const SE3 T_a_w = pose(0.1, 0.0, 0.0, 5), T_b_w = pose(0.14, -0.02, 0.05, 9, 2);
    const DepthSurface a = DepthSurface::build(render_room(cam, T_a_w), cam, 4, 0.2, 6.0);
    const DepthSurface b = DepthSurface::build(render_room(cam, T_b_w), cam, 4, 0.2, 6.0);
    const DepthAlignment fit = align_depth(b, a, SE3::Identity());  // from "no motion"
    const SE3 T_a_b_true = T_a_w * T_b_w.inverse();
    const SE3 error = fit.T_target_source * T_a_b_true.inverse();
    EXPECT_TRUE(fit.converged);
    EXPECT_LT(error.translation().norm(), 0.002);
    EXPECT_LT(angle_deg(error), 0.1);
    EXPECT_GT(fit.inlier_fraction(), 0.75);  // the rest moved out of view or behind the cube
    EXPECT_LT(fit.rmse, 0.002);
    EXPECT_GT(fit.weakest, 0.01);  // walls, floor, ceiling and a cube: nothing left free
}

TEST(DepthAlignment, AViewBetweenTwoSurfacesAlignsToTheirUnion) {
    // Keyframes 30 degrees to the left and to the right each see about half of the view; their
    // union sees all of it, and the fit relative to the first is the true one.
    const PinholeCamera cam = test::test_camera();
    const SE3 T_l_w = pose(0.0, 0.0, 0.0, -30), T_r_w = pose(0.1, 0.0, 0.05, 30), T_s_w = pose(0.05, 0.02, 0.1, 0);
    const DepthSurface left = DepthSurface::build(render_room(cam, T_l_w), cam, 4, 0.2, 6.0);
    const DepthSurface right = DepthSurface::build(render_room(cam, T_r_w), cam, 4, 0.2, 6.0);
    const DepthSurface view = DepthSurface::build(render_room(cam, T_s_w), cam, 4, 0.2, 6.0);
    const SE3 T_l_s = T_l_w * T_s_w.inverse();
    Vec6 nudge;
    nudge << 0.03, -0.02, 0.02, 0.01, 0.03, -0.02;  // 4 cm and 2 degrees off
    const SE3 guess = se3_exp(nudge) * T_l_s;
    const DepthAlignment to_left = align_depth(view, left, guess);
    const DepthAlignment to_right = align_depth(view, right, T_r_w * T_s_w.inverse());
    const DepthAlignment to_both =
        align_depth(view, {{&left, SE3::Identity()}, {&right, T_r_w * T_l_w.inverse()}}, guess);
    EXPECT_LT(to_left.overlap(), 0.75);
    EXPECT_LT(to_right.overlap(), 0.75);
    EXPECT_GT(to_both.overlap(), 0.95);
    EXPECT_GT(to_both.inlier_fraction(), 0.9);
    ASSERT_TRUE(to_both.converged);
    const SE3 error = to_both.T_target_source * T_l_s.inverse();
    EXPECT_LT(error.translation().norm(), 0.002);
    EXPECT_LT(angle_deg(error), 0.1);
    // One target in a list is the one-target fit, to the bit.
    const DepthAlignment alone = align_depth(view, {{&left, SE3::Identity()}}, guess);
    EXPECT_EQ(alone.T_target_source.matrix(), to_left.T_target_source.matrix());
    EXPECT_EQ(alone.inliers, to_left.inliers);
}

TEST(DepthAlignment, ABlankWallLeavesTheMotionFree) {
    // Close to the far wall, looking at it: a single plane, along which the camera could slide.
    const PinholeCamera cam = test::test_camera();
    const SE3 T_a_w = pose(0.0, 0.1, 2.7, 0), T_b_w = pose(0.03, 0.1, 2.71, 1);
    const DepthSurface a = DepthSurface::build(render_room(cam, T_a_w, false), cam, 4, 0.2, 6.0);
    const DepthSurface b = DepthSurface::build(render_room(cam, T_b_w, false), cam, 4, 0.2, 6.0);
    ASSERT_GT(a.valid, 1000u);
    const DepthAlignment fit = align_depth(b, a, SE3::Identity());
    EXPECT_LT(fit.weakest, 1e-3);
    EXPECT_GT(fit.inlier_fraction(), 0.9);  // it fits, but the fit does not say where
}

TEST(DepthAlignment, ADifferentPlaceDoesNotAlign) {
    const PinholeCamera cam = test::test_camera();
    const DepthSurface a = DepthSurface::build(render_room(cam, pose(0, 0, 0, 0)), cam, 4, 0.2, 6.0);
    const DepthSurface b = DepthSurface::build(render_room(cam, pose(-1.2, 0.2, 2.0, 150)), cam, 4, 0.2, 6.0);
    const DepthAlignment fit = align_depth(b, a, SE3::Identity());
    EXPECT_LT(fit.inlier_fraction(), 0.6);
}

TEST(DepthSurface, PointsAndNormalsOfAPlane) {
    const PinholeCamera cam = test::test_camera();
    cv::Mat depth(cam.height, cam.width, CV_32FC1, cv::Scalar(2.0f));
    depth(cv::Rect(0, 0, 100, cam.height)).setTo(0.0f);    // no depth on the left
    depth(cv::Rect(300, 0, 340, cam.height)).setTo(9.0f);  // beyond max_depth on the right
    const DepthSurface s = DepthSurface::build(depth, cam, 4, 0.2, 6.0);
    EXPECT_EQ(s.cols, 160);
    EXPECT_EQ(s.rows, 120);
    const int cell = s.cell_of(cam.unproject(200, 240, 2.0));
    ASSERT_GE(cell, 0);
    ASSERT_TRUE(s.is_valid(cell));
    EXPECT_NEAR(s.points[cell].z(), 2.0f, 1e-6);
    EXPECT_NEAR(s.normals[cell].z(), -1.0f, 1e-6);  // facing the camera
    EXPECT_FALSE(s.is_valid(s.cell_of(cam.unproject(50, 240, 2.0))));
    EXPECT_FALSE(s.is_valid(s.cell_of(cam.unproject(400, 240, 2.0))));
    EXPECT_EQ(s.cell_of(Vec3(0, 0, -1)), -1);  // behind the camera
    // Only the band 100..296 of columns with both neighbours on the plane has normals.
    EXPECT_GT(s.valid, 40u * 118u);
    EXPECT_LT(s.valid, 50u * 118u);
}

TEST(PackedDepthSurface, UnpacksToTheSurfaceItPacked) {
    const PinholeCamera cam = test::test_camera();
    const DepthSurface surface = DepthSurface::build(render_room(cam, pose(0.1, 0.0, 0.0, 5)), cam, 4, 0.2, 6.0);
    const PackedDepthSurface packed = PackedDepthSurface::pack(surface);
    EXPECT_EQ(packed.depths.size() * sizeof(uint16_t), 160u * 120u * 2u);  // 38 kB at VGA
    const DepthSurface unpacked = packed.unpack(cam);
    ASSERT_EQ(unpacked.cols, surface.cols);
    ASSERT_EQ(unpacked.rows, surface.rows);
    EXPECT_EQ(unpacked.stride, surface.stride);
    size_t same_validity = 0;
    for (size_t k = 0; k < surface.points.size(); ++k) {
        EXPECT_LT((unpacked.points[k] - surface.points[k]).norm(), 1e-4f);  // 0.1 mm steps
        if (surface.is_valid(k) && unpacked.is_valid(k)) EXPECT_GT(unpacked.normals[k].dot(surface.normals[k]), 0.999f);
        same_validity += surface.is_valid(k) == unpacked.is_valid(k);
    }
    EXPECT_GT(same_validity, surface.points.size() - 20);  // only cells on the edge tolerance may flip
    // Aligning to the unpacked surface finds the same motion as aligning to the original.
    const SE3 T_b_w = pose(0.14, -0.02, 0.05, 9, 2);
    const DepthSurface b = DepthSurface::build(render_room(cam, T_b_w), cam, 4, 0.2, 6.0);
    const SE3 original = align_depth(b, surface, SE3::Identity()).T_target_source;
    const SE3 repacked = align_depth(b, unpacked, SE3::Identity()).T_target_source;
    EXPECT_LT((original.inverse() * repacked).translation().norm(), 2e-4);
}

TEST(PackedDepthSurface, KeepsNoDepthBeyondItsRangeAndRefusesAWrongGrid) {
    const PinholeCamera cam = test::test_camera();
    cv::Mat depth(cam.height, cam.width, CV_32FC1, cv::Scalar(2.0f));
    depth(cv::Rect(0, 0, 320, cam.height)).setTo(7.0f);  // beyond 6.55 m on the left half
    const DepthSurface surface = DepthSurface::build(depth, cam, 4, 0.2, 10.0);
    const PackedDepthSurface packed = PackedDepthSurface::pack(surface);
    EXPECT_EQ(packed.depths[60 * 160 + 10], 0);      // left: not kept
    EXPECT_EQ(packed.depths[60 * 160 + 150], 20000);  // right: 2 m in 0.1 mm steps
    EXPECT_FALSE(packed.unpack(cam).is_valid(60 * 160 + 10));
    PackedDepthSurface broken = packed;
    broken.depths.pop_back();
    EXPECT_THROW(broken.unpack(cam), InputError);
}
