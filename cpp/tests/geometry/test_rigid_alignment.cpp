#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "semnav/geometry/rigid_alignment.hpp"
#include "../rigid_pairs.hpp"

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
    RigidRansacOptions options;
    options.min_iterations = 300;
    options.min_inliers = 20;
    options.seed = 1;
    const auto result = ransac_rigid(src, dst, std::vector<double>(200, 0.03), options);
    ASSERT_TRUE(result.success);
    EXPECT_LT((se3_log(result.T_dst_src.inverse() * T)).norm(), 5e-3);
    EXPECT_GE(result.inliers.size(), 130u);
    EXPECT_LE(result.inliers.size(), 140u);
    EXPECT_EQ(result.draws, 300);  // a strong consensus needs no more than the minimum
}

using semnav::testing::PairSet;
using semnav::testing::pairs_with_consensus;

TEST(RigidAlignment, DrawsNeededFollowTheChanceOfAnAllInlierTriple) {
    // 10 of 80: a draw is three distinct consensus pairs with chance 10*9*8 / 80^3.
    const int draws = ransac_draws_needed(10, 80, 0.999);
    EXPECT_NEAR(draws, std::log(0.001) / std::log(1.0 - 720.0 / 512000.0), 1.0);
    EXPECT_GT(ransac_draws_needed(10, 100, 0.999), draws);
    EXPECT_LT(ransac_draws_needed(40, 80, 0.999), 100);
    EXPECT_LT(ransac_draws_needed(10, 80, 0.99), draws);
    EXPECT_THROW(ransac_draws_needed(10, 80, 1.0), std::invalid_argument);
    EXPECT_THROW(ransac_draws_needed(10, 80, std::nan("")), std::invalid_argument);
}

TEST(RigidAlignment, FindsATenPairConsensusAmongSeventyFalsePairs) {
    // At a jump in the view, tracking's 3D pairs can be 10 right among 80 (the consensus the
    // tracker needs). 200 fixed draws find it about one time in four; adaptive draws nearly always.
    Vec6 xi;
    xi << 0.3, -0.2, 0.4, 0.05, 0.2, -0.1;
    const SE3 T = se3_exp(xi);
    int found = 0, found_in_200 = 0;
    for (uint32_t seed = 0; seed < 100; ++seed) {
        const PairSet set = pairs_with_consensus(T, 80, 10, 1000 + seed);
        RigidRansacOptions options;
        options.min_inliers = 10;
        options.seed = seed;
        const auto result = ransac_rigid(set.src, set.dst, set.tolerance, options);
        if (result.success) {
            ++found;
            EXPECT_LT((se3_log(result.T_dst_src.inverse() * T)).norm(), 0.02) << "seed " << seed;
            EXPECT_GE(result.inliers.size(), 10u);
        }
        options.max_iterations = 200;  // the tracker's fixed count before
        if (ransac_rigid(set.src, set.dst, set.tolerance, options).success) ++found_in_200;
    }
    EXPECT_GE(found, 98);
    EXPECT_LT(found_in_200, 50);
}

TEST(RigidAlignment, NoConsensusFailsWithinTheBoundOnDraws) {
    const PairSet set = pairs_with_consensus(SE3::Identity(), 80, 0, 5);
    RigidRansacOptions options;
    options.min_inliers = 10;
    options.max_iterations = 3000;
    const auto result = ransac_rigid(set.src, set.dst, set.tolerance, options);
    EXPECT_FALSE(result.success);
    EXPECT_EQ(result.draws, 3000);
    options.min_inliers = 81;  // more than there are pairs: no draw can help
    EXPECT_EQ(ransac_rigid(set.src, set.dst, set.tolerance, options).draws, 0);
}

TEST(RigidAlignment, RejectsDegenerateInput) {
    SE3 T;
    EXPECT_FALSE(align_rigid({Vec3(0, 0, 1), Vec3(1, 0, 1)}, {Vec3(0, 0, 1), Vec3(1, 0, 1)}, T));
    EXPECT_FALSE(align_rigid({Vec3(0, 0, 1), Vec3(1, 0, 1), Vec3(2, 0, 1)},
                             {Vec3(0, 0, 1), Vec3(1, 0, 1), Vec3(2, 0, 1)}, T));
}
