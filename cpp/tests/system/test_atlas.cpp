// Never lost for good: relocalisation by place recognition over the whole map, a new map
// when lost in a new place, and the maps merged when the places meet again. Synthetic
// textured wall, known poses.
#include <gtest/gtest.h>

#include "../synthetic.hpp"
#include <fstream>

#include "semnav/core/error.hpp"
#include "semnav/features/orb_extractor.hpp"
#include "semnav/system/system.hpp"

using namespace semnav;

namespace {

/// A vocabulary trained on other textures than the scene's (as the shipped one is trained
/// on other sequences than those it is measured on).
const std::string& test_vocabulary() {
    static const std::string path = [] {
        OrbExtractor extractor;
        std::vector<cv::Mat> images;
        for (uint32_t seed = 101; seed <= 112; ++seed) {
            std::vector<cv::KeyPoint> keypoints;
            cv::Mat descriptors;
            extractor.extract(test::make_texture(640, 480, seed), keypoints, descriptors);
            images.push_back(descriptors);
        }
        Vocabulary::TrainOptions options;
        options.depth = 4;
        const std::string out = ::testing::TempDir() + "atlas_test.vocab";
        Vocabulary::train(images, options).save(out);
        return out;
    }();
    return path;
}

SE3 pose_at(double x, double y, double wobble) {
    Vec6 xi;
    xi << x, y, 0.03 * std::sin(wobble), 0.02 * std::sin(wobble), 0.03 * std::cos(wobble), 0.0;
    SE3 T = se3_exp(xi);
    T.translation() = Vec3(x, y, 0.03 * std::sin(wobble));
    return T;
}

struct Wall {
    SystemConfig config;
    cv::Mat texture = test::make_texture(4800, 2400, 23);  // 9.6 m x 4.8 m at 500 px/m
    explicit Wall(bool vocabulary) {
        config.camera = test::test_camera();
        config.deterministic = true;
        if (vocabulary) config.vocabulary = test_vocabulary();
    }
    TrackResult feed(System& system, double t, const SE3& T_w_c) const {
        cv::Mat rgb, depth;
        test::render_plane(texture, 500.0, 2.0, config.camera, T_w_c.inverse(), rgb, depth);
        return system.track(t, rgb, depth);
    }
};

double error_cm(const std::vector<StampedPose>& trajectory, const std::map<double, SE3>& truth, double t) {
    for (const StampedPose& p : trajectory)
        if (p.timestamp == t) return 100 * (truth.at(t).translation() - p.T_w_c.translation()).norm();
    return 1e9;
}

}  // namespace

TEST(Atlas, RelocalisesByPlaceRecognitionAgainstAnOldPartOfTheMap) {
    for (const bool with_vocabulary : {true, false}) {
        Wall wall(with_vocabulary);
        wall.config.tracking.new_map_after_frames = 1000;  // relocalise or stay lost
        // The walk makes ~8 keyframes: only the 2 most recent are tried without a vocabulary.
        wall.config.tracking.relocalization_keyframes = 2;
        System system(wall.config);
        std::map<double, SE3> truth;
        double t = 0;
        // Walk 3 m along the wall; the start is then far from the recent keyframes.
        for (int i = 0; i <= 200; ++i, t += 1 / 30.0) {
            truth[t] = pose_at(0.015 * i, 0, 0.1 * i);
            ASSERT_EQ(wall.feed(system, t, truth[t]).state, TrackingState::Ok) << "frame " << i;
        }
        // Then the view jumps back to near the start (a covered camera, a fast turn).
        t += 0.1;
        truth[t] = pose_at(-0.3, 0.1, 0.0);
        const TrackResult result = wall.feed(system, t, truth[t]);
        if (with_vocabulary) {
            ASSERT_EQ(result.state, TrackingState::Ok) << result.reason;
            EXPECT_TRUE(result.relocalized);
            EXPECT_EQ(result.map_id, 0u);
            EXPECT_LT(error_cm(system.trajectory(), truth, t), 2.0);
        } else {
            EXPECT_EQ(result.state, TrackingState::Lost) << "the 2 recent keyframes do not see the start";
        }
    }
}

TEST(Atlas, NewMapWhenLostInANewPlaceThenMergedWhenThePlacesMeet) {
    Wall wall(true);
    System system(wall.config);
    std::map<double, SE3> truth;
    double t = 0;
    int frame = 0;
    for (; frame < 60; ++frame, t += 1 / 30.0) {
        truth[t] = pose_at(0.2 * std::sin(2 * M_PI * frame / 60.0), 0, 0.1 * frame);
        ASSERT_EQ(wall.feed(system, t, truth[t]).state, TrackingState::Ok);
    }
    // A second later the camera looks at a part of the wall never seen (3.5 m to the right).
    t += 1.0;
    int lost = 0, first_new_map = -1;
    for (int k = 0; k <= 175; ++k, ++frame, t += 1 / 30.0) {
        truth[t] = pose_at(3.5 - 0.02 * k, 0, 0.1 * frame);
        const TrackResult r = wall.feed(system, t, truth[t]);
        if (r.state != TrackingState::Ok) ++lost;
        if (r.new_map && first_new_map < 0) first_new_map = k;
        if (k >= 5) EXPECT_EQ(r.state, TrackingState::Ok) << "frame " << frame << ": " << r.reason;
    }
    EXPECT_EQ(first_new_map, 4) << "a new map after 5 lost frames (and 0.5 s)";
    EXPECT_EQ(lost, 4);
    system.finish();

    const RunStats stats = system.stats();
    EXPECT_EQ(stats.maps_created, 2u);
    EXPECT_EQ(stats.maps_merged, 1u);
    // Frames tracked while a merge ran are timed apart; deterministic, the merge runs inside
    // the track() call of the frame whose keyframe found the seam: that one frame.
    ASSERT_TRUE(stats.timings_ms.count("track_during_correction"));
    EXPECT_EQ(stats.timings_ms.at("track_during_correction").size(), 1u);
    EXPECT_GE(stats.timings_ms.at("track_during_correction")[0], stats.timings_ms.at("merge_weld")[0]);
    const std::vector<MapSummary> maps = system.maps();
    ASSERT_EQ(maps.size(), 1u) << "the new map was merged into the first";
    EXPECT_EQ(maps[0].id, 0u);
    // Every tracked frame is in the main map, in the first camera's coordinates.
    const std::vector<StampedPose> trajectory = system.trajectory();
    EXPECT_EQ(trajectory.size(), stats.tracked);
    // The frames near the seam sit where the first map says (the merge transform is right);
    // farther along, the second map's own odometry drift remains (one seam: nothing for a
    // pose graph to spread; measured ~3 % of the 3 m walked on this flat wall).
    const double seam_from = t - 20 / 30.0;
    for (const StampedPose& p : trajectory) {
        const double error = error_cm(trajectory, truth, p.timestamp);
        if (p.timestamp >= seam_from) {
            EXPECT_LT(error, 2.0) << "t " << p.timestamp;
        }
        EXPECT_LT(error, 15.0) << "t " << p.timestamp;
    }
    const auto events = system.events();
    ASSERT_FALSE(events.empty());
    EXPECT_EQ(events.back().kind, SystemEvent::Kind::MapsMerged);
}

TEST(Atlas, ANewMapAfterFramesThatCouldNotStartOneTakesTheNextMapId) {
    // Every lost frame past the 0.5 s tries to start a map; those without features must not
    // use up ids (events, trajectory_map<N>.txt and the saved map's map count name them).
    Wall wall(false);
    System system(wall.config);
    double t = 0;
    for (int frame = 0; frame < 30; ++frame, t += 1 / 30.0)
        ASSERT_EQ(wall.feed(system, t, pose_at(0.01 * frame, 0, 0.1 * frame)).state, TrackingState::Ok);
    const int w = wall.config.camera.width, h = wall.config.camera.height;
    const cv::Mat black(h, w, CV_8UC3, cv::Scalar::all(0)), no_depth(h, w, CV_32F, cv::Scalar(0));
    for (int frame = 0; frame < 30; ++frame, t += 1 / 30.0)
        EXPECT_NE(system.track(t, black, no_depth).state, TrackingState::Ok);
    const TrackResult r = wall.feed(system, t, pose_at(3.5, 0, 0));  // a part never seen
    ASSERT_TRUE(r.new_map) << r.reason;
    EXPECT_EQ(r.map_id, 1u);
    system.finish();
    EXPECT_EQ(system.stats().maps_created, 2u);

    // Saved and loaded, the atlas goes on numbering after its two maps.
    const std::string path = ::testing::TempDir() + "map_ids.map";
    system.save_map(path);
    System loaded(wall.config);
    loaded.load_map(path);
    TrackResult next;
    for (int frame = 0; frame < 30 && !next.new_map; ++frame, t += 1 / 30.0)
        next = wall.feed(loaded, t, pose_at(-3.0 - 0.01 * frame, 0, 0));  // nowhere the maps saw
    ASSERT_TRUE(next.new_map) << next.reason;
    EXPECT_EQ(next.map_id, 2u);
}

TEST(MapFile, SaveLoadRoundTripThenLocaliseWithoutChangingTheMap) {
    Wall wall(true);
    std::map<double, SE3> truth;
    const std::string path = ::testing::TempDir() + "wall.map";
    std::vector<StampedPose> original;
    {
        System system(wall.config);
        for (int i = 0; i < 90; ++i) {
            const double t = i / 30.0;
            truth[t] = pose_at(0.01 * i, 0.003 * i, 0.1 * i);
            ASSERT_EQ(wall.feed(system, t, truth[t]).state, TrackingState::Ok);
        }
        system.finish();
        original = system.trajectory();
        const MapFileInfo saved = system.save_map(path);
        EXPECT_EQ(saved.keyframes, system.stats().keyframes);
        EXPECT_EQ(saved.points, system.stats().map_points);

        // Everything equal after a reload.
        SystemConfig config = wall.config;
        System reloaded(config);
        const MapFileInfo loaded = reloaded.load_map(path);
        EXPECT_EQ(loaded.keyframes, saved.keyframes);
        EXPECT_EQ(loaded.points, saved.points);
        const auto before = system.map()->keyframes();
        const auto after = reloaded.map()->keyframes();
        ASSERT_EQ(before.size(), after.size());
        for (size_t k = 0; k < before.size(); ++k) {
            EXPECT_EQ(before[k]->id(), after[k]->id());
            EXPECT_TRUE(before[k]->T_c_w().isApprox(after[k]->T_c_w(), 1e-12));
            EXPECT_EQ(before[k]->features().size(), after[k]->features().size());
            EXPECT_EQ(before[k]->features().depth, after[k]->features().depth);
            EXPECT_EQ(before[k]->features().depth_spread, after[k]->features().depth_spread);
            EXPECT_EQ(cv::norm(before[k]->features().descriptors, after[k]->features().descriptors, cv::NORM_HAMMING), 0);
            EXPECT_EQ(before[k]->connections().size(), after[k]->connections().size());
            EXPECT_EQ(before[k]->bow(), after[k]->bow());
            ASSERT_FALSE(before[k]->depth_surface().empty());
            EXPECT_EQ(before[k]->depth_surface().depths, after[k]->depth_surface().depths);
            EXPECT_EQ(before[k]->depth_surface().stride, after[k]->depth_surface().stride);
        }
        // A map saved by a build before depth spreads (format 1) still loads, with none.
        const std::string old_path = ::testing::TempDir() + "wall_v1.map";
        {
            std::shared_lock<std::shared_mutex> lock(system.map()->update_mutex());
            EXPECT_EQ(save_map(*system.map(), old_path, saved.vocabulary, saved.camera, 1).version, 1u);
        }
        System from_old(config);
        EXPECT_EQ(from_old.load_map(old_path).keyframes, saved.keyframes);
        const auto old_keyframes = from_old.map()->keyframes();
        ASSERT_EQ(old_keyframes.size(), before.size());
        for (size_t k = 0; k < before.size(); ++k) {
            EXPECT_EQ(old_keyframes[k]->features().depth, before[k]->features().depth);
            for (float spread : old_keyframes[k]->features().depth_spread) EXPECT_EQ(spread, 0.0f);
            EXPECT_TRUE(old_keyframes[k]->depth_surface().empty());
        }
        // ... and one of format 2 (depth spreads, no depth surfaces) too.
        const std::string v2_path = ::testing::TempDir() + "wall_v2.map";
        {
            std::shared_lock<std::shared_mutex> lock(system.map()->update_mutex());
            EXPECT_EQ(save_map(*system.map(), v2_path, saved.vocabulary, saved.camera, 2).version, 2u);
        }
        System from_v2(config);
        EXPECT_EQ(from_v2.load_map(v2_path).keyframes, saved.keyframes);
        for (const auto& kf : from_v2.map()->keyframes()) {
            EXPECT_TRUE(kf->depth_surface().empty());
            EXPECT_FALSE(kf->features().depth_spread.empty());
        }
        const auto points_before = system.map()->points();
        const auto points_after = reloaded.map()->points();
        ASSERT_EQ(points_before.size(), points_after.size());
        for (size_t k = 0; k < points_before.size(); ++k) {
            EXPECT_EQ(points_before[k]->id(), points_after[k]->id());
            EXPECT_TRUE(points_before[k]->position().isApprox(points_after[k]->position(), 1e-12));
            EXPECT_EQ(points_before[k]->num_observations(), points_after[k]->num_observations());
        }
    }
    // Localisation only: every 2nd frame of the same path, posed against the loaded map,
    // which stays as it was.
    SystemConfig config = wall.config;
    config.localization_only = true;
    System localiser(config);
    localiser.load_map(path);
    const size_t keyframes = localiser.stats().keyframes;
    int localised = 0;
    for (int i = 0; i < 90; i += 2) {
        const double t = i / 30.0;
        const TrackResult r = wall.feed(localiser, t, truth[t]);
        if (r.state != TrackingState::Ok) continue;
        ++localised;
        EXPECT_EQ(r.keyframe_id, -1);
        EXPECT_LT((r.T_w_c.translation() - original[i].T_w_c.translation()).norm(), 0.01) << "frame " << i;
    }
    EXPECT_EQ(localised, 45);
    EXPECT_EQ(localiser.stats().keyframes, keyframes);
    EXPECT_EQ(localiser.stats().keyframes_created, 0u);
}

TEST(MapFile, RefusesDamagedForeignAndMismatchedFiles) {
    Wall wall(true);
    const std::string path = ::testing::TempDir() + "small.map";
    {
        System system(wall.config);
        for (int i = 0; i < 10; ++i) wall.feed(system, i / 30.0, pose_at(0.01 * i, 0, 0));
        system.finish();
        system.save_map(path);
    }
    std::ifstream in(path, std::ios::binary);
    const std::string good((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    auto refused = [&](const std::string& bytes, SystemConfig config, const std::string& why) {
        const std::string bad = ::testing::TempDir() + "bad.map";
        std::ofstream(bad, std::ios::binary | std::ios::trunc) << bytes;
        System system(config);
        try {
            system.load_map(bad);
            ADD_FAILURE() << "accepted a map that should fail with: " << why;
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
        }
    };
    refused(good.substr(0, good.size() / 2), wall.config, "truncated");
    std::string flipped = good;
    flipped[good.size() - 100] ^= 0x01;
    refused(flipped, wall.config, "checksum");
    std::string version = good;
    version[8] = 7;
    refused(version, wall.config, "version 7");
    refused("not a map at all", wall.config, "not a semnav map");
    SystemConfig other_camera = wall.config;
    other_camera.camera.fx += 1;
    refused(good, other_camera, "another camera");
    SystemConfig no_vocabulary = wall.config;
    no_vocabulary.vocabulary.clear();
    refused(good, no_vocabulary, "another vocabulary");
    // Loading after tracking has begun is refused too.
    System started(wall.config);
    wall.feed(started, 0.0, pose_at(0, 0, 0));
    EXPECT_THROW(started.load_map(path), InputError);
    // Localisation-only without a map says what is missing.
    SystemConfig localise = wall.config;
    localise.localization_only = true;
    System without_map(localise);
    cv::Mat rgb, depth;
    test::render_plane(wall.texture, 500.0, 2.0, localise.camera, SE3::Identity(), rgb, depth);
    EXPECT_THROW(without_map.track(0.0, rgb, depth), InputError);
}
