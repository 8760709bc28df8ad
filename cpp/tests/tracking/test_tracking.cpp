#include <gtest/gtest.h>

#include <functional>

#include "../synthetic.hpp"
#include "semnav/system/system.hpp"

using namespace semnav;

namespace {

// Smooth hand-held-like motion in front of a textured wall 2 m away.
SE3 true_T_w_c(int i) {
    const double t = i / 30.0;
    Vec6 xi;
    xi << 0.25 * std::sin(t), 0.1 * std::sin(1.7 * t), 0.15 * (1 - std::cos(t)), 0.05 * std::sin(1.3 * t),
        0.08 * std::sin(t), 0.03 * std::sin(0.7 * t);
    return se3_exp(xi);
}

struct SyntheticRun {
    std::vector<TrackResult> results;
    std::vector<StampedPose> trajectory;
    RunStats stats;
};

SyntheticRun run_synthetic(int frames, int skip_step = 1, const std::function<SE3(int)>& truth = true_T_w_c) {
    SystemConfig config;
    config.camera = test::test_camera();
    config.deterministic = true;
    System system(config);
    const cv::Mat texture = test::make_texture(2400, 2400, 11);
    SyntheticRun run;
    for (int i = 0; i < frames * skip_step; i += skip_step) {
        cv::Mat rgb, depth;
        test::render_plane(texture, 500.0, 2.0, config.camera, truth(i).inverse(), rgb, depth);
        run.results.push_back(system.track(i / 30.0, rgb, depth));
    }
    run.trajectory = system.trajectory();
    run.stats = system.stats();
    return run;
}

}  // namespace

TEST(Tracking, FollowsKnownMotionOverAWall) {
    const SyntheticRun run = run_synthetic(60);
    ASSERT_EQ(run.trajectory.size(), 60u);
    EXPECT_TRUE(run.results.front().initialized);
    double worst_t = 0, worst_r = 0;
    for (size_t i = 0; i < run.trajectory.size(); ++i) {
        const SE3 err = true_T_w_c(static_cast<int>(i)).inverse() * run.trajectory[i].T_w_c;
        worst_t = std::max(worst_t, err.translation().norm());
        worst_r = std::max(worst_r, Eigen::AngleAxisd(err.linear()).angle());
    }
    EXPECT_LT(worst_t, 0.01);              // metres
    EXPECT_LT(worst_r, 0.5 * M_PI / 180);  // radians
    EXPECT_EQ(run.stats.lost, 0u);
    EXPECT_GE(run.stats.keyframes, 1u);
}

TEST(Tracking, LargeMotionIsTrackedThroughTheReferenceKeyframe) {
    // Every 6th frame only: too far for the motion model's window at times.
    const SyntheticRun run = run_synthetic(20, 6);
    for (size_t i = 0; i < run.results.size(); ++i) {
        if (run.results[i].state != TrackingState::Ok) continue;
        const SE3 err = true_T_w_c(static_cast<int>(6 * i)).inverse() * run.results[i].T_w_c;
        EXPECT_LT(err.translation().norm(), 0.02) << "frame " << i;
    }
    EXPECT_GE(run.stats.tracked, 18u);
}

TEST(Tracking, DeterministicModeIsReproducible) {
    const SyntheticRun a = run_synthetic(25), b = run_synthetic(25);
    ASSERT_EQ(a.trajectory.size(), b.trajectory.size());
    for (size_t i = 0; i < a.trajectory.size(); ++i)
        EXPECT_EQ(a.trajectory[i].T_w_c.matrix(), b.trajectory[i].T_w_c.matrix());
    EXPECT_EQ(a.stats.map_points, b.stats.map_points);
}

TEST(Tracking, BlankFramesAreReportedNotGuessed) {
    SystemConfig config;
    config.camera = test::test_camera();
    System system(config);
    const cv::Mat rgb(480, 640, CV_8UC3, cv::Scalar(100, 100, 100));
    const cv::Mat depth(480, 640, CV_32F, cv::Scalar(2.0f));
    const TrackResult r = system.track(0.0, rgb, depth);
    EXPECT_EQ(r.state, TrackingState::NotInitialized);
    EXPECT_FALSE(r.reason.empty());
    EXPECT_EQ(system.trajectory().size(), 0u);
}

TEST(Tracking, AViewThatJumpsIsPosedWhereItJumpedToOrReportedLost) {
    // 30 frames of the smooth motion, then the camera is 0.6 m to the side from one frame to
    // the next (a stream that skipped, a camera moved by hand) and goes on from there. No
    // frame may be reported tracked where the camera is not: neither left where it was, nor
    // moved on by a velocity that repeats the jump.
    Vec6 jump;
    jump << 0.6, 0.0, 0.0, 0.0, 0.0, 0.0;
    const auto truth = [&](int i) { return i < 30 ? true_T_w_c(i) : se3_exp(jump) * true_T_w_c(i); };
    const SyntheticRun run = run_synthetic(45, 1, truth);
    int tracked_after = 0;
    for (int i = 0; i < 45; ++i) {
        const TrackResult& r = run.results[i];
        if (r.state != TrackingState::Ok) continue;
        const SE3 err = truth(i).inverse() * r.T_w_c;
        EXPECT_LT(err.translation().norm(), 0.03) << "frame " << i;
        if (i >= 30) ++tracked_after;
    }
    EXPECT_GE(tracked_after, 10);  // found again in the same map, soon after the jump
}
