// Tracking by depth in the dark while the map changes under it: a loop correction moves the
// keyframe the dark frames hang from, or mapping culls it. Known answers from a rendered room.
#include <gtest/gtest.h>

#include <functional>
#include <set>
#include <opencv2/imgproc.hpp>

#include "../synthetic.hpp"
#include "semnav/features/orb_extractor.hpp"
#include "semnav/map/frame_features.hpp"
#include "semnav/map/map.hpp"
#include "semnav/tracking/tracker.hpp"

using namespace semnav;

namespace {

// A wearer at 10 Hz turning their head right in the light, then sweeping it left and right
// in the dark over what they saw.
constexpr int kLitFrames = 20;
constexpr int kFrames = 60;

SE3 true_T_w_c(int i) {
    double yaw_deg = 2.0 * i;  // lit: 0 to 38 degrees
    if (i >= kLitFrames) {
        const int k = (i - kLitFrames) % 26;  // dark: 38 down to 0 and back, 3 degrees a frame
        yaw_deg = k <= 13 ? 38.0 - 3.0 * k : 3.0 * (k - 13) - 1.0;
    }
    SE3 T = SE3::Identity();
    // Pitched 20 degrees down (y is down): the floor in view, so depth fixes the height too.
    T.linear() = (Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Vec3::UnitY()) *
                  Eigen::AngleAxisd(-20.0 * M_PI / 180.0, Vec3::UnitX()))
                     .toRotationMatrix();
    T.translation() = Vec3(0.004 * std::min(i, kLitFrames), 0.0, 0.002 * std::min(i, kLitFrames));
    return T;
}

/// The tracker's world is its first frame's camera.
SE3 tracker_T_w_c(int i) { return true_T_w_c(0).inverse() * true_T_w_c(i); }

double position_error(const SE3& estimated_T_w_c, const SE3& expected_T_w_c) {
    return (estimated_T_w_c.translation() - expected_T_w_c.translation()).norm();
}

double angle_error_deg(const SE3& estimated_T_w_c, const SE3& expected_T_w_c) {
    return Eigen::AngleAxisd(expected_T_w_c.linear().transpose() * estimated_T_w_c.linear()).angle() * 180.0 / M_PI;
}

/// Moves every good keyframe and point of the map by `G` on the world side (T_w_c' = G T_w_c),
/// as a loop correction does; returns what it moved.
KeyframeMoves move_map(Map& map, const SE3& G) {
    KeyframeMoves moves;
    for (const auto& kf : map.keyframes()) {
        if (kf->is_bad()) continue;
        const SE3 old_T_c_w = kf->T_c_w();
        kf->set_pose(old_T_c_w * G.inverse());
        moves.record(*kf, old_T_c_w);
    }
    for (const auto& point : map.points())
        if (!point->is_bad()) point->set_position(G * point->position());
    return moves;
}

/// A loop correction by `G`, and the tracker told of it, as the system does. `before_telling`
/// runs between the two (in the system, mapping goes on meanwhile).
void correct_map(Map& map, Tracker& tracker, const SE3& G, const std::function<void()>& before_telling = {}) {
    const KeyframeMoves moves = move_map(map, G);
    if (before_telling) before_telling();
    tracker.follow_correction(moves);
}

struct DarkRoom {
    PinholeCamera camera = test::test_camera();
    cv::Mat texture = test::make_texture(2400, 2400, 5);
    OrbConfig orb;
    OrbExtractor extractor{orb};
    ScalePyramid pyramid{orb};
    DepthConfig depth;
    std::shared_ptr<Map> map = std::make_shared<Map>();
    TrackingConfig config;
    Tracker tracker{map, camera, pyramid, config};
    uint64_t next_id = 0;

    TrackResult feed(int i) {
        cv::Mat rgb, depth_m;
        test::render_room(texture, camera, true_T_w_c(i).inverse(), rgb, depth_m);
        if (i >= kLitFrames) rgb.setTo(cv::Scalar::all(0));  // the lights go off; depth still sees
        cv::Mat gray;
        cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
        const double t = i / 10.0;
        Frame frame(next_id++, t, FrameFeatures::build(gray, depth_m, camera, extractor, depth));
        frame.depth = depth_m;
        StageTimings timings;
        TrackResult result = tracker.track(std::move(frame), timings, {}, tracker.may_create_map(t));
        if (result.new_keyframe) tracker.insert_keyframe();
        return result;
    }
};

/// Runs the sequence; `on_held(i)` is called once, after the first dark frame `i` held by a
/// keyframe that is not the map's origin, and returns the world-side correction G it made (the
/// poses from then on are expected at G times the truth).
struct Outcome {
    int held_at = -1, held_frames = 0, posed_after = 0, frames_after = 0;
    double worst_cm_before = 0, worst_cm_after = 0, worst_deg_after = 0;
    std::set<uint32_t> maps_after;  ///< the maps the frames after it were reported in
};

Outcome run(DarkRoom& room, const std::function<SE3(int)>& on_held) {
    Outcome out;
    SE3 G = SE3::Identity();
    for (int i = 0; i < kFrames; ++i) {
        const TrackResult r = room.feed(i);
        const bool ok = r.state == TrackingState::Ok;
        if (i >= kLitFrames && r.depth_on_keyframe) ++out.held_frames;
        if (out.held_at >= 0) {
            ++out.frames_after;
            if (!ok) continue;
            out.maps_after.insert(r.map_id);
            ++out.posed_after;
            const SE3 expected = G * tracker_T_w_c(i);
            out.worst_cm_after = std::max(out.worst_cm_after, 100 * position_error(r.T_w_c, expected));
            out.worst_deg_after = std::max(out.worst_deg_after, angle_error_deg(r.T_w_c, expected));
        } else if (ok) {
            out.worst_cm_before = std::max(out.worst_cm_before, 100 * position_error(r.T_w_c, tracker_T_w_c(i)));
        }
        if (out.held_at < 0 && i >= kLitFrames && r.depth_on_keyframe && !room.tracker.reference_keyframe()->is_origin()) {
            out.held_at = i;
            G = on_held(i);
        }
    }
    return out;
}

/// As large as a loop closed after a long walk corrects: too far for the next depth fit to
/// bridge on its own, so the tracker must carry its state across.
/// A dark frame was held by a keyframe, and every dark frame after the event was posed where
/// the (corrected) map says it is.
void expect_followed(const Outcome& out) {
    ASSERT_GE(out.held_at, 0) << "no dark frame was held by a keyframe other than the origin";
    EXPECT_EQ(out.posed_after, out.frames_after);
    EXPECT_LT(out.worst_cm_after, 1.0);
    EXPECT_LT(out.worst_deg_after, 0.3);
}

SE3 a_loop_correction() {
    SE3 G = SE3::Identity();
    G.linear() = Eigen::AngleAxisd(6.0 * M_PI / 180.0, Vec3::UnitY()).toRotationMatrix();
    G.translation() = Vec3(0.2, -0.05, 0.15);
    return G;
}

}  // namespace

TEST(DepthAnchor, TheRoomIsTrackedInTheDarkAndHeldByKeyframes) {
    DarkRoom room;
    const Outcome out = run(room, [](int) { return SE3::Identity(); });
    ASSERT_GE(out.held_at, 0) << "no dark frame was held by a keyframe other than the origin";
    EXPECT_GE(room.map->num_keyframes(), 2u);
    EXPECT_GE(out.held_frames, 10);
    EXPECT_EQ(out.posed_after, out.frames_after);
    EXPECT_LT(out.worst_cm_before, 1.0);
    EXPECT_LT(out.worst_cm_after, 1.0);
}

TEST(DepthAnchor, ALoopCorrectionWhileHeldByAKeyframeMovesTheDarkPosesWithIt) {
    DarkRoom room;
    const Outcome out = run(room, [&](int) {
        const SE3 G = a_loop_correction();
        correct_map(*room.map, room.tracker, G);
        return G;
    });
    // Every dark pose after the correction is where the corrected map says (25 cm and 6 degrees
    // from where it was): neither left behind nor torn between the two.
    expect_followed(out);
}

TEST(DepthAnchor, AKeyframeCulledWhileItAnchorsTheDarkHangsFromItsParent) {
    DarkRoom room;
    std::shared_ptr<KeyFrame> culled;
    const Outcome out = run(room, [&](int) {
        culled = room.tracker.reference_keyframe();
        room.map->erase_keyframe(culled);  // as local mapping's culling does
        return SE3::Identity();
    });
    ASSERT_TRUE(culled && culled->is_bad());
    expect_followed(out);
}

TEST(DepthAnchor, ALoopCorrectionAfterTheAnchorKeyframeWasCulledStillReachesTheDarkPoses) {
    // The correction lists only good keyframes; the culled reference moves with its parent.
    // (Before the tracker followed the parent, the dark poses stayed 25 cm behind.)
    DarkRoom room;
    const Outcome out = run(room, [&](int) {
        room.map->erase_keyframe(room.tracker.reference_keyframe());
        const SE3 G = a_loop_correction();
        correct_map(*room.map, room.tracker, G);
        return G;
    });
    expect_followed(out);
}

TEST(DepthAnchor, AnAnchorKeyframeCulledAfterALoopCorrectionStillTakesItsOwnCorrection) {
    DarkRoom room;
    const Outcome out = run(room, [&](int) {
        const SE3 G = a_loop_correction();
        correct_map(*room.map, room.tracker, G, [&] { room.map->erase_keyframe(room.tracker.reference_keyframe()); });
        return G;
    });
    expect_followed(out);
}

TEST(DepthAnchor, TwoCorrectionsMadeBeforeTheTrackerHearsAreEachFollowedOnce) {
    // A loop correction and the global bundle adjustment after it can both land between two
    // frames. (When the tracker read the keyframes' current poses for each, the first record
    // already took the tracker through both moves and the second moved it again.)
    DarkRoom room;
    const Outcome out = run(room, [&](int) {
        const SE3 G1 = a_loop_correction();
        SE3 G2 = SE3::Identity();
        G2.linear() = Eigen::AngleAxisd(-4.0 * M_PI / 180.0, Vec3::UnitY()).toRotationMatrix();
        G2.translation() = Vec3(-0.1, 0.02, 0.12);
        const KeyframeMoves first = move_map(*room.map, G1);
        const KeyframeMoves second = move_map(*room.map, G2);
        room.tracker.follow_correction(first);
        room.tracker.follow_correction(second);
        return SE3(G2 * G1);
    });
    expect_followed(out);
}

/// As the map merger does: the map the tracker is in is re-expressed in a new map's frame.
SE3 merge_into_new_map(DarkRoom& room, uint32_t& anchor) {
    const SE3 G = a_loop_correction();  // T_anchor_moved
    const uint32_t moved = room.tracker.map_id();
    anchor = room.map->new_map_id();
    room.map->transform_map(moved, anchor, G);
    room.tracker.reanchor(moved, anchor, G);
    return G;
}

TEST(DepthAnchor, AMergeWhileHeldByAKeyframeMovesTheDarkPosesIntoTheOtherMap) {
    DarkRoom room;
    uint32_t anchor = 0;
    const Outcome out = run(room, [&](int) { return merge_into_new_map(room, anchor); });
    expect_followed(out);
    EXPECT_EQ(out.maps_after, std::set<uint32_t>{anchor});
}

TEST(DepthAnchor, AMergeAfterTheAnchorKeyframeWasCulledKeepsTheDarkFramesInTheMergedMap) {
    // Culled keyframes are out of the map's lists, so a merge does not relabel them: the
    // reference's map is read through its parent.
    DarkRoom room;
    uint32_t anchor = 0;
    const Outcome out = run(room, [&](int) {
        room.map->erase_keyframe(room.tracker.reference_keyframe());
        return merge_into_new_map(room, anchor);
    });
    expect_followed(out);
    EXPECT_EQ(out.maps_after, std::set<uint32_t>{anchor});
    EXPECT_EQ(room.tracker.map_id(), anchor);
}

namespace {

// The view turns in the dark to where two keyframes, 25 degrees to either side, each see only
// part of it.
SE3 room_pose(double yaw_deg) {
    SE3 T = SE3::Identity();
    T.linear() = (Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Vec3::UnitY()) *
                  Eigen::AngleAxisd(-20.0 * M_PI / 180.0, Vec3::UnitX()))
                     .toRotationMatrix();
    return T;
}

}  // namespace

TEST(DepthAnchor, AViewBetweenTwoKeyframesIsHeldByTheirUnion) {
    DarkRoom room;
    const auto render = [&](double yaw_deg, cv::Mat& rgb, cv::Mat& depth_m) {
        test::render_room(room.texture, room.camera, room_pose(yaw_deg).inverse(), rgb, depth_m);
    };
    const auto feed = [&](int i, double yaw_deg, bool dark) {
        cv::Mat rgb, depth_m, gray;
        render(yaw_deg, rgb, depth_m);
        if (dark) rgb.setTo(cv::Scalar::all(0));
        cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
        auto features = FrameFeatures::build(gray, depth_m, room.camera, room.extractor, room.depth);
        Frame frame(room.next_id++, i / 10.0, std::move(features));
        frame.depth = depth_m;
        StageTimings timings;
        TrackResult r = room.tracker.track(std::move(frame), timings, {}, room.tracker.may_create_map(i / 10.0));
        if (r.new_keyframe) room.tracker.insert_keyframe();
        return r;
    };
    int i = 0;
    for (; i < 3; ++i) ASSERT_EQ(feed(i, 0.0, false).state, TrackingState::Ok);  // the map starts at yaw 0
    // Keyframes made earlier at yaw 35 and 85 (by hand here: their depth and colour poses).
    const SE3 T_w_0 = room_pose(0.0);
    std::vector<DepthSurface> sides;
    for (double yaw : {35.0, 85.0}) {
        cv::Mat rgb, depth_m, gray;
        render(yaw, rgb, depth_m);
        cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
        const SE3 T_c_w = room_pose(yaw).inverse() * T_w_0;  // in the tracker's world
        auto features = FrameFeatures::build(gray, depth_m, room.camera, room.extractor, room.depth);
        auto kf = room.map->create_keyframe(1000 + static_cast<uint64_t>(yaw), 0.0, T_c_w, std::move(features));
        sides.push_back(DepthSurface::build(depth_m, room.camera, 4, 0.2, 6.0));
        kf->set_depth_surface(PackedDepthSurface::pack(sides.back()));
    }
    // At yaw 60 each sees under 80 % of the view: neither alone may hold it.
    cv::Mat rgb, depth_m;
    render(60.0, rgb, depth_m);
    const DepthSurface middle = DepthSurface::build(depth_m, room.camera, 4, 0.2, 6.0);
    for (size_t k = 0; k < 2; ++k) {
        const SE3 T_side_middle = room_pose(k == 0 ? 35.0 : 85.0).inverse() * room_pose(60.0);
        const std::vector<bool> seen = cells_in_view(middle, sides[k], T_side_middle);
        EXPECT_LT(std::count(seen.begin(), seen.end(), true), 0.8 * seen.size()) << "side " << k;
    }
    // Lights off; the head turns to 60 degrees, 3 a frame, and stays there.
    int held_at_60 = 0;
    double worst_cm = 0;
    for (int k = 1; k <= 30; ++k, ++i) {
        const double yaw = std::min(60.0, 3.0 * k);
        const TrackResult r = feed(i, yaw, true);
        ASSERT_EQ(r.state, TrackingState::Ok) << "yaw " << yaw;
        ASSERT_TRUE(r.by_depth);
        const SE3 expected = T_w_0.inverse() * room_pose(yaw);
        worst_cm = std::max(worst_cm, 100 * position_error(r.T_w_c, expected));
        if (yaw >= 60.0 && r.depth_on_keyframe) ++held_at_60;
    }
    EXPECT_GE(held_at_60, 8);  // of the 11 frames at 60 degrees
    EXPECT_LT(worst_cm, 1.0);
}
