#include <gtest/gtest.h>

#include "semnav/core/se3.hpp"

using namespace semnav;

TEST(SE3, ExpLogRoundTrip) {
    Vec6 xi;
    xi << 0.3, -0.2, 1.5, 0.4, -0.7, 0.2;
    const SE3 T = se3_exp(xi);
    EXPECT_TRUE((se3_log(T) - xi).norm() < 1e-9);
    EXPECT_NEAR((T.linear() * T.linear().transpose() - Mat3::Identity()).norm(), 0.0, 1e-12);
}

TEST(SE3, ExpOfPureRotationMatchesAngleAxis) {
    Vec6 xi = Vec6::Zero();
    xi.tail<3>() = Vec3(0, 0, M_PI / 2);
    const SE3 T = se3_exp(xi);
    EXPECT_TRUE((T * Vec3(1, 0, 0) - Vec3(0, 1, 0)).norm() < 1e-12);
}

TEST(SE3, SmallAngleIsStable) {
    Vec6 xi;
    xi << 1e-3, 0, 0, 1e-12, 0, 0;
    EXPECT_TRUE((se3_log(se3_exp(xi)) - xi).norm() < 1e-12);
}
