#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>

#include "semnav/camera/pinhole_camera.hpp"
#include "semnav/core/error.hpp"

using namespace semnav;

TEST(PinholeCamera, ProjectUnprojectRoundTrip) {
    PinholeCamera cam;
    cam.fx = 585;
    cam.fy = 585;
    cam.cx = 320;
    cam.cy = 240;
    const Vec3 p = cam.unproject(100.5, 400.25, 2.5);
    const Vec2 uv = cam.project(p);
    EXPECT_NEAR(uv.x(), 100.5, 1e-9);
    EXPECT_NEAR(uv.y(), 400.25, 1e-9);
    EXPECT_NEAR(p.z(), 2.5, 1e-12);
}

TEST(PinholeCamera, UndistortInvertsOpenCvDistortion) {
    PinholeCamera cam;
    cam.fx = 517.3;
    cam.fy = 516.5;
    cam.cx = 318.6;
    cam.cy = 255.3;
    cam.distortion = {0.2624, -0.9531, -0.0054, 0.0026, 1.1633};  // TUM freiburg1
    std::vector<cv::Point3d> rays = {{0.2, -0.1, 1.0}, {-0.3, 0.25, 1.0}, {0.0, 0.0, 1.0}};
    std::vector<cv::Point2d> distorted;
    const cv::Matx33d K(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
    cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K,
                      std::vector<double>(cam.distortion.begin(), cam.distortion.end()), distorted);
    std::vector<Vec2> pixels;
    for (const auto& d : distorted) pixels.emplace_back(d.x, d.y);
    cam.undistort(pixels);
    for (size_t i = 0; i < rays.size(); ++i) {
        const Vec2 ideal = cam.project(Vec3(rays[i].x, rays[i].y, rays[i].z));
        EXPECT_NEAR(pixels[i].x(), ideal.x(), 0.05);
        EXPECT_NEAR(pixels[i].y(), ideal.y(), 0.05);
    }
}

TEST(PinholeCamera, ValidateNamesTheBadField) {
    PinholeCamera cam;
    cam.fx = -1;
    try {
        cam.validate();
        FAIL() << "expected InputError";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("fx"), std::string::npos);
    }
}

TEST(PinholeCamera, ValidateRefusesPrincipalPointOutsideTheImage) {
    PinholeCamera cam;
    cam.validate();
    cam.cx = -5000;
    EXPECT_THROW(cam.validate(), InputError);
    cam.cx = 319.5;
    cam.cy = 480;
    EXPECT_THROW(cam.validate(), InputError);
}

TEST(PinholeCamera, ValidateAcceptsRealDistortionAndRefusesOnesThatCannotBeUndone) {
    PinholeCamera cam;
    cam.fx = 517.3, cam.fy = 516.5, cam.cx = 318.6, cam.cy = 255.3;
    cam.distortion = {0.2624, -0.9531, -0.0054, 0.0026, 1.1633};  // TUM freiburg1
    EXPECT_NO_THROW(cam.validate());
    cam.distortion = {50, -80, 0, 0, 100};  // OpenCV's iterative undistortion diverges
    EXPECT_THROW(cam.validate(), InputError);
    cam.distortion = {-2.0, 0, 0, 0, 0};  // barrel so strong the image folds back on itself
    EXPECT_THROW(cam.validate(), InputError);
}

TEST(PinholeCamera, DistortNormalizedMatchesOpenCv) {
    PinholeCamera cam;
    cam.distortion = {0.2624, -0.9531, -0.0054, 0.0026, 1.1633};
    const std::vector<cv::Point3d> points{{0.3, -0.2, 1.0}};
    std::vector<cv::Point2d> projected;
    cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Matx33d::eye(),
                      std::vector<double>(cam.distortion.begin(), cam.distortion.end()), projected);
    const Vec2 d = cam.distort_normalized(Vec2(0.3, -0.2));
    EXPECT_NEAR(d.x(), projected[0].x, 1e-12);
    EXPECT_NEAR(d.y(), projected[0].y, 1e-12);
}

TEST(PinholeCamera, ValidateRefusesAbsurdImageSizesWithoutOverflow) {
    // Found by make fuzz: a width near INT_MAX overflowed the distortion check's sampling.
    PinholeCamera cam;
    cam.distortion = {0.1, 0, 0, 0, 0};
    cam.width = 2147483646;
    EXPECT_THROW(cam.validate(), InputError);
    cam.width = 640;
    cam.height = 0;
    EXPECT_THROW(cam.validate(), InputError);
}

TEST(PinholeCamera, DisparitySigmaGrowsWithTheDepthSpread) {
    PinholeCamera cam;
    cam.fx = 525;
    cam.depth_noise = 0.0;
    EXPECT_EQ(cam.disparity_sigma(2.0, 0.0), 0.0);  // no noise model: ORB-SLAM's residual
    cam.depth_noise = 0.0014;
    cam.depth_spread_noise = 0.0;
    EXPECT_NEAR(cam.disparity_sigma(2.0, 0.0), cam.bf() * 0.0014, 1e-12);  // constant in z
    EXPECT_NEAR(cam.disparity_sigma(4.0, 0.0), cam.bf() * 0.0014, 1e-12);
    EXPECT_NEAR(cam.disparity_sigma(2.0, 0.05), cam.bf() * 0.0014, 1e-12);  // spread unused at 0
    cam.depth_spread_noise = 2.0;
    EXPECT_NEAR(cam.disparity_sigma(2.0, 0.05), cam.bf() * std::hypot(0.0014 * 4, 0.1) / 4, 1e-12);
    cam.depth_spread_noise = -1;
    EXPECT_THROW(cam.validate(), InputError);
}
