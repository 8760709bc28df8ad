#include <gtest/gtest.h>

#include "semnav/map/keyframe_moves.hpp"
#include "semnav/map/map.hpp"

using namespace semnav;

namespace {

SE3 pose(double yaw_deg, const Vec3& t) {
    SE3 T = SE3::Identity();
    T.linear() = Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Vec3::UnitY()).toRotationMatrix();
    T.translation() = t;
    return T;
}

double difference(const SE3& a, const SE3& b) { return (a.matrix() - b.matrix()).norm(); }

}  // namespace

TEST(KeyframeMoves, AFrameKeepsItsPoseRelativeToTheKeyframeItFollows) {
    Map map;
    auto kf = map.create_keyframe(0, 0.0, pose(10, Vec3(0.1, 0, 0.2)), std::make_shared<FrameFeatures>());
    const SE3 T_c_r = pose(-5, Vec3(0.02, 0.01, 0.0));  // a frame near the keyframe
    const SE3 frame_T_c_w = T_c_r * kf->T_c_w();

    const SE3 old_T_c_w = kf->T_c_w();
    kf->set_pose(pose(25, Vec3(-0.3, 0.05, 0.4)));
    KeyframeMoves moves;
    moves.record(*kf, old_T_c_w);
    kf->set_pose(pose(40, Vec3(1, 1, 1)));  // a later move has its own record

    const std::optional<SE3> T_wold_wnew = moves.world_change_through(*kf);
    ASSERT_TRUE(T_wold_wnew);
    // Where that move took the keyframe, not where the later one did.
    EXPECT_LT(difference(frame_T_c_w * *T_wold_wnew, T_c_r * pose(25, Vec3(-0.3, 0.05, 0.4))), 1e-12);
}

TEST(KeyframeMoves, AKeyframeCulledBeforeTheMoveFollowsItsFirstMovedAncestor) {
    Map map;
    auto features = std::make_shared<FrameFeatures>();
    auto a = map.create_keyframe(0, 0.0, pose(0, Vec3::Zero()), features);
    auto b = map.create_keyframe(1, 0.1, pose(8, Vec3(0.2, 0, 0)), features);
    auto c = map.create_keyframe(2, 0.2, pose(16, Vec3(0.4, 0, 0)), features);
    b->set_parent(a);
    c->set_parent(b);
    map.erase_keyframe(c);
    map.erase_keyframe(b);  // c hangs from b, b from a

    const SE3 c_T_w_c = c->resolved_T_w_c();
    KeyframeMoves moves;
    const SE3 old_T_c_w = a->T_c_w();
    a->set_pose(pose(-6, Vec3(0.25, -0.05, 0.15)));
    moves.record(*a, old_T_c_w);

    const std::optional<SE3> T_wold_wnew = moves.world_change_through(*c);
    ASSERT_TRUE(T_wold_wnew);
    // c's pose in the new world is where its ancestor's move took it.
    EXPECT_LT(difference(c_T_w_c.inverse() * *T_wold_wnew, c->resolved_T_w_c().inverse()), 1e-12);

    // A good keyframe that was not moved, and has no moved ancestor to follow: nothing.
    auto d = map.create_keyframe(3, 0.3, pose(3, Vec3(0, 0, 1)), features);
    EXPECT_FALSE(moves.world_change_through(*d));
}

TEST(KeyframeMoves, KeyframesMadeWhileAnOptimisationSolvedFollowTheirParentsAndTakeTheirPointsAlong) {
    // A global BA solves without the map lock; the tracker meanwhile adds b (child of the
    // solved a) and c (child of b), posed against a's old pose, and b makes a point.
    Map map;
    ScalePyramid pyramid;
    auto features = std::make_shared<FrameFeatures>();
    features->keypoints.assign(2, cv::KeyPoint(100.f, 100.f, 31.f, -1.f, 0.f, 0));
    features->u_right.assign(2, 90.f);
    features->depth.assign(2, 2.0f);
    features->descriptors = cv::Mat::zeros(2, 32, CV_8U);
    auto a = map.create_keyframe(0, 0.0, pose(0, Vec3::Zero()), features);
    auto b = map.create_keyframe(1, 0.1, pose(8, Vec3(0.2, 0, 0)), features);
    auto c = map.create_keyframe(2, 0.2, pose(16, Vec3(0.4, 0, 0)), features);
    auto d = map.create_keyframe(3, 0.3, pose(3, Vec3(0, 0, 1)), features);  // no parent: left
    b->set_parent(a);
    c->set_parent(b);
    auto solved_point = map.create_point(Vec3(0.5, 0.1, 2.0), a.get(), 0, pyramid);
    auto made_by_b = map.create_point(Vec3(-0.3, 0.2, 1.5), b.get(), 1, pyramid);
    auto made_by_d = map.create_point(Vec3(0.2, 0.0, 3.0), d.get(), 0, pyramid);
    made_by_b->add_observation(c.get(), 1);
    const SE3 T_b_a = b->T_c_w() * a->T_w_c(), T_c_b = c->T_c_w() * b->T_w_c();
    const Vec3 point_in_b = b->T_c_w() * made_by_b->position();
    const SE3 d_T_c_w = d->T_c_w();

    KeyframeMoves moves;
    const SE3 a_before = a->T_c_w();
    a->set_pose(pose(-6, Vec3(0.25, -0.05, 0.15)));  // what the solver found for a
    moves.record(*a, a_before);
    EXPECT_EQ(carry_unlisted_keyframes(map, a->map_id(), moves, pyramid), 2);

    EXPECT_LT(difference(b->T_c_w() * a->T_w_c(), T_b_a), 1e-12);
    EXPECT_LT(difference(c->T_c_w() * b->T_w_c(), T_c_b), 1e-12);
    EXPECT_LT((b->T_c_w() * made_by_b->position() - point_in_b).norm(), 1e-12);
    // A point a solved keyframe made moves with it (one the solver left out, on a person, stays
    // where that keyframe saw it; a solved one is then overwritten with its solution).
    EXPECT_LT((a->T_c_w() * solved_point->position() - a_before * Vec3(0.5, 0.1, 2.0)).norm(), 1e-12);
    EXPECT_LT(difference(d->T_c_w(), d_T_c_w), 1e-12);
    EXPECT_LT((made_by_d->position() - Vec3(0.2, 0.0, 3.0)).norm(), 1e-12);
    // The tracker follows the carried keyframes as it follows the solved ones.
    ASSERT_TRUE(moves.new_T_c_w.count(c.get()));
    EXPECT_LT(difference(moves.new_T_c_w.at(c.get()), c->T_c_w()), 1e-12);
    EXPECT_FALSE(moves.old_T_c_w.count(d.get()));
}
