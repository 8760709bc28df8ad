#include <gtest/gtest.h>

#include "semnav/optimization/pose_graph.hpp"

using namespace semnav;

TEST(PoseGraph, ALoopWithInjectedDriftIsClosed) {
    // 20 poses on a circle (radius 1 m, looking outwards); odometry edges from the truth, but
    // the poses themselves drifted: each step adds 1 cm and 0.5 degrees. One loop edge from
    // the last to the first, measured true. The optimised poses lie near the truth.
    const int n = 20;
    std::vector<SE3> truth, drifted;
    for (int k = 0; k < n; ++k) {
        const double a = 2 * M_PI * k / n;
        SE3 T_w_c = SE3::Identity();
        T_w_c.linear() = so3_exp(Vec3(0, a, 0));
        T_w_c.translation() = Vec3(std::cos(a), 0, std::sin(a));
        truth.push_back(T_w_c.inverse());
    }
    SE3 drift = SE3::Identity();
    for (int k = 0; k < n; ++k) {
        drifted.push_back(truth[k] * drift.inverse());
        SE3 step = SE3::Identity();
        step.linear() = so3_exp(Vec3(0, 0.5 * M_PI / 180, 0));
        step.translation() = Vec3(0.01, 0, 0);
        drift = drift * step;
    }
    std::vector<PoseGraphEdge> edges;
    for (int k = 1; k < n; ++k) edges.push_back({size_t(k), size_t(k - 1), truth[k] * truth[k - 1].inverse()});
    edges.push_back({size_t(n - 1), 0, truth[n - 1] * truth[0].inverse()});
    std::vector<bool> fixed(n, false);
    fixed[0] = true;
    double before = 0, after = 0;
    const std::vector<SE3> optimised = optimize_pose_graph(drifted, edges, fixed);
    for (int k = 0; k < n; ++k) {
        before = std::max(before, (drifted[k].inverse().translation() - truth[k].inverse().translation()).norm());
        after = std::max(after, (optimised[k].inverse().translation() - truth[k].inverse().translation()).norm());
    }
    EXPECT_GT(before, 0.1);
    EXPECT_LT(after, 0.005);
}
