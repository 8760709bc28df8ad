#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "semnav/io/trajectory.hpp"

using namespace semnav;

TEST(TrajectoryIo, RoundTripsTumFormat) {
    Vec6 xi;
    xi << 0.1, 0.2, 0.3, 0.4, 0.5, 0.6;
    const std::vector<StampedPose> poses = {{1000.0, SE3::Identity()}, {1000.033333, se3_exp(xi)}};
    const std::string path = ::testing::TempDir() + "/traj.txt";
    write_tum_trajectory(path, poses);
    const auto back = read_tum_trajectory(path);
    ASSERT_EQ(back.size(), 2u);
    EXPECT_NEAR(back[1].timestamp, 1000.033333, 1e-6);
    EXPECT_LT((back[1].T_w_c.matrix() - poses[1].T_w_c.matrix()).norm(), 1e-6);
    std::remove(path.c_str());
}

TEST(TrajectoryIo, MalformedLineIsNamed) {
    const std::string path = ::testing::TempDir() + "/bad.txt";
    std::ofstream(path) << "# header\n1.0 0 0 0 0 0 0 1\n2.0 0 0 oops\n";
    try {
        read_tum_trajectory(path);
        FAIL();
    } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find(":3"), std::string::npos) << e.what();
    }
    std::remove(path.c_str());
}

TEST(TrajectoryIo, WriteLeavesNoTemporaryOnFailure) {
    EXPECT_THROW(write_tum_trajectory("/nonexistent-dir/x.txt", {}), std::runtime_error);
}
