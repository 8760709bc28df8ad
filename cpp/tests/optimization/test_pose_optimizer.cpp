#include <gtest/gtest.h>

#include <random>

#include "semnav/map/map.hpp"
#include "semnav/optimization/pose_optimizer.hpp"

using namespace semnav;

namespace {

struct Scene {
    PinholeCamera camera;
    ScalePyramid pyramid;
    Map map;
    std::shared_ptr<KeyFrame> keyframe;
    Frame frame;
};

// Points in front of the camera observed from T_c_w_true; `outliers` of them get a wrong
// pixel; `with_depth` adds the virtual right coordinate.
void make_scene(Scene& s, const SE3& T_c_w_true, int n, int outliers, bool with_depth, double half_width = 2,
                double z0 = 1.5, double z1 = 5) {
    s.camera.fx = s.camera.fy = 525;
    s.camera.cx = 319.5;
    s.camera.cy = 239.5;
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> ux(-half_width, half_width), uz(z0, z1);
    std::normal_distribution<double> pixel_noise(0, 0.5);
    auto features = std::make_shared<FrameFeatures>();
    std::vector<Vec3> points;
    while (static_cast<int>(points.size()) < n) {
        const Vec3 p_w(ux(rng), ux(rng), uz(rng));
        const Vec3 p_c = T_c_w_true * p_w;
        if (p_c.z() < 0.5) continue;
        const Vec2 uv = s.camera.project(p_c);
        if (!s.camera.in_image(uv)) continue;
        const bool outlier = static_cast<int>(points.size()) < outliers;
        const double du = outlier ? 40.0 : pixel_noise(rng), dv = outlier ? -35.0 : pixel_noise(rng);
        features->keypoints.emplace_back(cv::Point2f(uv.x() + du, uv.y() + dv), 31, 0, 1, 0);
        features->depth.push_back(with_depth ? static_cast<float>(p_c.z()) : 0.0f);
        features->u_right.push_back(with_depth ? static_cast<float>(uv.x() + du - s.camera.bf() / p_c.z()) : -1.0f);
        points.push_back(p_w);
    }
    features->descriptors = cv::Mat::zeros(n, 32, CV_8U);
    s.keyframe = s.map.create_keyframe(0, 0.0, SE3::Identity(), features);
    s.frame = Frame(1, 1.0, features);
    for (int i = 0; i < n; ++i) s.frame.points[i] = s.map.create_point(points[i], s.keyframe.get(), i, s.pyramid);
}

SE3 true_pose() {
    Vec6 xi;
    xi << 0.1, -0.05, 0.2, 0.05, -0.1, 0.02;
    return se3_exp(xi);
}

}  // namespace

TEST(PoseOptimizer, RecoversPerturbedPoseWithDepth) {
    Scene s;
    make_scene(s, true_pose(), 300, 0, true);
    Vec6 perturb;
    perturb << 0.05, 0.03, -0.04, 0.02, -0.03, 0.01;
    s.frame.T_c_w = se3_exp(perturb) * true_pose();
    const int inliers = optimize_pose(s.frame, s.camera, s.pyramid);
    EXPECT_GT(inliers, 280);
    const Vec6 err = se3_log(s.frame.T_c_w * true_pose().inverse());
    EXPECT_LT(err.head<3>().norm(), 5e-3);
    EXPECT_LT(err.tail<3>().norm(), 1e-3);
}

TEST(PoseOptimizer, FlagsOutliersAndIgnoresThem) {
    Scene s;
    make_scene(s, true_pose(), 300, 60, true);
    s.frame.T_c_w = true_pose();
    s.frame.T_c_w.translation() += Vec3(0.03, -0.02, 0.05);
    const int inliers = optimize_pose(s.frame, s.camera, s.pyramid);
    for (int i = 0; i < 60; ++i) EXPECT_TRUE(s.frame.outlier[i]) << i;
    EXPECT_GT(inliers, 220);
    EXPECT_LT(se3_log(s.frame.T_c_w * true_pose().inverse()).norm(), 5e-3);
}

TEST(PoseOptimizer, WorksWithoutDepth) {
    Scene s;
    make_scene(s, true_pose(), 300, 0, false);
    s.frame.T_c_w = true_pose();
    s.frame.T_c_w.translation() += Vec3(0.02, 0.02, -0.02);
    optimize_pose(s.frame, s.camera, s.pyramid);
    EXPECT_LT(se3_log(s.frame.T_c_w * true_pose().inverse()).norm(), 1e-2);
}

TEST(PoseOptimizer, DepthWeightedByItsNoiseBeatsTheVirtualStereoResidual) {
    // A wall 3 m away, seen through a narrow view: a turn and a sideways step look alike in
    // the pixels (0.5 px noise) and differ in depth (none here). With the sensor's depth noise
    // (a disparity sigma of 0.06 px instead of ORB-SLAM's ~1 px) the depth tells them apart.
    Vec6 perturb;
    perturb << 0.05, 0.03, -0.04, 0.02, -0.03, 0.01;
    double error[2];
    for (int weighted = 0; weighted < 2; ++weighted) {
        Scene s;
        make_scene(s, true_pose(), 60, 0, true, 0.6, 2.9, 3.1);
        s.camera.depth_noise = weighted ? 0.0014 : 0.0;
        s.frame.T_c_w = se3_exp(perturb) * true_pose();
        EXPECT_GT(optimize_pose(s.frame, s.camera, s.pyramid), 55);
        error[weighted] = se3_log(s.frame.T_c_w * true_pose().inverse()).head<3>().norm();
    }
    EXPECT_LT(error[1], 0.5 * error[0]) << "virtual stereo " << error[0] << " m, weighted " << error[1] << " m";
    EXPECT_LT(error[1], 1e-2);
}

TEST(PoseOptimizer, AWrongDepthUnderTheNoiseModelKeepsItsPixel) {
    // 60 of 300 keypoints read their depth 30 cm off (an edge's other side, a reflection):
    // under the depth noise model they fail the 3-dof test by far, but their pixels agree,
    // so they constrain the pose as 2D observations instead of being thrown away.
    Scene s;
    make_scene(s, true_pose(), 300, 0, true);
    s.camera.depth_noise = 0.0014;
    auto features = std::make_shared<FrameFeatures>(*s.frame.features);
    for (int i = 0; i < 60; ++i) {
        features->depth[i] += 0.3f;
        features->u_right[i] = static_cast<float>(features->keypoints[i].pt.x - s.camera.bf() / features->depth[i]);
    }
    const auto points = s.frame.points;
    s.frame = Frame(1, 1.0, features);
    s.frame.points = points;
    s.frame.T_c_w = true_pose();
    s.frame.T_c_w.translation() += Vec3(0.02, -0.01, 0.02);
    EXPECT_GE(optimize_pose(s.frame, s.camera, s.pyramid), 295);
    for (int i = 0; i < 60; ++i) EXPECT_FALSE(s.frame.outlier[i]) << i;
    EXPECT_LT(se3_log(s.frame.T_c_w * true_pose().inverse()).norm(), 5e-3);
}
