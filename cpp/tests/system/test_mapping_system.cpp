#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "../synthetic.hpp"
#include "semnav/core/error.hpp"
#include "semnav/system/system.hpp"

using namespace semnav;

namespace {

SE3 loop_T_w_c(int i) {
    // Back and forth along a 40 cm arc in front of the wall, period 60 frames.
    const double phase = 2 * M_PI * (i % 60) / 60.0;
    Vec6 xi;
    xi << 0.2 * std::sin(phase), 0.05 * std::sin(2 * phase), 0.05 * (1 - std::cos(phase)), 0.02 * std::sin(phase),
        0.06 * std::sin(phase), 0.0;
    return se3_exp(xi);
}

struct Scene {
    SystemConfig config;
    cv::Mat texture = test::make_texture(2400, 2400, 11);
    Scene() { config.camera = test::test_camera(); }
    void render(int i, cv::Mat& rgb, cv::Mat& depth) const {
        test::render_plane(texture, 500.0, 2.0, config.camera, loop_T_w_c(i).inverse(), rgb, depth);
    }
};

}  // namespace

TEST(MappingSystem, ThreadedMappingTracksAccurately) {
    Scene scene;
    scene.config.deterministic = false;
    System system(scene.config);
    for (int i = 0; i < 60; ++i) {
        cv::Mat rgb, depth;
        scene.render(i, rgb, depth);
        system.track(i / 30.0, rgb, depth);
    }
    system.finish();
    const auto trajectory = system.trajectory();
    ASSERT_EQ(trajectory.size(), 60u);
    for (size_t i = 0; i < trajectory.size(); ++i) {
        const SE3 err = loop_T_w_c(static_cast<int>(i)).inverse() * trajectory[i].T_w_c;
        EXPECT_LT(err.translation().norm(), 0.01) << "frame " << i;
    }
    const RunStats stats = system.stats();
    EXPECT_GE(stats.mapping.keyframes_processed, stats.keyframes_created - 0);
    EXPECT_EQ(stats.lost, 0u);
}

TEST(MappingSystem, FarApartFramesAreTrackedOnlyAfterTheMapperCaughtUp) {
    // A sweep along the wall, 4 cm a frame, at 3 and 10 Hz and fed as fast as it renders:
    // before each frame the keyframes made so far have all been through local mapping (the gap
    // exceeds wait_for_mapper_gap_s). The same frames stamped at 30 Hz never wait.
    Scene scene;
    scene.config.deterministic = false;
    std::vector<cv::Mat> rgbs(30), depths(30);
    std::vector<SE3> T_w_c(30);
    for (int i = 0; i < 30; ++i) {
        Vec6 xi;
        xi << 0.04 * i - 0.6, 0.0, 0.0, 0.0, 0.0, 0.0;
        T_w_c[i] = se3_exp(xi);
        test::render_plane(scene.texture, 500.0, 2.0, scene.config.camera, T_w_c[i].inverse(), rgbs[i], depths[i]);
    }
    for (const double rate : {3.0, 10.0, 30.0}) {
        System system(scene.config);
        for (int i = 0; i < 30; ++i) {
            const size_t made_before = system.stats().keyframes_created;
            system.track(i / rate, rgbs[i], depths[i]);
            if (rate < 20) EXPECT_GE(system.stats().mapping.keyframes_processed, made_before) << "frame " << i;
        }
        system.finish();
        const RunStats stats = system.stats();
        EXPECT_EQ(stats.lost, 0u);
        EXPECT_GT(stats.keyframes_created, 3u) << rate << " Hz";
        const auto waits = stats.timings_ms.find("wait_for_mapper");
        const size_t waited = waits == stats.timings_ms.end() ? 0 : waits->second.size();
        if (rate < 20) EXPECT_GT(waited, 0u);
        else EXPECT_EQ(waited, 0u);
        const auto trajectory = system.trajectory();
        ASSERT_EQ(trajectory.size(), 30u);
        for (size_t i = 0; i < trajectory.size(); ++i) {
            const Vec3 truth = (T_w_c[0].inverse() * T_w_c[i]).translation();  // the map's world: the first camera
            EXPECT_LT((truth - trajectory[i].T_w_c.translation()).norm(), 0.01)
                << rate << " Hz, frame " << i;
        }
    }
}

TEST(MappingSystem, MapStopsGrowingWhenTheSameGroundIsCovered) {
    // The same 60-frame loop four times: after the first pass the map must not keep growing.
    Scene scene;
    scene.config.deterministic = true;
    System system(scene.config);
    std::vector<RunStats> after_loop;
    std::vector<cv::Mat> rgbs(60), depths(60);
    for (int i = 0; i < 60; ++i) scene.render(i, rgbs[i], depths[i]);
    for (int loop = 0; loop < 4; ++loop) {
        for (int i = 0; i < 60; ++i) system.track((loop * 60 + i) / 30.0, rgbs[i], depths[i]);
        after_loop.push_back(system.stats());
    }
    for (const RunStats& s : after_loop) std::cout << "keyframes " << s.keyframes << " points " << s.map_points << "\n";
    EXPECT_EQ(after_loop.back().lost, 0u);
    const size_t kf1 = after_loop[1].keyframes, kf3 = after_loop[3].keyframes;
    const size_t pts1 = after_loop[1].map_points, pts3 = after_loop[3].map_points;
    EXPECT_LE(kf3, kf1 + 2) << "keyframes keep growing: " << kf1 << " -> " << kf3;
    EXPECT_LE(pts3, pts1 * 11 / 10 + 50) << "points keep growing: " << pts1 << " -> " << pts3;
}

TEST(MappingSystem, StartFeedStopRepeatedly) {
    // Lifecycle under load: threads start, take keyframes and join every time, also when
    // destroyed with work still queued.
    Scene scene;
    scene.config.deterministic = false;
    std::vector<cv::Mat> rgbs(12), depths(12);
    for (int i = 0; i < 12; ++i) scene.render(5 * i, rgbs[i], depths[i]);
    for (int round = 0; round < 6; ++round) {
        System system(scene.config);
        for (int i = 0; i < 12; ++i) system.track(i * 0.1, rgbs[i], depths[i]);
        if (round % 2 == 0) system.finish();
        EXPECT_GE(system.stats().keyframes_created, 1u);
    }
}

TEST(MappingSystem, StatsMayBeReadFromAnotherThreadWhileTracking) {
    // A status display polls stats() while frames are tracked: it sees counts that only grow
    // (records are appended under the map lock, the counters are atomic). The races themselves
    // show under `make tsan`.
    Scene scene;
    scene.config.deterministic = false;
    System system(scene.config);
    std::atomic<bool> done{false};
    size_t polls = 0, last_frames = 0;
    bool monotonic = true;
    std::thread poller([&] {
        while (!done) {
            const RunStats stats = system.stats();
            // One consistent walk of the records: every frame counted once.
            monotonic = monotonic && stats.frames >= last_frames &&
                        stats.tracked + stats.lost + stats.not_initialized + stats.skipped == stats.frames;
            last_frames = stats.frames;
            ++polls;
        }
    });
    cv::Mat rgb, depth;
    for (int i = 0; i < 40; ++i) {
        scene.render(i, rgb, depth);
        system.track(i / 30.0, rgb, depth);
    }
    system.finish();
    done = true;
    poller.join();
    EXPECT_GT(polls, 0u);
    EXPECT_TRUE(monotonic);
    EXPECT_EQ(system.stats().frames, 40u);
}

TEST(MappingSystem, TrackingOnlyModeMakesNoMappingThread) {
    Scene scene;
    scene.config.local_mapping = false;
    System system(scene.config);
    cv::Mat rgb, depth;
    for (int i = 0; i < 20; ++i) {
        scene.render(i, rgb, depth);
        system.track(i / 30.0, rgb, depth);
    }
    system.finish();  // returns at once: nothing is queued
    const RunStats stats = system.stats();
    EXPECT_EQ(stats.mapping.keyframes_processed, 0u);
    EXPECT_EQ(stats.tracked, 20u);
}

namespace {

struct NoisyLoopRun {
    double ate_m = 0;  ///< RMSE over the frames
    RunStats stats;
    std::vector<StampedPose> trajectory, keyframes;
};

/// A deterministic run of the loop with noisy depth.
NoisyLoopRun noisy_loop_run(bool refine, int max_matches = 2000000, int min_inliers = 80) {
    Scene scene;
    scene.config.deterministic = true;
    scene.config.mapping.refine_frames = refine;
    scene.config.mapping.refine_max_matches = max_matches;
    scene.config.mapping.refine_min_inliers = min_inliers;
    System system(scene.config);
    cv::RNG rng(7);
    for (int i = 0; i < 90; ++i) {
        cv::Mat rgb, depth;
        scene.render(i, rgb, depth);
        cv::Mat noise(depth.size(), CV_32F);
        rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.01);  // 1 cm, about a Kinect's at 2 m
        noise.setTo(0, depth <= 0);
        depth += noise;
        system.track(i / 30.0, rgb, depth);
    }
    system.finish();
    NoisyLoopRun run{0, system.stats(), system.trajectory(), system.keyframe_trajectory()};
    double sum = 0;
    for (size_t i = 0; i < run.trajectory.size(); ++i)
        sum += (loop_T_w_c(static_cast<int>(i)).inverse() * run.trajectory[i].T_w_c).translation().squaredNorm();
    EXPECT_EQ(run.trajectory.size(), 90u);
    run.ate_m = std::sqrt(sum / run.trajectory.size());
    return run;
}

}  // namespace

TEST(MappingSystem, FramesAreRefinedAgainstTheAdjustedPointsAfterTheFinalBundleAdjustment) {
    const NoisyLoopRun plain = noisy_loop_run(false);
    const NoisyLoopRun refined = noisy_loop_run(true);
    std::cout << "ATE plain " << plain.ate_m * 1000 << " mm, refined " << refined.ate_m * 1000 << " mm\n";
    EXPECT_EQ(plain.stats.frames_refined, 0u);
    EXPECT_EQ(plain.stats.refinement_matches, 0u);
    // Every frame but those made keyframes (they keep the bundle adjustment's pose).
    const size_t others = refined.stats.tracked - refined.stats.keyframes_created;
    EXPECT_LE(refined.stats.frames_refined, others);
    EXPECT_GE(refined.stats.frames_refined + 2, others);
    EXPECT_GT(refined.stats.refinement_matches, 90u * 50);
    EXPECT_LT(refined.ate_m, plain.ate_m);
    // A frame made a keyframe has the keyframe's pose, refined or not.
    for (const NoisyLoopRun* run : {&plain, &refined}) {
        size_t checked = 0;
        for (const StampedPose& keyframe : run->keyframes)
            for (const StampedPose& frame : run->trajectory)
                if (frame.timestamp == keyframe.timestamp) {
                    EXPECT_LT((frame.T_w_c.inverse() * keyframe.T_w_c).translation().norm(), 1e-9);
                    ++checked;
                }
        EXPECT_EQ(checked, run->keyframes.size());
    }
}

TEST(MappingSystem, MatchesKeptForRefinementStayWithinTheirBoundByThinningEvenly) {
    const NoisyLoopRun all = noisy_loop_run(true);
    const size_t bound = all.stats.refinement_matches / 3;
    const NoisyLoopRun thinned = noisy_loop_run(true, static_cast<int>(bound));
    EXPECT_LE(thinned.stats.refinement_matches, bound);
    // Every 4th frame: a third of the matches forces the stride from 1 to 4.
    EXPECT_GE(thinned.stats.frames_refined, all.stats.frames_refined / 4 - 3);
    EXPECT_LE(thinned.stats.frames_refined, all.stats.frames_refined / 4 + 3);
}

TEST(MappingSystem, MatchesAreFreedOnceRefinedSoALaterFinishRefinesOnlyTheNewFrames) {
    Scene scene;
    scene.config.deterministic = true;
    System system(scene.config);
    cv::Mat rgb, depth;
    auto track = [&](int from, int to) {
        for (int i = from; i < to; ++i) {
            scene.render(i, rgb, depth);
            system.track(i / 30.0, rgb, depth);
        }
        system.finish();
        return system.stats();
    };
    const RunStats first = track(0, 30);
    ASSERT_GT(first.frames_refined, 0u);
    const RunStats again = track(30, 90);
    ASSERT_GT(again.keyframes_created, first.keyframes_created);  // so the second finish refines
    // Had the first frames' matches been kept, they would have been refined (and counted) again.
    EXPECT_GT(again.frames_refined, first.frames_refined);
    EXPECT_LE(again.frames_refined, first.frames_refined + 60);
    EXPECT_GT(again.refinement_matches, first.refinement_matches);  // every match used, counted once
    EXPECT_EQ(again.tracked, 90u);
}

TEST(MappingSystem, FramesWithFewerInliersThanTheMinimumFollowTheirKeyframe) {
    const NoisyLoopRun plain = noisy_loop_run(false);
    const NoisyLoopRun all = noisy_loop_run(true, 2000000, 6);
    ASSERT_GT(all.stats.frames_refined, 0u);
    const int mean_matches = static_cast<int>(all.stats.refinement_matches / all.stats.frames_refined);
    const NoisyLoopRun some = noisy_loop_run(true, 2000000, mean_matches);
    EXPECT_GT(some.stats.frames_refined, 0u);
    EXPECT_LT(some.stats.frames_refined, all.stats.frames_refined);
    EXPECT_LT(some.stats.refinement_matches, all.stats.refinement_matches);  // the others keep none
    // Above every frame's count nothing is refined: the trajectory is the unrefined one.
    const NoisyLoopRun none = noisy_loop_run(true, 2000000, 1000);
    EXPECT_EQ(none.stats.frames_refined, 0u);
    EXPECT_EQ(none.stats.refinement_matches, 0u);
    ASSERT_EQ(none.trajectory.size(), plain.trajectory.size());
    for (size_t i = 0; i < plain.trajectory.size(); ++i)
        EXPECT_LT((none.trajectory[i].T_w_c.inverse() * plain.trajectory[i].T_w_c).translation().norm(), 1e-9);
}

TEST(MappingSystem, TheRefinementBoundMustHoldOneFramesMatches) {
    Scene scene;
    scene.config.orb.num_features = 1500;
    scene.config.mapping.refine_max_matches = 1200;
    EXPECT_THROW(System system(scene.config), InputError);
    scene.config.mapping.refine_max_matches = 1500;
    EXPECT_NO_THROW(System system(scene.config));
    scene.config.mapping.refine_min_inliers = 1501;  // no frame could reach it
    EXPECT_THROW(System system(scene.config), InputError);
    scene.config.mapping.refine_min_inliers = 1500;
    EXPECT_NO_THROW(System system(scene.config));
    scene.config.mapping.refine_min_inliers = 5;
    EXPECT_THROW(System system(scene.config), InputError);
    scene.config.mapping.refine_min_inliers = 6;
    EXPECT_NO_THROW(System system(scene.config));
}
