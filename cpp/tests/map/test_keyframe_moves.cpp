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
