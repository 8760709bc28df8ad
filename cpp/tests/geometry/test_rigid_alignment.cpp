#include <gtest/gtest.h>

#include <random>

#include "semnav/geometry/rigid_alignment.hpp"

using namespace semnav;

TEST(RigidAlignment, RecoversKnownTransformWithOutliers) {
    Vec6 xi;
    xi << 0.5, -0.3, 0.2, 0.1, 0.4, -0.2;
    const SE3 T = se3_exp(xi);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-2, 2);
    std::normal_distribution<double> noise(0, 0.005);
    std::vector<Vec3> src, dst;
    for (int i = 0; i < 200; ++i) {
        const Vec3 p(u(rng), u(rng), 2 + u(rng));
        src.push_back(p);
        Vec3 q = T * p + Vec3(noise(rng), noise(rng), noise(rng));
        if (i % 3 == 0) q += Vec3(u(rng), u(rng), u(rng));  // a third are outliers
        dst.push_back(q);
    }
    const auto result = ransac_rigid(src, dst, std::vector<double>(200, 0.03), 300, 20, 1);
    ASSERT_TRUE(result.success);
    EXPECT_LT((se3_log(result.T_dst_src.inverse() * T)).norm(), 5e-3);
    EXPECT_GE(result.inliers.size(), 130u);
    EXPECT_LE(result.inliers.size(), 140u);
}

TEST(RigidAlignment, RejectsDegenerateInput) {
    SE3 T;
    EXPECT_FALSE(align_rigid({Vec3(0, 0, 1), Vec3(1, 0, 1)}, {Vec3(0, 0, 1), Vec3(1, 0, 1)}, T));
    EXPECT_FALSE(align_rigid({Vec3(0, 0, 1), Vec3(1, 0, 1), Vec3(2, 0, 1)},
                             {Vec3(0, 0, 1), Vec3(1, 0, 1), Vec3(2, 0, 1)}, T));
}
