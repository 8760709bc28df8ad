#include <gtest/gtest.h>

#include "semnav/geometry/triangulation.hpp"

using namespace semnav;

TEST(Triangulation, RecoversAKnownPoint) {
    const Vec3 p_w(0.3, -0.2, 3.0);
    Vec6 xi;
    xi << -0.4, 0.05, 0.1, 0.02, 0.1, -0.03;
    const SE3 T1 = SE3::Identity(), T2 = se3_exp(xi);
    const Vec3 a = T1 * p_w, b = T2 * p_w;
    Vec3 out;
    ASSERT_TRUE(triangulate(a.head<2>() / a.z(), b.head<2>() / b.z(), T1, T2, out));
    EXPECT_LT((out - p_w).norm(), 1e-9);
}

TEST(Triangulation, ParallelRaysAtInfinityFail) {
    SE3 T2 = SE3::Identity();
    T2.translation() = Vec3(-0.1, 0, 0);
    Vec3 out;
    EXPECT_FALSE(triangulate(Vec2(0.1, 0), Vec2(0.1, 0), SE3::Identity(), T2, out));
}
