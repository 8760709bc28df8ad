#include <gtest/gtest.h>

#include "semnav/camera/depth_agreement.hpp"

using namespace semnav;

namespace {

PinholeCamera vga() {
    PinholeCamera camera;
    camera.fx = camera.fy = 525;
    camera.cx = 319.5;
    camera.cy = 239.5;
    return camera;
}

// A step: the left half of the view a surface 1 m away, the right half a wall 3 m away.
cv::Mat step_depth() {
    cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(3.0f));
    depth(cv::Rect(0, 0, 320, 480)).setTo(1.0f);
    return depth;
}

// Points on that scene as the camera at the origin sees it, every 16th pixel.
std::vector<Vec3> step_points(const PinholeCamera& camera) {
    std::vector<Vec3> points;
    for (int v = 8; v < 480; v += 16)
        for (int u = 8; u < 640; u += 16) points.push_back(camera.unproject(u, v, u < 320 ? 1.0 : 3.0));
    return points;
}

}  // namespace

TEST(DepthAgreement, ConfirmsTheTruePoseAndTellsSeenThroughFromOccluded) {
    const PinholeCamera camera = vga();
    const CoarseDepth depth = CoarseDepth::sample(step_depth(), camera);
    ASSERT_EQ(depth.nearest_m.cols, 80);
    ASSERT_EQ(depth.nearest_m.rows, 60);
    const DepthAgreement truth = depth_agreement(depth, SE3::Identity(), step_points(camera), 0.2, 6.0);
    EXPECT_EQ(truth.confirmed, 40 * 30);
    EXPECT_EQ(truth.seen_through, 0);
    EXPECT_FALSE(truth.refutes());

    // A point floating 1 m in front of the far wall: the wall's reading lies beyond it.
    // A point 1 m behind the near surface: hidden by it, which says nothing.
    const DepthAgreement floating = depth_agreement(
        depth, SE3::Identity(), {camera.unproject(500, 240, 2.0), camera.unproject(100, 240, 2.0)}, 0.2, 6.0);
    EXPECT_EQ(floating.seen_through, 1);
    EXPECT_EQ(floating.occluded, 1);
    EXPECT_EQ(floating.confirmed, 0);
}

TEST(DepthAgreement, RefutesAPoseWhoseViewOfTheSceneIsWrong) {
    // The same points seen from 0.5 m to the left: the near surface's points now land on the
    // far wall's half of the image and the depth sees through them.
    const PinholeCamera camera = vga();
    const CoarseDepth depth = CoarseDepth::sample(step_depth(), camera);
    SE3 T_c_w = SE3::Identity();
    T_c_w.translation() = Vec3(0.5, 0.0, 0.0);  // the world moves right: the camera went left
    const DepthAgreement wrong = depth_agreement(depth, T_c_w, step_points(camera), 0.2, 6.0);
    EXPECT_GT(wrong.contradiction(), 0.25);
    EXPECT_TRUE(wrong.refutes());
}

TEST(DepthAgreement, FewDecidedPointsOrNoDepthSayNothing) {
    const PinholeCamera camera = vga();
    const CoarseDepth depth = CoarseDepth::sample(step_depth(), camera);
    std::vector<Vec3> few(19, camera.unproject(500, 240, 2.0));  // all seen through, but 19
    EXPECT_EQ(depth_agreement(depth, SE3::Identity(), few, 0.2, 6.0).seen_through, 19);
    EXPECT_FALSE(depth_agreement(depth, SE3::Identity(), few, 0.2, 6.0).refutes());
    few.push_back(few.front());
    EXPECT_TRUE(depth_agreement(depth, SE3::Identity(), few, 0.2, 6.0).refutes());

    const CoarseDepth none = CoarseDepth::sample(cv::Mat(480, 640, CV_32FC1, cv::Scalar(0.0f)), camera);
    EXPECT_EQ(depth_agreement(none, SE3::Identity(), step_points(camera), 0.2, 6.0).decided(), 0);
    EXPECT_TRUE(CoarseDepth::sample(cv::Mat(), camera).empty());
    // Behind the camera, outside the image or beyond the depth range: skipped.
    const DepthAgreement skipped =
        depth_agreement(depth, SE3::Identity(), {Vec3(0, 0, -2), Vec3(50, 0, 1), Vec3(0, 0, 9)}, 0.2, 6.0);
    EXPECT_EQ(skipped.decided() + skipped.occluded, 0);
}

TEST(DepthAgreement, APixelLandsInItsOwnBlock) {
    // Block 40 of a row holds pixels 320-327: a point at pixel 321 is read there (the far
    // wall), one at pixel 318 in block 39 (the near surface).
    const PinholeCamera camera = vga();
    const CoarseDepth depth = CoarseDepth::sample(step_depth(), camera);
    EXPECT_EQ(depth_agreement(depth, SE3::Identity(), {camera.unproject(321.2, 240, 3.0)}, 0.2, 6.0).confirmed, 1);
    EXPECT_EQ(depth_agreement(depth, SE3::Identity(), {camera.unproject(318.7, 240, 1.0)}, 0.2, 6.0).confirmed, 1);
}

TEST(DepthAgreement, APointOnADepthEdgeIsNotSeenThrough) {
    // The step inside block 40 (pixels 320-327): a corner on the near side of the edge, read
    // against the block, is confirmed, as is one on the far side; neither is seen through.
    const PinholeCamera camera = vga();
    cv::Mat edge(480, 640, CV_32FC1, cv::Scalar(3.0f));
    edge(cv::Rect(0, 0, 324, 480)).setTo(1.0f);
    const CoarseDepth depth = CoarseDepth::sample(edge, camera);
    const DepthAgreement a = depth_agreement(
        depth, SE3::Identity(), {camera.unproject(322, 240, 1.0), camera.unproject(326, 240, 3.0)}, 0.2, 6.0);
    EXPECT_EQ(a.confirmed, 2);
    EXPECT_EQ(a.seen_through, 0);
}
